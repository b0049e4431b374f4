"""``seadesign synth SPEC -o DIR``: design every joint and write design.json and report.md."""

from __future__ import annotations

import gc
import math
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from seadesign.cli.common import err, guarded, note, say, single_threaded_blas, spec_notes, table

if TYPE_CHECKING:  # types only: the design modules import cvxpy and CasADi
    from seadesign.design.pipeline import Design as JointsDesign


@contextmanager
def _without_collector() -> Iterator[None]:
    """Pause the cyclic garbage collector (restored afterwards: tests run commands in-process).

    Without it the heavy imports and cvxpy's expression trees run ~0.1 s faster (they trigger
    full collections), and forked workers do not touch (copy) the parent's pages by collecting;
    memory grows by ~8 MB for planar3.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def synth(
    spec: Annotated[
        Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC", show_default=False)
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Output directory for design.json.")
    ] = Path("build/design"),
    report: Annotated[
        Path | None,
        typer.Option(
            "--report",
            help="Directory for report.md and its PNG plots (default: the --out directory).",
        ),
    ] = None,
    no_report: Annotated[
        bool, typer.Option("--no-report", help="Write no report.md (faster).")
    ] = False,
    timings: Annotated[bool, typer.Option(help="Print a breakdown of where time went.")] = False,
    adjust: Annotated[
        bool,
        typer.Option(
            "--adjust",
            help="If a joint's sampled loop does not hold under the implementation assumptions, "
            "slow its region and observer to the largest that holds (and say what changed).",
        ),
    ] = False,
    allow_fragile: Annotated[
        bool,
        typer.Option(
            "--allow-fragile",
            help="Write a design whose sampled loop does not hold (verify fails it).",
        ),
    ] = False,
) -> None:
    """Synthesise every joint: Brunovsky form, DOb gains, K and P of Eq. (18) with re-checked
    certificates, certified ultimate bounds and margins; write design.json and report.md.
    """
    t0 = time.perf_counter()
    single_threaded_blas()
    if adjust and allow_fragile:
        err("error: --adjust and --allow-fragile exclude each other")
        raise typer.Exit(code=2)
    if report is not None and no_report:
        err("error: --report DIR and --no-report exclude each other")
        raise typer.Exit(code=2)
    with guarded(), _without_collector():
        from seadesign.spec.spec import load_spec

        s = load_spec(spec)
        spec_notes(s)
        from seadesign.outputs import check_destination

        check_destination(out)  # refuse a bad destination before the work, not after
        if report is not None:
            check_destination(report)
        t1 = time.perf_counter()
        from seadesign.api import synthesize

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = synthesize(s, adjust=adjust, allow_fragile=allow_fragile, report=not no_report)
        t2 = time.perf_counter()
        d.write(out, report)
        t3 = time.perf_counter()
    assert d.joints is not None  # synthesised here
    say(_summary_table(d.joints))
    _joint_notes(d.joints)
    _arm_notes(d.document)
    where = report if report is not None else out
    say(f"wrote {out / 'design.json'}" + ("" if no_report else f" and {where / 'report.md'}"))
    if timings:
        note(_timing_line(d.joints, t0, t1, t2, t3))


def _arm_notes(doc: dict[str, Any]) -> None:
    """The arm-level gains synth designed (each with its value), the constraint that binds,
    and any warning (on stderr), a loop that fails along a scenario's motion among them."""
    arm = doc.get("arm_control") or {}
    required = float((arm.get("settings") or {}).get("min_damping") or 0.0)
    for name, check in (arm.get("coupled_nominal_arm") or {}).items():
        moving = check.get("moving") or {}
        if moving and not moving["holds"]:
            err(f"warning: {name}: the arm-level law fails along the motion on the nominal arm")
            err(f"  ({moving['summary']}): verify's moving[{name}] fails it")
        _box_note(name, check.get("box"), required)
    designed = arm.get("designed")
    if not designed:
        return
    from seadesign.design.arm.gains import GainDesign

    fields: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in designed.items()
    }
    g = GainDesign(**fields)
    say(f"arm-level law (robot.control): {g.summary()}")
    for w in g.warnings:
        err(f"warning: {w}")


