"""The human report of a design: ``report.md`` with PNG plots (pole map, Bode plots:
``figures``, drawn by ``figure_workers``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from seadesign.design.figure_workers import KINDS, FigureWorkers, drawn_figures

if TYPE_CHECKING:  # the design modules import cvxpy: figure workers forked early must not
    from seadesign.design.certificate import Certificate
    from seadesign.design.pipeline import Design, JointDesign


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _vec(v: Any) -> str:
    return "[" + ", ".join(_fmt(float(x)) for x in np.asarray(v).reshape(-1)) + "]"


def _pole(p: complex) -> str:
    if abs(p.imag) < 1e-9 * max(abs(p), 1.0):
        return _fmt(p.real)
    return f"{_fmt(p.real)} {'+' if p.imag >= 0 else '-'} {_fmt(abs(p.imag))}j"


def _matrix(M: Any) -> list[str]:
    rows = np.atleast_2d(np.asarray(M))
    return ["    " + "  ".join(f"{float(x):12.5g}" for x in row) for row in rows]


def _certificate_lines(cert: Certificate) -> list[str]:
    """The re-checked certificate of the synthesis as a table (``certificate.recheck``)."""
    return [
        f"Certificate ({'passed' if cert.passed else 'FAILED'}; LMIs must be below "
        f"{-cert.threshold:.3g}):",
        "",
        "| check | value |",
        "|---|---|",
        f"| min eig P (scaled) | {cert.P_min_eig:.4g} |",
        f"| min eig Q of Eq. (18) (scaled) | {cert.Q_min_eig:.4g} |",
        f"| decay LMI max eig | {cert.decay_max_eig:.4g} |",
        f"| disk LMI max eig | {cert.disk_max_eig:.4g} |",
        f"| sector LMI max eig | {cert.sector_max_eig:.4g} |",
        f"| invariant-ellipsoid LMI max eig | {cert.ellipsoid_max_eig:.4g} |",
        f"| pole margins: decay / frequency / damping | {cert.pole_decay_margin:.4g} rad/s / "
        f"{cert.pole_frequency_margin:.4g} rad/s / {cert.pole_damping_margin:.4g} |",
        "",
    ]


def _margins_lines(jd: JointDesign) -> list[str]:
    """The margins of the continuous nominal loop at the plant input, as a table."""
    mg = jd.margins
    return [
        "### Margins of the continuous nominal loop (plant input)",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| gain margin (increase) | {mg.gain_margin_db:.4g} dB |",
        f"| gain-reduction margin | {mg.gain_reduction_margin_db:.4g} dB at "
        f"{mg.gain_reduction_frequency:.4g} rad/s |",
        f"| phase margin | {mg.phase_margin_deg:.4g} deg at {mg.gain_crossover:.4g} rad/s |",
        f"| delay margin | {mg.delay_margin * 1e3:.4g} ms |",
        f"| min abs(1 + L) | {mg.stability_margin:.4g} |",
        f"| feedback bandwidth to {mg.bandwidth_output} | {mg.bandwidth:.4g} rad/s "
        f"({mg.bandwidth / (2 * math.pi):.4g} Hz) |",
        "",
    ]


def joint_section(jd: JointDesign) -> list[str]:
    """One joint's section: parameters, Brunovsky form, observer, state feedback and its
    certificate, the ultimate bound and what it rests on, the loop that runs, margins, figures."""
    from seadesign.design.document import assumptions
    from seadesign.design.running_report import running_section

    j, m, syn, obs = jd.spec, jd.model, jd.synthesis, jd.observer
    n = j.nominal
    lines = [
        f"## Joint `{j.name}` ({j.mode.value} control)",
        "",
        "| parameter | value |",
        "|---|---|",
        f"| J_n, b_Jn | {_fmt(n.motor_inertia)} kg m^2, {_fmt(n.motor_damping)} N m s/rad |",
        f"| k_n | {_fmt(n.stiffness)} N m/rad |",
        f"| m_n, b_mn | {_fmt(n.link_inertia)} kg m^2, {_fmt(n.link_damping)} N m s/rad |",
        "",
        "### Brunovsky form (Eqs. 13-14)",
        "",
        f"Flat output xi1 = {_fmt(m.flat_output_gain)} * qm. a_c^T = {_vec(m.a_c)}; "
        f"scaled condition numbers: controllability {_fmt(m.ctrb_condition)}, "
        f"T {_fmt(m.T_condition)}.",
        "",
        "```",
        "T =",
        *_matrix(m.T),
        "```",
        "",
        "### Disturbance observer (Eqs. 9-12)",
        "",
        f"Poles {', '.join(_pole(p) for p in obs.poles)}; gains L = {_vec(obs.L)}.",
        f"Estimation-error bounds ({'exact' if obs.bounds_exact else 'numerical L1 norm'}):"
        f" matched {_vec(jd.estimation_bounds.matched)}, mismatched "
        f"{_vec(jd.estimation_bounds.mismatched)} (N m, N m/s, N m/s^2).",
        "",
        "### State feedback (Eq. 18)",
        "",
        f"K = {_vec(syn.K)}",
        "",
        f"Closed-loop error poles: {', '.join(_pole(p) for p in syn.closed_loop_poles)} rad/s.",
        "",
        *_certificate_lines(syn.certificate),
        "### Ultimate bound",
        "",
        f"**|{jd.output_name}| <= {syn.output_bound:.4g} {jd.output_unit}** after transients "
        f"(feedback torque |K e| <= {syn.feedback_bound:.4g} N m), provided that:",
        "",
        *[f"- {a}" for a in assumptions(jd)],
        "",
        *running_section(jd),
        *_margins_lines(jd),
        *(["### Warnings", "", *[f"- {w}" for w in jd.warnings], ""] if jd.warnings else []),
        f"![pole map]({j.name}_poles.png)",
        f"![Bode of the loop and the closed loop]({j.name}_bode.png)",
        "",
    ]
    return lines


def markdown(d: Design) -> str:
    s = d.spec
    head = [
        f"# Design report: `{s.name}`",
        "",
        f"Spec SHA-256 `{s.sha256}`; sample time {s.sample_time:g} s; {len(s.joints)} joint(s).",
        "Method: Sariyildiz, *A Unified Robust Motion Controller Synthesis for Compliant Robots "
        "Driven by Series Elastic Actuators*: second-order DOb, Brunovsky-form state feedback, "
        "K and P of Eq. (18) from LMI regions (Chilali & Gahinet 1996) and an invariant "
        "ellipsoid.",
        "",
        "| joint | mode | K | fastest error pole | ultimate bound | phase margin | delay margin "
        "| bandwidth |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for jd in d.joints:
        mg = jd.margins
        head.append(
            f"| {jd.spec.name} | {jd.spec.mode.value} | {_vec(jd.synthesis.K)} | "
            f"{max(abs(p) for p in jd.synthesis.closed_loop_poles):.4g} rad/s | "
            f"{jd.synthesis.output_bound:.3g} {jd.output_unit} | {mg.phase_margin_deg:.3g} deg | "
            f"{mg.delay_margin * 1e3:.3g} ms | {mg.bandwidth:.4g} rad/s |"
        )
    head.append("")
    body = [line for jd in d.joints for line in joint_section(jd)]
    return "\n".join(head + body) + "\n"


def report_files(
    d: Design, workers: int | None = None, figures: FigureWorkers | None = None
) -> dict[str, bytes]:
    """``report.md`` and its PNGs, ready to be written.

    Figures are independent, so with several cores they are rendered in other processes
    (matplotlib draws on one core; a figure costs ~0.1-0.2 s): ``figures`` (started early by
    the caller) or else a pool forked here. The bytes do not depend on where a figure was drawn.
    """
    drawn = drawn_figures(d, workers, figures)
    files = {
        n: drawn[n] for jd in d.joints for n in (f"{jd.spec.name}_{k}.png" for k in KINDS[::-1])
    }
    files["report.md"] = markdown(d).encode()
    return files
