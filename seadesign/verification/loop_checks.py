"""Checks on closed loops: the coupled arm's linearised stability along each scenario
(``coupled[scenario]``), the compiled controller in the loop against the Python loop
(``closed_loop[scenario]``, SIL) and the scenario's requirements on the compiled controller's
loop (``requirements[scenario]``)."""

from __future__ import annotations

import math
from typing import Any

from seadesign.verification.check import Check, Session

#: Closed-loop SIL: encoder rounding lets last-bit differences part the trajectories at the
#: quantisation level (measured 2e-4 relative on the rms error).
CLOSED_LOOP_RTOL = 1e-2


def check_coupled(session: Session, sc: Any) -> Check:
    """The controllers of every joint on the coupled arm, as they run (``sampled_scan``:
    sampled, delayed, velocity estimators, gravity's stiffness, payloads) at every posture of
    the scenario. A failing detail adds why for the paper's law: the spread of ``eig(m_n^-1
    M)`` against the link inertia the joints tolerate alone (continuous ``scan``). With
    ``robot.control.min_damping`` every mode's damping ratio must also reach it."""
    from seadesign.design.arm.coupling import scan
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.spec.arm_control import ArmControl
    from seadesign.spec.modes import PAPER_LAW, primary_controller

    d, plant = session.setup(sc, model=True)
    spec = d.spec
    postures = scenario_postures(spec, sc, payload_range=True)
    primary = primary_controller(session.spec, sc)
    res = sampled_scan(spec, linear_controller(spec, d, primary, sc), plant.arms[0], postures)
    detail = f"{primary}: {res.summary()}"
    if not res.stable and primary == PAPER_LAW:
        detail += f"; continuous, without delay: {scan(d, plant.arms[0], postures).summary()}"
    required = ArmControl.of(spec.data).min_damping
    damped = res.least_damped.damping >= required
    if required > 0.0:
        detail += f" ({'>=' if damped else 'BELOW'} robot.control.min_damping {required:g})"
    return Check(f"coupled[{sc.name}]", res.stable and damped, res.worst.worst.real, 0.0, detail)


def check_closed_loop(session: Session, sc: Any) -> Check:
    from seadesign.design.pipeline import discretise
    from seadesign.embedded.sil import CompiledController
    from seadesign.sim.metrics import metrics
    from seadesign.sim.simulate import simulate
    from seadesign.spec.modes import ARM_COLLOCATED, ARM_CONTACT, primary_controller

    spec = session.spec
    d, plant = session.setup(sc)
    py = metrics(session.python_run(sc))
    primary = primary_controller(spec, sc)
    if primary == ARM_CONTACT and sc.ball is not None:
        from seadesign.embedded.sil import CompiledArmForceController

        cj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
        compiled: Any = CompiledArmForceController(
            spec.name, d.spec, cj, (sc.ball.x, sc.ball.y), "float64"
        )
    elif primary == ARM_COLLOCATED:  # the arm-level law's exported C (codegen.arm)
        from seadesign.embedded.sil import CompiledArmController

        compiled = CompiledArmController(spec.name, spec, "float64")
    else:
        cj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
        compiled = CompiledController(spec.name, cj, "float64")
    cm = metrics(simulate(d.spec, sc, compiled, plant))
    session.c_metrics[sc.name] = cm
    worst, where = 0.0, ""
    for j, m in py["joints"].items():
        a, b = m["rms_error"], cm["joints"][j]["rms_error"]
        rel = (
            abs(b - a) / max(abs(a), 1e-300)
            if math.isfinite(a) and math.isfinite(b)
            else (0.0 if (math.isnan(a) and math.isnan(b)) else math.inf)
        )
        if rel >= worst:
            worst, where = rel, j
    return Check(
        f"closed_loop[{sc.name}]",
        worst <= CLOSED_LOOP_RTOL,
        worst,
        CLOSED_LOOP_RTOL,
        f"rms error of C vs Python closed loop (worst joint {where})",
    )


#: Requirement keys and the metric each limits.
REQUIREMENTS = {
    "max_error": "max_error",
    "rms_error": "rms_error",
    "settling_time": "settling_time",
    "max_torque": "peak_torque",
    "max_saturation_time": "saturation_time",
}


def check_requirements(session: Session, sc: Any) -> Check:
    """The compiled controller's closed-loop metrics against the scenario's requirements."""
    m = session.c_metrics.get(sc.name)
    if m is None:
        return Check(f"requirements[{sc.name}]", False, None, None, "no closed-loop run")
    worst, worst_text, failures = -math.inf, "", []
    explained: set[str] = set()  # joints whose infeasible reference a failure already names
    for req in sc.requirements:
        got = m["joints"][req["joint"]]
        for key, metric in REQUIREMENTS.items():
            if key not in req:
                continue
            value = got[metric]
            limit = req[key]
            if not math.isfinite(value):
                ratio = math.inf
            elif limit == 0.0:
                ratio = 0.0 if value == 0.0 else math.inf
            else:
                ratio = value / limit
            text = f"{req['joint']}.{key} {value:.3g} vs {req[key]:.3g}"
            if ratio > worst:
                worst, worst_text = ratio, text
            if not ratio <= 1.0:
                over = got.get("reference_over_limit_time")
                if over and req["joint"] not in explained:
                    # the reference itself is infeasible on this plant: say so, once per joint
                    text += (
                        f" (exact tracking of its reference needs "
                        f"{got['reference_peak_torque']:.3g} N m, above the joint's torque limit "
                        f"for {over:.3g} s)"
                    )
                    explained.add(req["joint"])
                failures.append(text)
    return Check(
        f"requirements[{sc.name}]",
        not failures,
        worst,
        1.0,
        ("failed: " + "; ".join(failures)) if failures else f"worst {worst_text}",
    )


def check_energy(doc: dict[str, Any], session: Session) -> Check:
    """``energy[arm]``: the energy certificate of the collocated law recomputed
    (``arm_energy.spec_energy_certificate``) with the design's motor PD stiffness (design.json's
    ``arm_control.gains.Kp``; the spec's gains for a design made from a spec here): ``K_s +
    dg/dq > 0`` over the postures and the mass ranges, with the grid's bound; the PD's stiffness
    the lower of its DC and its above-the-lag value."""
    import numpy as np

    from seadesign.design.arm.energy import spec_energy_certificate
    from seadesign.design.arm.gains import collocated_gains

    spec = session.spec
    gains = (doc.get("arm_control") or {}).get("gains")
    if gains is not None:
        Kp = np.minimum(np.array(gains["Kp"]), np.array(gains.get("Kp_fast", gains["Kp"])))
    else:
        g = collocated_gains(spec)
        Kp = np.minimum(g.Kp, g.Kp_fast)
    cert = spec_energy_certificate(spec, Kp)
    return Check("energy[arm]", cert.holds, cert.margin, cert.grid_bound, cert.summary())
