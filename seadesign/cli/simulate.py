"""``seadesign simulate SPEC``: run the spec's scenarios in closed loop; metrics, traces, report."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from seadesign.cli.common import (
    err,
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
from seadesign.errors import Problem, SpecError

if TYPE_CHECKING:  # types only: the spec and the runs load when the command runs
    from seadesign.api import Simulation
    from seadesign.sim.runs import Run
    from seadesign.spec.spec import Spec


def _progress(label: str, fraction: float) -> None:
    """A one-line progress bar on stderr (only on a terminal: logs stay clean)."""
    if not sys.stderr.isatty() or quiet_requested():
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
    draw: Annotated[
        int | None,
        typer.Option("--draw", help="Run draw K of a sweep (its drawn plant and noise) instead."),
    ] = None,
    sample: Annotated[int | None, typer.Option("--sample", hidden=True)] = None,
    seed: Annotated[
        int | None, typer.Option(help="The sweep's seed (default: the spec's actual.seed).")
    ] = None,
    engine: Annotated[
        str,
        typer.Option(
            "--engine",
            help="Physics engine of the plant: casadi (our model, RK4) or mujoco (the same "
            "arm as a MuJoCo model; needs the extra seadesign[mujoco]; exit 2 without it).",
        ),
    ] = "casadi",
    plant: Annotated[str | None, typer.Option("--plant", hidden=True)] = None,
) -> None:
    """Simulate SPEC's scenarios on its actual plant (robot, payloads, friction, hysteresis,
    contact, sensors) with the primary controller (the arm-level design of robot.control on
    position scenarios, else the paper's law per joint) and the baselines, print the metrics.
    A spec without scenarios runs the default step and sine that verify closes every joint on."""
    single_threaded_blas()
    with guarded():
        from seadesign.api import simulate as run
        from seadesign.api.engines import require_engine
        from seadesign.api.simulation import drawn_spec

        engine, engine_option = renamed("--plant", "--engine", plant, engine, "casadi")
        draw, draw_option = renamed("--sample", "--draw", sample, draw, None)
        require_engine(engine, engine_option)
        if draw is not None and draw < 0:
            raise SpecError([Problem(draw_option, f"must be >= 0, got {draw}")])
        s = drawn_spec(spec, draw, seed)
        spec_notes(s)
        sim = run(s, _scenario_names(s, scenario, all_), baselines=baselines, engine=engine,
                  progress=_progress)  # fmt: skip
        say(_metrics_table(list(sim.runs)))
        _notes(list(sim.runs), engine)
        _write_outputs(sim, json_out, rrd, report)


def _scenario_names(s: Spec, scenario: list[str] | None, all_: bool) -> list[str] | None:
    """The names ``select_scenarios`` chooses; None for a spec without scenarios, which runs
    the default ones (said in a note; ``--scenario`` is refused there)."""
    if s.scenarios:
        return [sc.name for sc in select_scenarios(s, scenario, all_)]
    if scenario:
        raise SpecError([Problem("--scenario", "the spec defines no scenarios")], s.source)
    note(
        "note: the spec defines no scenarios: running the default step and sine that "
        "verify's running[...] checks close every joint on (default_step, default_sine)"
    )
    return None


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

    for text in dict.fromkeys(n for r in runs for n in demand_notes(r.result)):
        note(f"note: {text}")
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
        note(
            f"{r.scenario.name}/{r.result.controller}: {r.result.t[-1]:.3g} s simulated in "
            f"{r.result.wall_time:.3g} s ({r.result.info['real_time_factor']:.3g}x real "
            f"time, {r.result.plant_steps_per_sample} {plant} plant steps per sample)"
        )


def _write_outputs(
    sim: Simulation, json_out: Path | None, rrd: Path | None, report: Path | None
) -> None:
    """The files asked for: the metrics as JSON (``--json``), the rerun recordings (``--rrd``:
    the file itself for one run, else one per scenario and controller) and the report."""
    from seadesign.outputs import write_files

    if json_out is not None:
        write_files(json_out.parent, {json_out.name: sim.to_json().encode()})
        say(f"wrote {json_out}")
    if rrd is not None:
        for path in sim.write_rrd(rrd):
            say(f"wrote {path}")
    if report is not None:
        sim.write_report(report)
        say(f"wrote {report / 'report.md'}")