def _box_note(name: str, box: dict[str, Any] | None, required: float) -> None:
    """A warning where the tolerance box's worst point found is unstable, or damped below
    ``robot.control.min_damping`` (which verify's ``coupled[...]`` checks on one drawn plant
    only)."""
    if box is None:
        return
    if not box["stable"]:
        err(f"warning: {name}: over actual.uncertainty's box the arm-level law is UNSTABLE at")
        err(f"  the worst point found ({box['summary']}): verify's coupled_box[{name}] fails it")
    elif box["worst_damping"] < required:
        err(
            f"warning: {name}: over actual.uncertainty's box the least damping found is "
            f"{box['worst_damping']:.3g}, below robot.control.min_damping {required:g} (which "
            "verify's coupled[...] checks on the drawn plant only); narrow the box or design "
            "the gains for it"
        )


def _summary_table(d: JointsDesign) -> str:
    """Per joint: its gains, poles, ultimate bound, margins, certificate, sampled loop and
    torque noise, as the table synth prints."""
    rows = []
    for jd in d.joints:
        syn, mg = jd.synthesis, jd.margins
        rows.append(
            [
                jd.spec.name,
                jd.spec.mode.value,
                " ".join(f"{k:.3g}" for k in syn.K),
                f"{max(abs(p) for p in syn.closed_loop_poles):.4g}",
                f"{syn.output_bound:.3g} {jd.output_unit}",
                f"{mg.phase_margin_deg:.3g}",
                f"{mg.delay_margin * 1e3:.3g}",
                f"{mg.bandwidth:.4g}",
                "ok" if syn.certificate.passed else "FAILED",
                _sampled_cell(jd.sampled),
                "-" if math.isnan(jd.torque_noise) else f"{jd.torque_noise:.3g}",
            ]
        )
    return table(
        [
            "joint",
            "mode",
            "K",
            "|pole| max",
            "ultimate bound",
            "PM deg",
            "DM ms",
            "BW rad/s",
            "certificate",
            "sampled loop (decay 1/s, delay margin ms)",
            "noise N m rms",
        ],
        rows,
    )


def _joint_notes(d: JointsDesign) -> None:
    """On stderr, per joint: its design's warnings, what --adjust changed, and a fragile
    sampled loop written on --allow-fragile."""
    for jd in d.joints:
        for w in jd.warnings:
            err(f"warning: joint {jd.spec.name}: {w}")
        if jd.adjustment:
            note(f"note: joint {jd.spec.name}: {jd.adjustment}")
        if jd.fragile and jd.sampled is not None:
            err(
                f"warning: joint {jd.spec.name}: FRAGILE (written on --allow-fragile; verify "
                f"fails it): {jd.sampled.summary()}"
            )


def _timing_line(d: JointsDesign, t0: float, t1: float, t2: float, t3: float) -> str:
    """--timings' breakdown: load, design (the imports, its symbolic model and each joint's
    model, LMI and analysis, the arm-level law and the report) and outputs, from the clock at
    the start and after each phase."""
    return (
        f"timing: load {t1 - t0:.3f} s, design {t2 - t1:.3f} s "
        f"(symbolic model {d.timings['symbolic']:.3f} s; per joint: "
        + ", ".join(
            f"{jd.spec.name} model {jd.timings['model']:.3f} lmi {jd.timings['lmi']:.3f} "
            f"analysis {jd.timings['analysis']:.3f}"
            for jd in d.joints
        )
        + f"), outputs {t3 - t2:.3f} s"
    )


def _sampled_cell(c: Any) -> str:
    if c is None:
        return "-"
    dm = f"{c.delay_margin * 1e3:.3g}" if math.isfinite(c.delay_margin) else "inf"
    return f"{'ok' if c.holds else 'FRAGILE'} {c.worst_decay_rate:.3g}, {dm}"
