"""The check that gates the coupled arm: the loop that runs (``loop``: sampling, the actuation
delay over ``[0, max_delay]``, the velocity estimators, gravity's stiffness, the payloads, the
contact) at every posture a scenario visits (``postures``), for any controller given as its
linear map: the paper's law of every joint, or an arm-level law linearised where the arm is.
A loop is stable when its spectral radius is below 1 (by ``STABLE_RADIUS_MARGIN``), reference
modes of force joints exempt; the continuous ``coupling.coupled_check`` serves the diagnosis."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from seadesign.design.arm.coupling import CouplingCheck
from seadesign.design.arm.postures import Posture
from seadesign.design.pipeline import Design
from seadesign.plants import Arm
from seadesign.spec.modes import ARM_COLLOCATED, ARM_CONTACT, PAPER_LAW
from seadesign.spec.spec import Mode, Spec

if TYPE_CHECKING:
    from seadesign.spec.scenarios import Scenario


#: Delays ``sampled_scan`` closes the loop with, as fractions of the largest ``max_delay`` of
#: the joints (the ends, where the single-joint certificates find the worst case, and the middle).
DELAY_FRACTIONS = (0.0, 0.5, 1.0)


def proposed_linear_map(joints: list[Any]) -> Any:
    """The paper's law of every joint as one ``loop.LinearController``: the matrix the
    exported step multiplies (``ProposedController.linear_map``), references at zero."""
    from seadesign.design.arm.loop import LinearController
    from seadesign.design.controller import ProposedController

    Ac, Bc, _, Cc, Dc, _ = ProposedController(joints).linear_map()
    return LinearController(Ac, Bc, Cc, Dc)


def arm_linear_map(controller: Any, arm: Arm, p: Posture) -> Any:
    """An arm-level controller (``collocated_controller.CollocatedController``) linearised at
    rest at posture ``p``: measurement of the arm held there, reference jet at the posture, its
    state as a reset there leaves it with the payload estimate at the attached payloads' total
    (the law is affine in its states at rest; the payload enters through the model's gravity)."""
    w = p.payload if arm.n_payloads else None
    return linear_map_at(controller, arm.measurement(arm.rest_state(p.q, w)), p)


def linear_map_at(controller: Any, y0: Any, p: Posture) -> Any:
    """``arm_linear_map`` with the measurement ``y0`` of the arm at rest given (the box
    certificate's arms, ``box_model``, are not built as ``Arm``s)."""
    from seadesign.design.arm.loop import LinearController, without_idle_states
    from seadesign.design.arm.reference_delay import rest_reference

    r0 = rest_reference(p.q)
    controller.reset(y0)
    s0 = controller.state.copy()
    s0[controller.slices["m"]] = float(np.sum(p.payload))
    return without_idle_states(LinearController(*controller.linear_map(s0, y0, r0)))


def linear_controller(
    spec: Spec, d: Design, name: str = PAPER_LAW, sc: Scenario | None = None
) -> Any:
    """What the coupled check closes around the arm for controller ``name``
    (``spec.modes.primary_controller``): the paper's law (one linear map for every posture) or
    an arm-level law (a function of the arm and the posture; the contact law needs the
    scenario's ball)."""
    from seadesign.design.pipeline import discretise

    if name == ARM_CONTACT:
        if sc is None or sc.ball is None:
            raise ValueError(f"{ARM_CONTACT} needs a contact task: a force scenario against a ball")
        from seadesign.design.arm.force import ArmForceController, arm_force_linear_map

        force = ArmForceController(spec, d, (sc.ball.x, sc.ball.y))
        return lambda arm, p: arm_force_linear_map(force, arm, p)
    if name == ARM_COLLOCATED:
        from seadesign.design.arm.collocated_controller import CollocatedController

        ctrl = CollocatedController(spec)
        return lambda arm, p: arm_linear_map(ctrl, arm, p)
    if name != PAPER_LAW:
        raise ValueError(f"no linear map of controller {name!r} for the coupled check")
    joints = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    return proposed_linear_map(joints)


def marginal_modes(spec: Spec) -> int:
    """Reference modes of force joints at z = 1 (the generator's anchor and, without a
    regulariser spring, its link angle), which no check counts."""
    return sum(
        0 if j.mode is Mode.POSITION else (1 if j.force_regulariser[0] > 0 else 2)
        for j in spec.joints
    )


def sampled_check(spec: Spec, controller: Any, arm: Arm, p: Posture, delay: float) -> CouplingCheck:
    """The loop that runs at posture ``p`` with actuation ``delay`` (``loop``)."""
    from seadesign.design.arm.loop import (
        contact_stiffness,
        continuous,
        coupled_loop,
        linearised_arm,
        spectrum,
    )

    w = p.payload if arm.n_payloads else None
    G, D = arm.gravity_stiffness(p.q, w), None
    ball = arm.params.ball
    if p.normal_force is not None and ball is not None:
        Kc, D = contact_stiffness(
            arm.tip_jacobian(p.q),
            arm.points(p.q)[-1],
            np.array([ball.x, ball.y]),
            ball.stiffness,
            ball.damping,
            p.normal_force,
            ball.friction * p.normal_force / ball.slip_velocity if ball.has_friction else 0.0,
            arm.params.tip_radius,
        )
        G = G + Kc
    A, B = linearised_arm(arm.params.actuators, arm.mass_matrix(p.q, w), G, D)
    filters = [
        j.implementation.velocity_filter if j.implementation.velocity == "difference" else None
        for j in spec.joints
    ]
    Acl = coupled_loop(A, B, spec.sample_time, delay, controller, filters).A
    exempt = marginal_modes(spec) if controller.marginal is None else controller.marginal
    z, _ = spectrum(Acl, spec.sample_time, exempt)
    s, damping = continuous(z, spec.sample_time)
    slow = s[np.isfinite(s.real)]
    return CouplingCheck(
        posture=tuple(float(x) for x in p.q),
        eigenvalues=tuple(complex(v) for v in slow[:4]),
        stable=bool(np.abs(z).max() < 1.0 - STABLE_RADIUS_MARGIN) if z.size else True,
        damping=float(damping.min()) if z.size else 1.0,
        delay=delay,
    )


#: A loop is stable when its spectral radius is below 1 by at least this (round-off of the
#: eigenvalue solver on ~60-state loops: ~1e-12; a real decay rate of 2e-9 / T is not stability
#: anyone can use).
STABLE_RADIUS_MARGIN = 1e-9


@dataclass(frozen=True)
class SampledScan:
    """``sampled_check`` over a scenario's postures and the delays ``DELAY_FRACTIONS``."""

    worst: CouplingCheck  # the slowest-decaying loop
    least_damped: CouplingCheck  # the loop with the smallest damping ratio
    time: float  # when the scenario reaches the worst posture
    n_loops: int

    @property
    def stable(self) -> bool:
        return self.worst.stable

    def summary(self) -> str:
        z, d = self.worst.worst, self.least_damped
        return (
            f"sampled loop (delay {1e3 * self.worst.delay:.3g} ms, gravity stiffness, "
            f"{self.n_loops} loops over postures, payloads and delays): slowest mode "
            f"{z.real:.4g}{z.imag:+.4g}j 1/s at "
            f"t = {self.time:.3g} s; least damping {d.damping:.3g}"
        )


def sampled_scan(spec: Spec, controller: Any, arm: Arm, postures: list[Posture]) -> SampledScan:
    """``sampled_check`` at every posture and delay; the slowest and the least damped loop.
    ``controller``: an ``loop.LinearController``, or a function of the arm and the posture
    giving one (a controller whose linearisation depends on where the arm is)."""
    max_delay = max(j.implementation.max_delay for j in spec.joints)
    worst: CouplingCheck | None = None
    least: CouplingCheck | None = None
    worst_t, count = 0.0, 0
    seen: set[tuple[bytes, bytes, float | None]] = set()
    for p in postures:
        key = (p.q.tobytes(), np.asarray(p.payload).tobytes(), p.normal_force)
        if key in seen:  # a held reference revisits its posture: the same loops
            continue
        seen.add(key)
        ctrl = controller(arm, p) if callable(controller) else controller
        for f in DELAY_FRACTIONS if max_delay > 0 else (0.0,):
            chk = sampled_check(spec, ctrl, arm, p, f * max_delay)
            count += 1
            if worst is None or (chk.worst.real, not chk.stable) > (
                worst.worst.real,
                not worst.stable,
            ):
                worst, worst_t = chk, p.time
            if least is None or chk.damping < least.damping:
                least = chk
    assert worst is not None and least is not None, "no postures"
    return SampledScan(worst=worst, least_damped=least, time=worst_t, n_loops=count)
