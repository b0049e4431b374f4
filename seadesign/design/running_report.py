"""The report's section on the loop that runs: the implementation assumptions, the sampled-loop
certificate, the torque-limit figures and (force joints) the force tracking bandwidth."""

from __future__ import annotations

import math

from seadesign.design.pipeline import JointDesign
from seadesign.design.sampled_certificate import DELAY_MARGIN_SAMPLES
from seadesign.design.saturation import torque_limit_certificate
from seadesign.spec.implementation import describe_implementation


def running_section(jd: JointDesign) -> list[str]:
    """Markdown lines for one joint (empty if the joint was not certified on its sampled loop)."""
    c = jd.sampled
    if c is None:
        return []
    syn = jd.synthesis
    tc = torque_limit_certificate(
        syn.K, syn.P, syn.X, jd.model.flat_output_gain, syn.output, jd.spec.torque_limit
    )
    p = c.worst_parameters
    dm = (
        f"{c.delay_margin * 1e3:.4g} ms"
        if math.isfinite(c.delay_margin)
        else f"more than {DELAY_MARGIN_SAMPLES:g} samples"
    )
    status = "holds" if c.holds else "DOES NOT HOLD (written as fragile; verify fails it)"
    lines = [
        "### The loop that runs (sampled, delayed, estimated velocities)",
        "",
        f"Assumed: {describe_implementation(jd.spec.implementation)}. The exact discrete loop "
        "(plant discretised with the torque held and switching after the delay, the exported "
        f"controller, the velocity estimator) **{status}**:",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| worst spectral radius (delay interval x tolerance box) | {c.worst_radius:.6g} "
        f"(limit {c.limit:.6g} = exp(-{c.min_decay_rate:g} T)) |",
        f"| worst-case decay rate | {c.worst_decay_rate:.4g} 1/s at delay "
        f"{c.worst_delay * 1e3:.3g} ms, k {p.stiffness:.5g}, J {p.motor_inertia:.5g}, "
        f"m {p.link_inertia:.5g} |",
        f"| nominal, no delay | spectral radius {c.nominal_zero_delay_radius:.6g} |",
        f"| discrete delay margin (nominal) | {dm} |",
    ]
    if math.isfinite(jd.force_bandwidth):
        lines.append(
            f"| force tracking bandwidth (+-3 dB, rigid environment, delay "
            f"{c.max_delay * 1e3:.3g} ms) | {jd.force_bandwidth:.4g} Hz |"
        )
    if not math.isnan(jd.torque_noise):
        lines.append(
            f"| torque the encoder quantum and angle noise command (rms, nominal, delay "
            f"{c.max_delay * 1e3:.3g} ms) | {jd.torque_noise:.3g} N m |"
        )
    lines.append("")
    if jd.adjustment:
        lines += [f"Note: {jd.adjustment}.", ""]
    if math.isfinite(tc.torque_limit):
        lines += [
            f"Torque limit {tc.torque_limit:g} N m: inside the ultimate-bound ellipsoid the "
            f"feedback torque is at most {tc.invariant_set_torque:.4g} N m "
            f"({'covered' if tc.covers else 'NOT covered'}). Largest initial tracking error "
            "absorbed without saturating the feedback share (Lyapunov level "
            f"{tc.level:.4g}): link angle {tc.max_angle_error:.3g} rad with velocities "
            f"matched, link velocity {tc.max_velocity_error:.3g} rad/s with angles matched, "
            f"{jd.output_name} {tc.max_output_error:.3g} {jd.output_unit} in the "
            "least-energy direction; feedforward torque comes on top.",
            "",
        ]
    else:
        lines += [
            "No torque_limit: nothing bounds the torque a large initial error commands "
            f"(inside the ultimate-bound ellipsoid the feedback share stays below "
            f"{tc.invariant_set_torque:.4g} N m).",
            "",
        ]
    return lines
