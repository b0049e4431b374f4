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

from seadesign.cli.common import err, guarded, single_threaded_blas, spec_notes, table

if TYPE_CHECKING:  # types only: the design modules import cvxpy and CasADi
    from seadesign.design.figure_workers import FigureWorkers
    from seadesign.design.pipeline import Design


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


@contextmanager
def _figure_workers(report: bool) -> Iterator[Any]:
    """The report's figure processes, forked now so that they import matplotlib while this
    process imports cvxpy and solves (``figure_workers.FigureWorkers``); stopped on the way out."""
    if not report:
        yield None
        return
    from seadesign.design.figure_workers import FigureWorkers

    figures = FigureWorkers.start()
    try:
        yield figures
    except BaseException:
        if figures is not None:
            figures.close(wait=False)
        raise
    if figures is not None:
        figures.close()


def synth(
    spec: Annotated[
        Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC", show_default=False)
    ],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Output directory for design.json and report.md.")
    ] = Path("build/design"),
    report: Annotated[bool, typer.Option(help="Also write report.md with PNG plots.")] = True,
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
    with guarded(), _without_collector(), _figure_workers(report) as figures:
        from seadesign.spec.spec import load_spec

        s = load_spec(spec)
        spec_notes(s)
        from seadesign.outputs import check_destination

        check_destination(out)  # refuse a bad destination before the work, not after
        t1 = time.perf_counter()
        from seadesign.design.adjustment import robust_design
        from seadesign.design.document import dumps
        from seadesign.design.pipeline import design
        from seadesign.outputs import write_files

        t2 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            policy = "adjust" if adjust else "fragile" if allow_fragile else "refuse"
            if figures is None:
                d = robust_design(s, policy)
            else:  # draw each joint's figures while the others are designed and certified
                d = robust_design(s, policy, lambda sp: design(sp, on_joint=figures.submit))
        t3 = time.perf_counter()
        files, doc = _report_and_document(d, report, figures)
        files["design.json"] = dumps(doc).encode()
        t4 = time.perf_counter()
        write_files(out, files)
    print(_summary_table(d))
    _joint_notes(d)
    _arm_notes(doc)
    print(f"wrote {out / 'design.json'}" + (f" and {out / 'report.md'}" if report else ""))
    if timings:
        err(_timing_line(d, t0, t1, t2, t3, t4))


def _report_and_document(
    d: Design, report: bool, figures: FigureWorkers | None
) -> tuple[dict[str, bytes], dict[str, Any]]:
    """The report's files (``--report``: report.md and its figures) and the design document,
    both with the arm-level law and its certificate where robot.control is collocated."""
    from seadesign.design.document import document

    files: dict[str, bytes] = {}
    # The arm-level law and its certificate, in a thread while the figures are drawn. Not
    # beside the joints' LMIs: their worker pool forks, and a fork while another thread
    # runs can leave that thread's locks held in the children.
    from concurrent.futures import ThreadPoolExecutor

    from seadesign.spec.arm_control import ArmControl

    arm = None
    with ThreadPoolExecutor(max_workers=1) as pool:  # waited for, also on an error
        if ArmControl.of(d.spec.data).collocated:
            from seadesign.design.arm.record import arm_document
            from seadesign.sim.runs import Designs

            designs = Designs(d.spec)
            designs.seed(d)
            arm = pool.submit(arm_document, d.spec, designs)
        if report:
            from seadesign.design.report import report_files

            files.update(report_files(d, figures=figures))
        doc = document(d)
        if arm is not None:
            doc["arm_control"] = arm.result()
            if "report.md" in files:
                from seadesign.design.arm.record import arm_report

                lines = ["", *arm_report(doc["arm_control"])]
                files["report.md"] += "\n".join(lines).encode()
    return files, doc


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
    print(f"arm-level law (robot.control): {g.summary()}")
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


def _summary_table(d: Design) -> str:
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


def _joint_notes(d: Design) -> None:
    """On stderr, per joint: its design's warnings, what --adjust changed, and a fragile
    sampled loop written on --allow-fragile."""
    for jd in d.joints:
        for w in jd.warnings:
            err(f"warning: joint {jd.spec.name}: {w}")
        if jd.adjustment:
            err(f"note: joint {jd.spec.name}: {jd.adjustment}")
        if jd.fragile and jd.sampled is not None:
            err(
                f"warning: joint {jd.spec.name}: FRAGILE (written on --allow-fragile; verify "
                f"fails it): {jd.sampled.summary()}"
            )


def _timing_line(d: Design, t0: float, t1: float, t2: float, t3: float, t4: float) -> str:
    """--timings' breakdown: load, imports, design (its symbolic model and each joint's model,
    LMI and analysis) and outputs, from the clock at the start and after each phase."""
    return (
        f"timing: load {t1 - t0:.3f} s, imports {t2 - t1:.3f} s, design {t3 - t2:.3f} s "
        f"(symbolic model {d.timings['symbolic']:.3f} s; per joint: "
        + ", ".join(
            f"{jd.spec.name} model {jd.timings['model']:.3f} lmi {jd.timings['lmi']:.3f} "
            f"analysis {jd.timings['analysis']:.3f}"
            for jd in d.joints
        )
        + f"), outputs {t4 - t3:.3f} s"
    )


def _sampled_cell(c: Any) -> str:
    if c is None:
        return "-"
    dm = f"{c.delay_margin * 1e3:.3g}" if math.isfinite(c.delay_margin) else "inf"
    return f"{'ok' if c.holds else 'FRAGILE'} {c.worst_decay_rate:.3g}, {dm}"
