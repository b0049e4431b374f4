"""``seadesign simulate SPEC``: run the spec's scenarios in closed loop; metrics, traces, report."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from seadesign.cli.common import (
    err,
    guarded,
    require_plant,
    select_scenarios,
    single_threaded_blas,
    spec_notes,
    table,
)

if TYPE_CHECKING:  # types only: the spec and the runs load when the command runs
    from seadesign.sim.runs import Run
    from seadesign.spec.spec import Spec


def _progress(label: str, fraction: float) -> None:
    """A one-line progress bar on stderr (only on a terminal: logs stay clean)."""
    if not sys.stderr.isatty():
        return
    width = 30
    done = int(width * fraction)
    end = "\n" if fraction >= 1.0 else ""
    sys.stderr.write(f"\r{label:<28} [{'#' * done}{'.' * (width - done)}] {fraction:4.0%}{end}")
    sys.stderr.flush()


def simulate(
    spec: Annotated[
        Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC", show_default=False)
    ],
    scenario: Annotated[
        list[str] | None, typer.Option("--scenario", "-s", help="Scenario to run (repeatable).")
    ] = None,
    all_: Annotated[bool, typer.Option("--all", help="Run every scenario of the spec.")] = False,
    baselines: Annotated[
        bool,
        typer.Option(
            "--baselines",
            help="Also run the PID and conventional DOb baselines (and, where an arm-level "
            "design is the primary controller, the paper's law per joint).",
        ),
    ] = False,
    rrd: Annotated[
        Path | None,
        typer.Option(
            help="rerun recording: a file for a single run, else a name pattern "
            "(<stem>_<scenario>_<controller>.rrd next to it)."
        ),
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write the metrics as JSON.")
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="Write report.md and figures into this directory.")
    ] = None,
    sample: Annotated[
        int | None,
        typer.Option(help="Run sample K of a sweep (its drawn plant and noise) instead."),
    ] = None,
    seed: Annotated[
        int | None, typer.Option(help="The sweep's seed (default: the spec's actual.seed).")
    ] = None,
    plant: Annotated[
        str,
        typer.Option(
            help="Physics engine of the plant: casadi (our model, RK4) or mujoco (the same "
            "arm as a MuJoCo model; needs the extra seadesign[mujoco]; exit 2 without it).",
        ),
    ] = "casadi",
) -> None:
    """Simulate SPEC's scenarios on its actual plant (robot, payloads, friction, hysteresis,
    contact, sensors) with the primary controller (the arm-level design of robot.control on
    position scenarios, else the paper's law per joint) and the baselines, print the metrics."""
    single_threaded_blas()
    with guarded():
        require_plant(plant)
        s = _spec_to_run(spec, sample, seed)
        chosen = select_scenarios(s, scenario, all_)
        from seadesign.sim.runs import run_scenarios

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs = run_scenarios(s, chosen, None, _progress, baselines, plant)
        print(_metrics_table(runs))
        _notes(runs, plant)
        _write_outputs(s, runs, json_out, rrd, report)


def _spec_to_run(spec: Path, sample: int | None, seed: int | None) -> Spec:
    """The spec of SPEC, or with ``--sample K`` the one with sweep sample K's plant and noise
    seeds (``sim.sweep_samples.sample_spec``; the sweep's seed: ``--seed``, else actual.seed)."""
    from seadesign.errors import Problem, SpecError
    from seadesign.spec.spec import load_spec

    s = load_spec(spec)
    spec_notes(s)
    if sample is not None:  # the spec with the sweep sample's seeds (sim.sweep_samples)
        from seadesign.sim.sweep_samples import sample_spec, uncertainty

        if sample < 0:
            raise SpecError([Problem("--sample", f"must be >= 0, got {sample}")])
        uncertainty(s)
        default = s.actual_seed
        s = sample_spec(s, seed if seed is not None else default, sample)
    return s


def _metric_rows(runs: list[Run]) -> list[list[str]]:
    """One row per run and joint (its tracking and torque metrics), and one for the contact
    force against its reference where the run has one."""
    rows = []
    for r in runs:
        for j, m in r.metrics["joints"].items():
            rows.append(
                [
                    r.scenario.name,
                    r.result.controller,
                    j,
                    m["unit"],
                    f"{m['rms_error']:.3g}",
                    f"{m['max_error']:.3g}",
                    f"{m['settling_time']:.3g}",
                    "-" if m["overshoot_percent"] is None else f"{m['overshoot_percent']:.3g}",
                    f"{m['peak_torque']:.3g}",
                    f"{m['rms_torque']:.3g}",
                    f"{m['saturation_time']:.3g}",
                ]
            )
        cm = r.metrics.get("contact_force")
        if cm is not None:  # the normal contact force against its reference
            rows.append(
                [
                    r.scenario.name,
                    r.result.controller,
                    "contact",
                    "N",
                    f"{cm['contact_force_rms_error']:.3g}",
                    f"{cm['contact_force_max_error']:.3g}",
                    *["-"] * 5,
                ]
            )
    return rows


def _metrics_table(runs: list[Run]) -> str:
    """The metrics of every run as the table simulate prints."""
    return table(
        [
            "scenario",
            "controller",
            "joint",
            "unit",
            "rms err",
            "max err",
            "settle s",
            "overshoot %",
            "peak u",
            "rms u",
            "sat s",
        ],
        _metric_rows(runs),
    )


def _notes(runs: list[Run], plant: str) -> None:
    """On stderr: the demand notes (each once), then per run a warning if its controller is
    unstable on the coupled arm or its plant's state became non-finite, and its timing."""
    from seadesign.sim.metrics import demand_notes

    for note in dict.fromkeys(n for r in runs for n in demand_notes(r.result)):
        err(f"note: {note}")
    for r in runs:
        if r.coupling is not None and not r.coupling.stable:
            err(
                f"warning: {r.scenario.name}: the {r.result.controller} controller is "
                f"unstable on the coupled arm as it runs ({r.coupling.summary()}); "
                "seadesign verify says more"
            )
        if "plant_nonfinite_at" in r.result.info:
            err(
                f"warning: {r.scenario.name}/{r.result.controller}: the plant's state "
                f"became non-finite at t = {r.result.info['plant_nonfinite_at']:.4g} s (a "
                f"diverging run beyond what {r.result.plant_steps_per_sample} RK4 substeps "
                "per sample resolve; raise the scenario's substeps to follow it); its "
                "metrics are null"
            )
        err(
            f"{r.scenario.name}/{r.result.controller}: {r.result.t[-1]:.3g} s simulated in "
            f"{r.result.wall_time:.3g} s ({r.result.info['real_time_factor']:.3g}x real "
            f"time, {r.result.plant_steps_per_sample} {plant} plant steps per sample)"
        )


def _write_outputs(
    s: Spec, runs: list[Run], json_out: Path | None, rrd: Path | None, report: Path | None
) -> None:
    """The files asked for: the metrics as JSON (``--json``), the rerun recordings (``--rrd``:
    the file itself for one run, else one per scenario and controller) and the report."""
    from seadesign.outputs import write_files
    from seadesign.sim.runs import metrics_document

    if json_out is not None:
        doc = json.dumps(metrics_document(runs), indent=1, sort_keys=True, allow_nan=False)
        doc += "\n"
        write_files(json_out.parent, {json_out.name: doc.encode()})
        print(f"wrote {json_out}")
    if rrd is not None:
        from seadesign.sim.trace import write_rrd

        for r in runs:
            path = (
                rrd
                if len(runs) == 1
                else rrd.with_name(f"{rrd.stem}_{r.scenario.name}_{r.result.controller}.rrd")
            )
            write_rrd(r.result, path)
            print(f"wrote {path}")
    if report is not None:
        from seadesign.sim.report import report_files

        write_files(report, report_files(s, runs))
        print(f"wrote {report / 'report.md'}")
