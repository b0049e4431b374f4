"""What exact tracking of a reference needs of the drives, on the plant that runs: where a
scenario asks more torque than a joint has, saturation is the reference's and not the law's
(and without preview so is the error it forces, ``sim.torque_bound``).

Per joint of an arm, along the link reference jet ``r = [q, q', q'', q''', q'''']`` with the
payloads attached as the run attaches them, from the plant's own equations
(``plants.symbolic._dynamics``, no contact):

    tau_L = M q'' + C q' + g + bL q' + f_L(q')        what each spring must carry
    th_r  = q + tau_L / k                              the motor angle that gives it
    u_r   = J th_r'' + bJ th_r' + f_J(th_r') + tau_L

with ``th_r' = q' + tau_L' / k``, ``th_r'' = q'' + tau_L'' / k`` and ``tau_L'``, ``tau_L''``
the exact derivatives of the smooth part ``M q'' + C q' + g + bL q'``
(``plants.symbolic.inverse_dynamics_jets``). Left out: the friction's derivatives (its levels
enter ``tau_L``; at a reversal they step, which the plant meets by sticking, not by an impulse
of motor acceleration; elsewhere its slopes add up to ~1 N m on planar3, none at the wrist's
peak), a payload's landing (a step of ``tau_L``, met by the law's feedback), the hysteresis (at
most its ``max_torque``) and contact: a scenario with a ball gets no demand.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.plants import ArmParameters
from seadesign.plants.compiled import Lifted, lifted
from seadesign.plants.symbolic import friction_torque, inverse_dynamics_jets
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Mode

Array = NDArray[np.float64]


@lru_cache(maxsize=16)
def drive_demand(p: ArmParameters) -> ca.Function:
    """``(r, w) -> u_r`` of the module docstring: ``r`` per joint ``[q, q', q'', q''',
    q'''']`` (joint-major, 5n), ``w`` the payload masses (cached per parameter set)."""
    n, P = p.n_joints, p.n_payloads
    r, w = ca.SX.sym("r", 5 * n), ca.SX.sym("w", P)
    tau, d1, d2, _, _ = inverse_dynamics_jets(p)(r, w)
    u = []
    for i, (a, fm, fl) in enumerate(
        zip(p.actuators, p.motor_friction, p.link_friction, strict=True)
    ):
        dq, ddq, d3q = r[5 * i + 1], r[5 * i + 2], r[5 * i + 3]
        tau_l = tau[i] + a.link_damping * dq + friction_torque(fl, dq)
        dth = dq + (d1[i] + a.link_damping * ddq) / a.stiffness
        ddth = ddq + (d2[i] + a.link_damping * d3q) / a.stiffness
        u.append(a.motor_inertia * ddth + a.motor_damping * dth + friction_torque(fm, dth) + tau_l)
    return ca.Function("arm_drive_demand", [r, w], [ca.vertcat(*u)], ["r", "w"], ["u"])


def reference_demand(
    arms: Sequence[Any],
    joint_of_arm: Sequence[tuple[int, ...]],
    modes: tuple[Mode, ...],
    sc: Scenario,
    t: Array,
    R: Array,
    cache: dict[bytes, Array] | None = None,
) -> Array:
    """(N, n): ``u_r`` for each joint of an all-position arm (``arms``: the plant's ``Arm`` or
    ``MujocoArm``, with their joints ``joint_of_arm``), ``R`` the (N, 5n) reference jets the run
    gave the controller, the payloads attached from the sample at their time on (as
    ``simulate`` attaches them); NaN for the joints of other arms, and for every joint in a
    scenario with a ball (the contact force is not modelled here). ``cache``: the plant's store
    of earlier results (``actual_plant.Plant.demands``), so that the controllers run on one plant
    (``--baselines``) share one evaluation of the same reference."""
    key = hashlib.sha256(repr((sc.name, modes)).encode() + t.tobytes() + R.tobytes()).digest()
    if cache is not None and key in cache:
        return cache[key]
    out = np.full((t.size, len(modes)), np.nan)
    if sc.ball is not None:
        return out
    attach_at = np.array([p.time for p in sc.payloads])
    masses = np.array([p.mass for p in sc.payloads])
    for arm, js in zip(arms, joint_of_arm, strict=True):
        if not all(modes[j] is Mode.POSITION for j in js):
            continue
        jets = np.concatenate([R[:, 5 * j : 5 * j + 5] for j in js], axis=1)
        if arm.n_payloads:
            W = np.where(t[:, None] >= attach_at[None, :] - 1e-12, masses[None, :], 0.0)
        else:
            W = np.zeros((t.size, 0))
        out[:, list(js)] = _along(arm.params, jets, W)
    if cache is not None:
        cache[key] = out
    return out


@lru_cache(maxsize=16)
def _compiled_demand(p: ArmParameters) -> Lifted | None:
    """``drive_demand(p)`` as its compiled template (``plants.compiled.lifted``), or None."""
    return lifted(drive_demand(p))


def _along(p: ArmParameters, jets: Array, W: Array) -> Array:
    """``drive_demand(p)(r, w)`` at every row of ``jets`` and ``W``, (N, n): in the compiled
    template (the same arithmetic, a few ms for 20,001 samples against ~0.2 s in CasADi's VM)
    where there is one."""
    fn = _compiled_demand(p)
    if fn is None:
        f = drive_demand(p).map(jets.shape[0])
        return np.asarray(f(jets.T, W.T), dtype=np.float64).T
    return fn.rows([jets, W])[0]
