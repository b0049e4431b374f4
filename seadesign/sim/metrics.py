"""Performance metrics of a closed-loop run, per joint (errors in rad or N m, SI throughout).

After the settling window (``t >= settle``): RMS and maximum absolute error of the controlled
quantity (link angle or spring torque). Over the whole run: settling time (the last time the
error leaves the band ``SETTLING_BAND`` times the reference's range, or the
``MIN_BAND`` floor; 0 if it never leaves), overshoot (largest excursion beyond the final
reference value after the last move, in its direction, relative to that move; only for
references that end on a constant target, else null), peak and RMS motor torque, and the
time spent in saturation. Position joints of an arm also get what exact tracking of their
reference needs of the drive on this plant (``reference_peak_torque``) and how long that is
above the torque limit (``reference_over_limit_time``): where no law tracks exactly.

Force scenarios with a ``contact_force`` reference also get ``contact_force`` metrics: RMS and
maximum absolute error (N) of the normal contact force (the force along the ball's outward
normal at the tip, friction excluded) against that reference after the settling window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from seadesign.results import SimulationResult

#: Settling band, as a fraction of the reference's range (the usual 2 % criterion).
SETTLING_BAND = 0.02
#: Floor of the band for references that do not move (rad or N m).
MIN_BAND = 1e-4


def joint_metrics(res: SimulationResult, i: int) -> dict[str, Any]:
    t = res.t
    e = res.error[:, i]
    ref = res.reference[:, i]
    u = res.motor_torque[:, i]
    after = t >= res.settle_time
    span = float(np.ptp(ref))
    band = max(SETTLING_BAND * span, MIN_BAND)
    outside = np.nonzero(np.abs(e) > band)[0]
    settling = float(t[outside[-1]] - t[0]) if outside.size else 0.0
    overshoot: float | None = None  # only for references that end on a constant target
    tail = ref[-max(2, ref.size // 5) :]
    if span > 0 and float(np.ptp(tail)) == 0.0:
        final = float(ref[-1])
        changing = np.nonzero(np.diff(ref) != 0)[0]  # samples where the reference moves
        k = len(changing) - 1
        while k > 0 and changing[k - 1] == changing[k] - 1:
            k -= 1  # back to the start of the last transition
        begin = int(changing[k])
        move = final - float(ref[begin])
        if move != 0:
            y = res.controlled[begin:, i]
            beyond = (y - final) * np.sign(move)
            overshoot = max(float(np.max(beyond)) / abs(move) * 100.0, 0.0)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    return {
        "quantity": "link_angle" if res.modes[i] == "position" else "spring_torque",
        "unit": "rad" if res.modes[i] == "position" else "N m",
        "rms_error": float(np.sqrt(np.mean(e[after] ** 2))),
        "max_error": float(np.max(np.abs(e[after]))),
        "settling_time": settling,
        "overshoot_percent": overshoot,
        "peak_torque": float(np.max(np.abs(u))),
        "rms_torque": float(np.sqrt(np.mean(u**2))),
        "saturation_time": float(np.count_nonzero(res.saturated[:, i]) * dt),
        **_demand_metrics(res, i, dt),
    }


def _demand_metrics(res: SimulationResult, i: int, dt: float) -> dict[str, float | None]:
    """What exact tracking of the reference needs of joint ``i``'s drive on this plant (N m)
    and how long that exceeds its torque limit (s): there no law tracks exactly, and the error
    or the saturation is the reference's (``sim.torque_bound`` bounds the error). Null where not
    computed (force joints, contact)."""
    if res.demand is None or not np.isfinite(res.demand[:, i]).all():
        return {"reference_peak_torque": None, "reference_over_limit_time": None}
    d = np.abs(res.demand[:, i])
    limit = math.inf if res.torque_limit is None else float(res.torque_limit[i])
    return {
        "reference_peak_torque": float(d.max()),
        "reference_over_limit_time": float(np.count_nonzero(d > limit) * dt),
    }


def contact_metrics(res: SimulationResult) -> dict[str, Any] | None:
    """Normal contact force against the scenario's ``contact_force`` reference after the
    settling window (N): ``contact_force_rms_error``, ``contact_force_max_error``, and the mean
    normal force there; None without a contact-force reference."""
    if res.contact_force_reference is None or res.contact_normal_force is None:
        return None
    after = res.t >= res.settle_time
    e = res.contact_normal_force[after] - res.contact_force_reference[after]
    return {
        "unit": "N",
        "contact_force_rms_error": float(np.sqrt(np.mean(e**2))),
        "contact_force_max_error": float(np.max(np.abs(e))),
        "mean_normal_force": float(np.mean(res.contact_normal_force[after])),
    }


def metrics(res: SimulationResult) -> dict[str, Any]:
    out: dict[str, Any] = {
        "joints": {name: joint_metrics(res, i) for i, name in enumerate(res.joint_names)}
    }
    contact = contact_metrics(res)
    if contact is not None:
        out["contact_force"] = contact
    return out


def demand_notes(res: SimulationResult) -> list[str]:
    """One sentence per joint whose reference needs more than its torque limit on this plant
    (``reference_over_limit_time`` > 0): where no law tracks the reference exactly."""
    out: list[str] = []
    if res.demand is None or res.torque_limit is None:
        return out
    dt = float(np.median(np.diff(res.t))) if res.t.size > 1 else 0.0
    for i, name in enumerate(res.joint_names):
        m = _demand_metrics(res, i, dt)
        over = m["reference_over_limit_time"]
        if over:
            out.append(
                f"{res.scenario}: exact tracking of the {name}'s reference needs "
                f"{m['reference_peak_torque']:.3g} N m of its {res.torque_limit[i]:.3g} N m, for "
                f"{over:.3g} s on this plant: no law tracks it exactly there"
            )
    return out
