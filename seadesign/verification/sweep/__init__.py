"""Robustness campaigns (``seadesign sweep``, ``verify --yield-draws``): N actual plants drawn
from the spec's uncertainty (``sim.sweep_samples``), each closed around the compiled C controller
on the selected scenarios (``task``), run here, on a process pool or on a Dask cluster and streamed
to a resumable file (``engine``), summarised as yields, worst samples and sensitivities
(``stats``, ``report``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from seadesign.errors import Problem, SpecError
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Spec


@dataclass(frozen=True)
class Campaign:
    """A finished sweep: its samples (by index), requirements and summary document."""

    records: list[dict[str, Any]]
    requirements: list[Any]
    summary: dict[str, Any]


def campaign(
    spec: Spec,
    scenarios: list[Scenario],
    samples: int,
    seed: int,
    stream: Path | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    on_sample: Callable[[dict[str, Any], int], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    precision: str = "float64",
) -> Campaign:
    """Run (or resume from ``stream``) a sweep of ``samples`` plants; ``on_start(already)``
    is told how many samples the stream held."""
    from seadesign.sim.sweep_samples import uncertainty
    from seadesign.verification.sweep import engine, report, stats, task

    if samples <= 0:
        raise SpecError([Problem("--draws", f"must be a positive integer, got {samples}")])
    if seed < 0:
        raise SpecError([Problem("--seed", f"must be >= 0, got {seed}")])
    if precision not in task.PRECISIONS:
        raise SpecError(
            [
                Problem(
                    "--precision", f"must be one of {', '.join(task.PRECISIONS)}, got {precision!r}"
                )
            ]
        )
    uncertainty(spec)
    plan = engine.Plan(spec.sha256, seed, samples, tuple(s.name for s in scenarios), precision)
    if on_start is not None and stream is not None:
        on_start(len(engine.read_stream(stream, plan)))
    job = task.prepare(spec, scenarios, seed, precision)
    records = engine.run(job, plan, stream, workers, scheduler, on_sample)
    reqs = stats.requirements_of(scenarios)
    doc = report.summary(spec, records, reqs, seed, [s.name for s in scenarios], precision)
    return Campaign(records, reqs, doc)


def yield_checks(
    spec: Spec, samples: int, seed: int, workers: int = 1, scheduler: str | None = None
) -> list[Any]:
    """``verify --yield-draws N``: one check ``yield[scenario.joint]`` per requirement with a
    ``min_yield``, over a sweep of the scenarios that have one."""
    from seadesign.verification.check import Check

    scenarios = [sc for sc in spec.scenarios if any("min_yield" in r for r in sc.requirements)]
    if not scenarios:
        raise SpecError(
            [
                Problem(
                    "scenarios[].requirements[].min_yield",
                    "verify --yield-draws gates the yield of requirements that have a min_yield; "
                    "the spec has none (e.g. min_yield: 0.95 beside max_error)",
                )
            ],
            spec.source,
        )
    c = campaign(spec, scenarios, samples, seed, None, workers, scheduler)
    checks = []
    for y in c.summary["requirements"]:
        if y["min_yield"] is None:
            continue
        lo, hi = y["interval"]
        checks.append(
            Check(
                f"yield[{y['scenario']}.{y['joint']}]",
                bool(y["holds"]),
                y["yield"],
                y["min_yield"],
                f"{y['passed']}/{y['samples']} samples meet "
                f"{', '.join(y['limits'])} ({y['level']:.0%} interval {lo:.3f}-{hi:.3f}); "
                f"worst sample {y['worst']['sample']}",
            )
        )
    return checks
