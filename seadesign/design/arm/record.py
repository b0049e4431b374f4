"""The arm-level design as synth records it (``design.json``'s ``arm_control``): the gains of
the collocated law and its coupled certificate on the nominal arm - the spec's links with the
nominal actuators - at every posture of every position scenario, with the scenario's payloads,
gravity's stiffness and the delays (``sampled_scan``). verify repeats the check on
the actual plant of each scenario (``coupled[scenario]``), contact scenarios included (their
force-mode designs cost another round of LMIs, which synth leaves to verify)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from seadesign.design.pipeline import Design
from seadesign.spec.spec import Spec


def arm_document(spec: Spec, designs: Any) -> dict[str, Any] | None:
    """``None`` unless ``robot.control.mode`` is collocated. ``designs``: a ``runs.Designs``."""
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.design.arm.energy import spec_energy_certificate
    from seadesign.design.arm.gains import collocated_control, gain_design
    from seadesign.design.arm.law import CollocatedGains
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.plants import Arm, PayloadSlot
    from seadesign.plants.nominal import nominal_arm
    from seadesign.spec.arm_control import ArmControl
    from seadesign.spec.modes import ARM_COLLOCATED, primary_controller

    if not ArmControl.of(spec.data).collocated:
        return None
    control = collocated_control(spec)
    g = CollocatedGains.of(spec, control)
    checks = {}
    laws: dict[int, Any] = {}  # one linearised law per design (scenarios of the same modes)
    controllers: dict[int, Any] = {}  # and one law for the box certificate
    for sc in spec.scenarios:
        if primary_controller(spec, sc) != ARM_COLLOCATED:
            continue  # contact scenarios: verify's coupled[...] (their force-mode designs)
        d: Design = designs.for_scenario(sc)
        slots = tuple(PayloadSlot.of(p) for p in sc.payloads)
        arm = Arm(dataclasses.replace(nominal_arm(spec), payload_slots=slots), spec.sample_time)
        postures = scenario_postures(d.spec, sc, payload_range=True)
        if id(d) not in laws:
            laws[id(d)] = linear_controller(d.spec, d, ARM_COLLOCATED)
        law = laws[id(d)]
        res = sampled_scan(d.spec, law, arm, postures)
        if id(d) not in controllers:
            controllers[id(d)] = CollocatedController(d.spec)
        z = res.worst.worst
        checks[sc.name] = {
            "stable": res.stable,
            "loops": res.n_loops,
            "slowest_mode": [z.real, z.imag],
            "slowest_time": res.time,
            "least_damping": res.least_damped.damping,
            "summary": res.summary(),
            "moving": _moving(d.spec, sc),
            "box": _box(d.spec, sc, controllers[id(d)]),
        }
    return {
        "mode": control.mode,
        "settings": dataclasses.asdict(control),
        "designed": gain_design(spec).document() if ArmControl.of(spec.data).free else None,
        "gains": {
            "Kp": g.Kp.tolist(),
            "Kp_fast": g.Kp_fast.tolist(),
            "lag_frequency": g.lag_frequency,
            "rayleigh_alpha": g.alpha,
            "rayleigh_beta": g.beta,
            "Kd": g.Kd.tolist(),
            "Ki": g.Ki.tolist(),
            "Kt": g.Kt,
            "payload_gain": g.payload_gain,
            "payload_filter": g.payload_filter,
            "disturbance_observer": g.observer,
        },
        "units": {
            "Kp": "N m/rad",
            "Kp_fast": "N m/rad",
            "Kd": "N m s/rad",
            "Ki": "N m/(rad s)",
            "lag_frequency": "rad/s",
            "rayleigh_alpha": "1/s",
            "rayleigh_beta": "s",
        },
        "coupled_nominal_arm": checks,
        "energy": spec_energy_certificate(spec, np.minimum(g.Kp, g.Kp_fast)).document(),
    }


def arm_report(doc: dict[str, Any]) -> list[str]:
    """The report.md section of ``arm_document``'s result."""
    g = doc["gains"]
    lines = [
        "## Arm-level design (`robot.control.mode: collocated`)",
        "",
        "Position scenarios run the collocated law (`seadesign/design/arm/law.py`); force "
        "scenarios the per-joint law above.",
        "",
        "| joint | Kp (N m/rad) | Kp above the lag | Kd (N m s/rad) | Ki (N m/(rad s)) |",
        "|---|---|---|---|---|",
    ]
    for i, (kp, kf, kd, ki) in enumerate(zip(g["Kp"], g["Kp_fast"], g["Kd"], g["Ki"], strict=True)):
        lines.append(f"| {i} | {kp:.4g} | {kf:.4g} | {kd:.4g} | {ki:.4g} |")
    lines += [
        "",
        f"Lag corner {g['lag_frequency']:g} rad/s (0: none); Rayleigh link damping through the "
        f"motors alpha {g['rayleigh_alpha']:g} 1/s, beta {g['rayleigh_beta']:g} s "
        "(damping ratio alpha/(2w) + beta w/2 on a link mode at w). "
        f"Torque feedback Kt {g['Kt']:g}, payload estimate gain {g['payload_gain']:g} 1/s "
        f"(residual filter {g['payload_filter']:g} rad/s), matched DOb "
        f"{'on' if g['disturbance_observer'] else 'off'}.",
        "",
        "Coupled certificate on the nominal arm:",
        "",
    ]
    for name, c in doc["coupled_nominal_arm"].items():
        verdict = "stable" if c["stable"] else "UNSTABLE"
        lines.append(f"- `{name}`: **{verdict}**; {c['summary']}")
        box = c.get("box")
        if box is not None:
            verdict = "stable" if box["stable"] else "UNSTABLE"
            lines.append(
                f"  - over the tolerance box: **{verdict}** at the worst point found; "
                f"{box['summary']}"
            )
    if "energy" in doc:
        from seadesign.design.arm.energy import EnergyCertificate

        energy = EnergyCertificate(**{k: _tuples(v) for k, v in doc["energy"].items()})
        lines += [
            "",
            "Energy certificate of the nonlinear arm (`seadesign/design/arm/energy.py`: the "
            "potential of springs, motor PD and gravity is strictly convex where K_s + dg/dq > 0, "
            "so V = kinetic + potential energy is a Lyapunov function for every posture history "
            "in the box; sampling, delay and the observers are the sampled check's):",
            "",
            f"- {energy.summary()}",
        ]
    lines.append("")
    return lines


