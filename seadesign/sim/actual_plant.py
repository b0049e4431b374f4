"""The actual plant of a spec's scenario, which ``simulate`` runs: the nominal parameters
perturbed by the spec's uncertainty (uniform, relative, from its explicit seed) and overridden by
its explicit values, with friction, hysteresis, the payload slots and the ball; one arm (a robot)
or one single-link bench per joint, integrated by the CasADi model or by MuJoCo (``engine``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.plants import (
    Actuator,
    Arm,
    ArmParameters,
    Ball,
    Friction,
    Hysteresis,
    Link,
    PayloadSlot,
)
from seadesign.plants.engines import make_arm
from seadesign.spec.references import sample
from seadesign.spec.scenarios import UNCERTAIN_KEYS, Scenario
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: Smoothing velocity of the friction law's tanh (rad/s): far below the velocities of the
#: scenarios (~0.1-1 rad/s), so friction is near-ideal Coulomb/Stribeck outside stiction. At
#: 1e-3 the stiction slope became the fastest plant mode (33 RK4 substeps per sample on the arm
#: instead of ~6) while the bench metrics moved by < 7 % (rms error 2.95e-4 vs 2.78e-4 rad).
FRICTION_SMOOTHING = 1e-2
#: A bench (no robot section) has a link of this length for the 2D view (m); it has no mass of
#: its own: its inertia is the joint's link inertia.
BENCH_LINK_LENGTH = 0.4


@dataclass(frozen=True)
class Plant:
    """The actual plant of a spec: one arm, or one single-link bench per joint."""

    arms: tuple[Arm, ...]
    joint_of_arm: tuple[tuple[int, ...], ...]  # joints (spec indices) of each arm
    stiffness: Array  # actual k per joint (for the actual spring torque)
    slots: tuple[PayloadSlot, ...]
    engine: str = "casadi"  # PLANTS: the arms are ``Arm`` (casadi) or ``MujocoArm`` (mujoco)
    demands: dict[bytes, Array] = field(default_factory=dict, compare=False, repr=False)


def actual_parameters(spec: Spec, ball: Ball | None, slots: tuple[PayloadSlot, ...]) -> Any:
    """The simulated plant's parameters: nominal values perturbed by the spec's uncertainty
    (uniform, relative, seeded) and overridden by explicit values."""
    data = spec.data
    actual = data.get("actual") or {}
    unc = actual.get("uncertainty") or {}
    rng = np.random.default_rng(spec.actual_seed)
    n = len(spec.joints)
    # One draw per joint and key, in a fixed order, whether used or not: adding an explicit
    # value for one parameter does not change the draws of the others.
    draws = rng.uniform(-1.0, 1.0, size=(n, len(UNCERTAIN_KEYS)))
    factor = {k: 1.0 + unc.get(k, 0.0) * draws[:, i] for i, k in enumerate(UNCERTAIN_KEYS)}
    explicit = actual.get("joints") or [{} for _ in range(n)]
    actuators, mfric, lfric, hyst = [], [], [], []
    for i, j in enumerate(spec.joints):
        e = explicit[i]
        nom = j.nominal

        def val(key: str, nominal: float, i: int = i, e: dict[str, Any] = e) -> float:
            return float(e[key]) if key in e else nominal * float(factor[key][i])

        actuators.append(
            Actuator(
                motor_inertia=val("motor_inertia", nom.motor_inertia),
                motor_damping=val("motor_damping", nom.motor_damping),
                stiffness=val("stiffness", nom.stiffness),
                link_damping=val("link_damping", nom.link_damping),
            )
        )
        mfric.append(_friction(e.get("motor_friction")))
        lfric.append(_friction(e.get("link_friction")))
        h = e.get("hysteresis")
        hyst.append(Hysteresis(h["max_torque"], h["stiffness"]) if h else Hysteresis())
    robot = data.get("robot")
    if robot is not None:
        from seadesign.plants.nominal import robot_links

        body = robot_links(spec, factor["link_mass"], factor["link_inertia"])
        return [
            ArmParameters(
                **body,
                actuators=tuple(actuators),
                motor_friction=tuple(mfric),
                link_friction=tuple(lfric),
                hysteresis=tuple(hyst),
                gravity=robot["gravity"],
                tip_radius=robot["tip_radius"],
                ball=ball,
                payload_slots=slots,
            )
        ]
    benches = []
    for i, j in enumerate(spec.joints):
        e = explicit[i]
        inertia = (
            float(e["link_inertia"])
            if "link_inertia" in e
            else (j.nominal.link_inertia * float(factor["link_inertia"][i]))
        )
        benches.append(
            ArmParameters(
                links=(Link(BENCH_LINK_LENGTH, 0.0, 0.0, inertia),),
                actuators=(actuators[i],),
                motor_friction=(mfric[i],),
                link_friction=(lfric[i],),
                hysteresis=(hyst[i],),
                gravity=0.0,
            )
        )
    return benches


def _friction(f: dict[str, Any] | None) -> Friction:
    if not f:
        return Friction()
    static = f["static"] if f.get("static") is not None else f["coulomb"]
    return Friction(f["coulomb"], static, f["stribeck_velocity"], FRICTION_SMOOTHING)


def build_plant(spec: Spec, sc: Scenario, engine: str = "casadi") -> Plant:
    """The scenario's actual plant, integrated by our CasADi model (``casadi``) or by MuJoCo
    (``mujoco``, ``plants.mujoco_plant``: the same parameters as a MuJoCo model)."""
    slots = tuple(PayloadSlot.of(p) for p in sc.payloads)
    ball = None
    if sc.ball is not None:
        b = sc.ball
        ball = Ball(b.x, b.y, b.radius, b.stiffness, b.damping)
        if b.friction:
            ball = replace(
                ball,
                friction=b.friction,
                slip_velocity=b.slip_velocity,
                normal_force_bound=_normal_force_bound(sc),
            )
    params = actual_parameters(spec, ball, slots)
    arms = tuple(make_arm(engine, p, spec.sample_time, sc.substeps) for p in params)
    joints = (
        (tuple(range(len(spec.joints))),)
        if len(arms) == 1 and spec.data.get("robot")
        else tuple((i,) for i in range(len(arms)))
    )
    k = np.concatenate([[a.stiffness for a in p.actuators] for p in params])
    return Plant(arms=arms, joint_of_arm=joints, stiffness=k, slots=slots, engine=engine)


#: The substep suggestion assumes this multiple of the largest contact-force reference as the
#: normal force in the friction's slope ``mu F_n / v_eps`` (transients overshoot the target).
FRICTION_FORCE_MARGIN = 2.0


def _normal_force_bound(sc: Scenario) -> float:
    """Normal force for the friction's stiffness in ``Arm.suggest_substeps``: FRICTION_FORCE_MARGIN
    times the largest contact-force reference (absolute values; a relative reference counts
    from 0), or 0 (the plant's conservative ``K (R + r)``) without one."""
    if sc.contact_force is None:
        return 0.0
    t = np.linspace(0.0, sc.duration, 2001)
    peak = float(np.max(np.abs(sample(sc.contact_force, t, 0.0)[:, 0])))
    return FRICTION_FORCE_MARGIN * peak
