"""The postures a scenario takes the arm through, at which the coupled checks linearise it
(``coupling.scan``, ``sampled_scan.sampled_scan``) and the energy certificate boxes it
(``energy``): link angles, attached payloads and the contact's normal force over time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from seadesign.spec.spec import Mode, Spec

if TYPE_CHECKING:
    from seadesign.spec.scenarios import Scenario

Array = NDArray[np.float64]


#: Postures sampled per scenario by ``scenario_postures`` (uniform in time, plus both sides of
#: every payload attachment): the reference moves smoothly, and M(q) with it, over seconds.
POSTURE_SAMPLES = 41


@dataclass(frozen=True)
class Posture:
    time: float
    q: Array  # link angles
    payload: Array  # payload masses attached at this time (kg)
    normal_force: float | None = None  # the tip presses on the ball with this (N); None: free


def scenario_postures(
    spec: Spec, sc: Scenario, samples: int = POSTURE_SAMPLES, payload_range: bool = False
) -> list[Posture]:
    """Where a scenario takes the arm: position joints at their reference (which the
    controller tracks to millimetres when it works), force joints at the initial posture (a
    contact holds them near it); payloads attached from their time on, or with
    ``payload_range`` at every posture with each of ``PAYLOAD_FRACTIONS`` of the declared
    masses: the payload range the spec declares, at any time."""
    from seadesign.spec.modes import contact_task, scenario_modes
    from seadesign.spec.references import sample

    n = len(spec.joints)
    q0 = np.array(sc.initial if sc.initial is not None else [0.0] * n, dtype=np.float64)
    masses = np.array([p.mass for p in sc.payloads], dtype=np.float64)
    attach = np.array([p.time for p in sc.payloads], dtype=np.float64)
    eps = 1e-6 * sc.duration
    times = np.linspace(0.0, sc.duration, samples)
    extra = [t for a in attach for t in (a - eps, a + eps) if 0.0 <= t <= sc.duration]
    times = np.unique(np.concatenate([times, np.array(extra, dtype=np.float64)]))
    Q = np.tile(q0, (times.size, 1))
    for i, (ref, mode) in enumerate(zip(sc.references, scenario_modes(spec, sc), strict=True)):
        if mode is Mode.POSITION:
            Q[:, i] = sample(ref, times, float(q0[i]))[:, 0]
    # A force scenario presses the tip on its ball with the intended contact force (or holds
    # it touching, with no force given): its postures are in contact.
    pressed: list[float | None] = [None] * times.size
    if sc.ball is not None and contact_task(spec, sc):
        f = (
            sample(sc.contact_force, times, 0.0)[:, 0]
            if sc.contact_force is not None
            else np.zeros(times.size)
        )
        pressed = [max(float(v), 0.0) for v in f]
    if not payload_range or masses.size == 0:
        return [
            Posture(float(t), Q[k], np.where(attach <= t, masses, 0.0), pressed[k])
            for k, t in enumerate(times)
        ]
    return [
        Posture(float(t), Q[k], f * masses, pressed[k])
        for k, t in enumerate(times)
        for f in PAYLOAD_FRACTIONS
    ]


#: ``scenario_postures(payload_range=True)``: the scenario's payloads, together, at these
#: fractions of their declared masses at every posture (none, half, all: a payload lighter than
#: declared, or one that lands earlier or later than the scenario says).
PAYLOAD_FRACTIONS = (0.0, 0.5, 1.0)
