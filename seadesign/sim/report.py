"""The simulation report: per scenario a figure (reference and controlled quantity per joint for
every controller, and the errors), the metrics table and the baseline ratios. Scenarios with a
contact-force reference get a second figure (normal contact force against it, and its error)
and a contact-force table."""

from __future__ import annotations

from typing import Any

from seadesign.design.figures import _png, _pyplot
from seadesign.sim.metrics import demand_notes
from seadesign.sim.registry import REGISTRY
from seadesign.sim.runs import Run
from seadesign.spec.modes import PAPER_LAW
from seadesign.spec.spec import Spec

#: Where the error axis turns from linear to logarithmic, per joint mode (rad, N m).
ERROR_LINEAR_RANGE = {"position": 1e-3, "force": 1e-2}
#: The same for the contact force's error (N): a tenth of a newton shows, a bounce too.
CONTACT_ERROR_LINEAR_RANGE = 0.1


def _colour(controller: str) -> str | None:
    """A controller's line colour (``sim.registry.REGISTRY``); None (the next in matplotlib's
    cycle) for a controller outside it, such as a compiled one."""
    kind = REGISTRY.get(controller)
    return kind.colour if kind is not None else None


def scenario_figure(runs: list[Run]) -> bytes:
    """Rows: joints; left: reference and controlled quantity, right: error (all controllers)."""
    plt = _pyplot()
    first = runs[0].result
    n = len(first.joint_names)
    fig, axes = plt.subplots(n, 2, figsize=(11.0, 2.4 * n + 0.6), squeeze=False, sharex=True)
    for i, name in enumerate(first.joint_names):
        unit = "rad" if first.modes[i] == "position" else "N m"
        a, b = axes[i]
        a.plot(first.t, first.reference[:, i], color="k", lw=1.0, ls="--", label="reference")
        for r in runs:
            res = r.result
            c = _colour(res.controller)
            a.plot(res.t, res.controlled[:, i], color=c, lw=0.9, label=res.controller)
            b.plot(res.t, res.error[:, i], color=c, lw=0.9, label=res.controller)
        a.set_ylabel(f"{name} [{unit}]")
        b.set_ylabel(f"error [{unit}]")
        # Symmetric-log errors: millimetre-class and diverging loops readable on one axis.
        b.set_yscale("symlog", linthresh=ERROR_LINEAR_RANGE[first.modes[i]])
        for ax in (a, b):
            ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    axes[-1][0].set_xlabel("t [s]")
    axes[-1][1].set_xlabel("t [s]")
    kind = "link angle" if first.modes[0] == "position" else "spring torque"
    fig.suptitle(f"{first.scenario}: {kind}", fontsize=9)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.93, wspace=0.25, hspace=0.25)
    return _png(fig)


def contact_figure(runs: list[Run]) -> bytes:
    """Normal contact force (N) against the scenario's reference, and its error (all
    controllers); only for runs with a contact-force reference."""
    plt = _pyplot()
    first = runs[0].result
    fig, (a, b) = plt.subplots(1, 2, figsize=(11.0, 3.0), squeeze=True, sharex=True)
    if first.contact_force_reference is not None:
        a.plot(
            first.t, first.contact_force_reference, color="k", lw=1.0, ls="--", label="reference"
        )
    for r in runs:
        res = r.result
        if res.contact_normal_force is None or res.contact_force_reference is None:
            continue
        c = _colour(res.controller)
        a.plot(res.t, res.contact_normal_force, color=c, lw=0.9, label=res.controller)
        b.plot(res.t, res.contact_normal_force - res.contact_force_reference, color=c, lw=0.9)
    a.set_ylabel("normal contact force [N]")
    b.set_ylabel("error [N]")
    b.set_yscale("symlog", linthresh=CONTACT_ERROR_LINEAR_RANGE)
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("t [s]")
        ax.axvline(first.settle_time, color="0.6", lw=0.7, ls=":")
    a.legend(fontsize=7, loc="best")
    fig.suptitle(f"{first.scenario}: contact force", fontsize=9)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.16, top=0.88, wspace=0.25)
    return _png(fig)


def _has_contact_reference(runs: list[Run]) -> bool:
    return any(r.result.contact_force_reference is not None for r in runs)


def _fmt(x: Any) -> str:
    return "-" if x is None else f"{x:.3g}"


def _coupling_lines(group: list[Run]) -> list[str]:
    """Each run's coupled check of the arm as it runs, where it has one."""
    lines: list[str] = []
    for r in group:
        chk = r.coupling
        if chk is None:
            continue
        verdict = "stable" if chk.stable else "UNSTABLE"
        lines += [
            f"`{r.result.controller}` on the coupled arm as it runs (linearised along the "
            f"scenario's postures): **{verdict}**; {chk.summary()}.",
            "",
        ]
    return lines