def _tuples(v: Any) -> Any:
    """JSON lists back to the tuples of a dataclass."""
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def _moving(spec: Spec, sc: Any) -> dict[str, Any]:
    """The loop along the scenario's motion on the nominal arm (``motion.nominal_motion``):
    the check verify repeats on the actual plant (``moving[scenario]``)."""
    from seadesign.design.arm.motion import nominal_motion

    g = nominal_motion(spec, sc)
    return {
        "holds": g.holds,
        "worst_rate": g.worst_rate if np.isfinite(g.worst_rate) else None,
        "error_share": g.error_share,
        "summary": g.summary(),
    }


def _box(spec: Spec, sc: Any, controller: Any) -> dict[str, Any] | None:
    """The coupled loop over the tolerance box (``box_certificate``: the worst point found, the
    Lyapunov cell about it), which verify repeats (``coupled_box[scenario]``); None without a
    box."""
    from seadesign.design.arm.box_certificate import box_certificate
    from seadesign.design.arm.box_model import scenario_loops, tolerance_box

    if tolerance_box(spec).dim == 0:
        return None
    return box_certificate(scenario_loops(spec, sc, controller, SYNTH_BOX_LOOPS)).document()


#: synth's box search runs on this many of a scenario's loops, spread over it (verify's
#: ``coupled_box[...]`` on all of them): planar3's 135 / 378 loops cost 6 / 16 s there.
SYNTH_BOX_LOOPS = 48
