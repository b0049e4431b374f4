"""``seadesign sweep SPEC --draws N``: a robustness campaign over the spec's uncertainty."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from seadesign.cli.common import (
    guarded,
    note,
    renamed,
    say,
    select_scenarios,
    single_threaded_blas,
    spec_notes,
    table,
)
from seadesign.cli.internal import quiet_requested

if TYPE_CHECKING:  # types only: the spec and the sweep load when the command runs
    from seadesign.spec.scenarios import Scenario
    from seadesign.spec.spec import Spec


class Progress:
    """A progress bar on stderr: samples done, yield so far (every requirement met), time
    left from the rate of this run's samples. On a terminal it redraws one line; otherwise it
    prints a line at every tenth of the sweep (logs stay short)."""

    def __init__(self, total: int, requirements: list[Any]) -> None:
        self.total = total
        self.requirements = requirements
        self.start = time.perf_counter()
        self.already = 0
        self.passed = 0
        self.counted = 0
        self.tty = sys.stderr.isatty()
        self._last_tenth = -1

    def resumed(self, already: int) -> None:
        self.already = already
        if already:
            note(f"resuming: {already} of {self.total} draws already in the stream")

    def __call__(self, record: dict[str, Any], done: int) -> None:
        from seadesign.verification.sweep.stats import sample_passes

        self.counted += 1
        self.passed += sample_passes(record, self.requirements)
        new = done - self.already
        elapsed = time.perf_counter() - self.start
        left = (self.total - done) * elapsed / new if new else 0.0
        width = 30
        fill = int(width * done / self.total)
        text = (
            f"sweep [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total}  yield so far "
            f"{self.passed}/{self.counted}  {left:5.0f} s left"
        )
        if quiet_requested():
            return
        if self.tty:
            end = "\n" if done >= self.total else ""
            sys.stderr.write(f"\r{text}{end}")
            sys.stderr.flush()
        elif (tenth := 10 * done // self.total) != self._last_tenth:
            self._last_tenth = tenth
            note(text)


def sweep(
    spec: Annotated[
        Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC", show_default=False)
    ],
    draws: Annotated[
        int | None,
        typer.Option(
            "--draws", "-n", help="Number of plants to draw (required).", show_default=False
        ),
    ] = None,
    samples: Annotated[int | None, typer.Option("--samples", hidden=True)] = None,
    scenario: Annotated[
        list[str] | None, typer.Option("--scenario", "-s", help="Scenario to run (repeatable).")
    ] = None,
    all_: Annotated[bool, typer.Option("--all", help="Run every scenario of the spec.")] = False,
    json_out: Annotated[
        Path | None,
        typer.Option(
            "--json",
            help="Stream the samples here as JSON lines as they finish; a stream of the same "
            "sweep (spec, seed, samples, scenarios) is resumed.",
        ),
    ] = None,
    report: Annotated[
        Path | None,
        typer.Option(help="Write report.md, summary.json and the distributions' figures here."),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(help="Local worker processes (default: one per core; 1: this process)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="A Dask scheduler (tcp://HOST:PORT) to run the samples on (needs "
            "seadesign[dask] here and seadesign on the workers)."
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="Seed of the campaign (default: the spec's actual.seed).")
    ] = None,
    precision: Annotated[
        str,
        typer.Option(
            help="Real type of the compiled controller: float64 (as verify's closed_loop "
            "checks) or float32 (as the firmware runs)."
        ),
    ] = "float64",
) -> None:
    """Draw N actual plants from SPEC's actual.uncertainty (and sensor-noise seeds), close each
    around the compiled C controller on the chosen scenarios and report, per requirement, the
    yield with its Wilson interval, the worst draw (re-run it with simulate --draw K) and the
    parameters the metrics depend on most.

    Exit codes: 0 the sweep ran (whatever its yields: verify --yield-draws gates them), 2 bad
    input (options, spec, a stream of another sweep, an unreachable scheduler), 130
    interrupted (the stream keeps every finished draw)."""
    single_threaded_blas()
    with guarded():
        given, option = renamed("--samples", "--draws", samples, draws, None)
        s, chosen, n = _checked_input(spec, given, option, workers, scenario, all_)
        seed_ = seed if seed is not None else s.actual_seed
        t0 = time.perf_counter()
        names = [sc.name for sc in chosen]
        from seadesign.api import sweep as run
        from seadesign.verification.sweep.stats import requirements_of

        bar = Progress(n, requirements_of(chosen))

        out = run(s, n, names, seed=seed_, stream=json_out, workers=workers,
                  scheduler=scheduler, precision=precision, on_draw=bar,
                  on_start=bar.resumed)  # fmt: skip
        wall = time.perf_counter() - t0
        _print_yields(out.summary, seed_)
        note(f"sweep: {n} draws x {len(chosen)} scenarios in {wall:.3g} s")
        if report is not None:
            out.write_report(report)
            say(f"wrote {report / 'report.md'}")
        if json_out is not None:
            say(f"draws in {json_out}")


def _checked_input(
    spec: Path,
    draws: int | None,
    draws_option: str,
    workers: int | None,
    scenario: list[str] | None,
    all_: bool,
) -> tuple[Spec, list[Scenario], int]:
    """The spec, its chosen scenarios (``select_scenarios``) and the number of draws; a
    ``SpecError`` (exit 2) on a missing or non-positive --draws or --workers, or a spec
    without actual.uncertainty."""
    from seadesign.errors import Problem, SpecError
    from seadesign.spec.spec import load_spec

    if draws is None:
        raise SpecError([Problem("--draws", "missing: the number of plants to draw, -n N")])
    if draws <= 0:
        raise SpecError([Problem(draws_option, f"must be a positive integer, got {draws}")])
    if workers is not None and workers <= 0:
        raise SpecError([Problem("--workers", f"must be a positive integer, got {workers}")])
    s = load_spec(spec)
    spec_notes(s)
    chosen = select_scenarios(s, scenario, all_)
    from seadesign.sim.sweep_samples import uncertainty

    uncertainty(s)
    return s, chosen, draws


def _yield_rows(doc: dict[str, Any]) -> list[list[str]]:
    """One row per requirement of the summary: passed samples, yield and its Wilson interval,
    min_yield, the worst sample and its metric, and the failures on infeasible references."""
    from seadesign.verification.sweep.stats import infeasible_failures_text

    rows = []
    for y in doc["requirements"]:
        lo, hi = y["interval"]
        w = y["worst"]
        rows.append(
            [
                f"{y['scenario']}.{y['joint']}",
                f"{y['passed']}/{y['samples']}",
                f"{100 * y['yield']:.1f} %",
                f"{100 * lo:.1f}-{100 * hi:.1f} %",
                "-" if y["min_yield"] is None else f"{y['min_yield']:g}",
                str(w["sample"]),
                "diverged" if w["ratio"] is None else f"{w['ratio']:.3g} x {w['limit']}",
                infeasible_failures_text(y),
            ]
        )
    return rows


def _print_yields(doc: dict[str, Any], seed: int) -> None:
    """The summary on stdout: the yields' table, the yield of every requirement together (and
    the seed), and the command that re-runs each requirement's worst sample."""
    rows = _yield_rows(doc)
    if rows:
        say(
            table(
                [
                    "requirement",
                    "passed",
                    "yield",
                    "95 % interval",
                    "min",
                    "worst",
                    "at",
                    "reference infeasible: failed (passed)",
                ],
                rows,
            )
        )
    else:
        say("the chosen scenarios have no requirements: no yields (metrics in the stream)")
    a = doc["all_requirements"]
    say(
        f"all requirements: {a['passed']}/{doc['samples']} samples "
        f"({100 * a['yield']:.1f} %), seed {seed}"
    )
    for y in doc["requirements"]:
        if "command" in y["worst"]:
            say(f"worst of {y['scenario']}.{y['joint']}: {y['worst']['command']}")