def _metrics_lines(spec: Spec, name: str, group: list[Run]) -> list[str]:
    """The scenario's figure, its metrics table per controller and joint, the demand's notes
    and, where the reference needs more than a joint has, the law's error against the least
    any law with the spec's preview reaches (``torque_bound.yardstick_notes``)."""
    from seadesign.sim.torque_bound import yardstick_notes

    lines = [
        f"![{name}]({name}.png)",
        "",
        "| controller | joint | rms error | max error | settling s | overshoot % "
        "| peak torque | rms torque | saturated s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in group:
        for j, m in r.metrics["joints"].items():
            lines.append(
                f"| {r.result.controller} | {j} | {_fmt(m['rms_error'])} {m['unit']} | "
                f"{_fmt(m['max_error'])} | {_fmt(m['settling_time'])} | "
                f"{_fmt(m['overshoot_percent'])} | {_fmt(m['peak_torque'])} | "
                f"{_fmt(m['rms_torque'])} | {_fmt(m['saturation_time'])} |"
            )
    notes = list(dict.fromkeys(n for r in group for n in demand_notes(r.result)))
    notes += yardstick_notes(spec, [r.result for r in group])
    if notes:
        lines += ["", *(f"Note: {n}." for n in notes)]
    return lines


def _contact_lines(name: str, group: list[Run]) -> list[str]:
    """The contact-force figure and table, for a scenario with a contact-force reference."""
    if not _has_contact_reference(group):
        return []
    lines = [
        "",
        f"![{name} contact force]({name}_contact.png)",
        "",
        "Normal contact force (along the ball's outward normal at the tip) against the "
        "scenario's contact-force reference, after the settling window:",
        "",
        "| controller | rms error N | max error N | mean normal force N |",
        "|---|---|---|---|",
    ]
    for r in group:
        cm = r.metrics.get("contact_force")
        if cm is not None:
            lines.append(
                f"| {r.result.controller} | {_fmt(cm['contact_force_rms_error'])} | "
                f"{_fmt(cm['contact_force_max_error'])} | "
                f"{_fmt(cm['mean_normal_force'])} |"
            )
    return lines


def _ratio_lines(group: list[Run]) -> list[str]:
    """Each other controller's rms error over the paper's law's, per joint (where both ran)."""
    paper = next((r for r in group if r.result.controller == PAPER_LAW), None)
    others = [r for r in group if r.result.controller != PAPER_LAW]
    if paper is None or not others:
        return []
    lines = [
        "",
        f"RMS error of each controller divided by `{PAPER_LAW}`'s ({REGISTRY[PAPER_LAW].title}):",
        "",
        "| joint | " + " | ".join(r.result.controller for r in others) + " |",
        "|---|" + "---|" * len(others),
    ]
    for j, m in paper.metrics["joints"].items():
        ratios = []
        for r in others:
            base = r.metrics["joints"][j]["rms_error"]
            ratios.append(f"{base / m['rms_error']:.3g}" if m["rms_error"] > 0 else "inf")
        lines.append(f"| {j} | " + " | ".join(ratios) + " |")
    return lines


def _runtime_lines(group: list[Run]) -> list[str]:
    """The runs' real-time factors, and every run whose plant state became non-finite."""
    rtf = ", ".join(
        f"{r.result.controller} {r.result.info['real_time_factor']:.3g}x" for r in group
    )
    lines = ["", f"Real-time factor: {rtf}.", ""]
    for r in group:
        if "plant_nonfinite_at" in r.result.info:
            lines += [
                f"**{r.result.controller}: the plant's state became non-finite at t = "
                f"{r.result.info['plant_nonfinite_at']:.4g} s** (a diverging run beyond what "
                f"{r.result.plant_steps_per_sample} RK4 substeps per sample resolve); its "
                "metrics are null.",
                "",
            ]
    return lines


def markdown(spec: Spec, runs: list[Run]) -> str:
    """``report.md``: per scenario its coupled checks, figures, metrics, contact force,
    baseline ratios and real-time factors."""
    lines = [
        f"# Simulation report: `{spec.name}`",
        "",
        f"Spec SHA-256 `{spec.sha256}`. Plant: the spec's actual parameters (seeded "
        "uncertainty, friction, hysteresis, payloads, contact), 23-bit-class encoders and "
        "differenced velocities as configured; plant integrated by fixed-step RK4 between "
        "samples. Errors after each scenario's settling window.",
        "",
    ]
    by_scenario: dict[str, list[Run]] = {}
    for r in runs:
        by_scenario.setdefault(r.scenario.name, []).append(r)
    for name, group in by_scenario.items():
        lines += [f"## Scenario `{name}`", ""]
        lines += _coupling_lines(group)
        lines += _metrics_lines(spec, name, group)
        lines += _contact_lines(name, group)
        lines += _ratio_lines(group)
        lines += _runtime_lines(group)
    return "\n".join(lines) + "\n"


def report_files(spec: Spec, runs: list[Run]) -> dict[str, bytes]:
    files: dict[str, bytes] = {}
    names = list(dict.fromkeys(r.scenario.name for r in runs))
    for name in names:
        group = [r for r in runs if r.scenario.name == name]
        files[f"{name}.png"] = scenario_figure(group)
        if _has_contact_reference(group):
            files[f"{name}_contact.png"] = contact_figure(group)
    files["report.md"] = markdown(spec, runs).encode()
    return files
