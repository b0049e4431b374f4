"""The simulated SEA arm (seadesign.plants) against independent computations."""

from __future__ import annotations

import dataclasses
import math
import pickle
from typing import Any

import casadi as ca
import control
import numpy as np
import pytest

from seadesign.design.model import symbolic_model
from seadesign.errors import SpecError
from seadesign.plants import (
    RK4_SAFE_STEP,
    Actuator,
    Arm,
    ArmParameters,
    Ball,
    Friction,
    Hysteresis,
    Link,
    PayloadSlot,
)
from seadesign.plants.link_side import _bodies

#: Energy of the undamped, unforced arm over 2 s (4000 periods of 4 RK4 substeps): RK4 loses
#: ~(h w)^6 / 72 of an undamped mode's energy per step; the fastest mode here is ~630 rad/s, so
#: h w ~ 0.08 and 16000 steps lose up to ~4e-5 of the energy in that mode (a small share of the
#: total). Measured 1.8e-6; 1e-5 is tight yet leaves room for round-off and other platforms.
ENERGY_RTOL = 1e-5
#: Halving the step must shrink that drift by ~2^5 (the test asserts at least this factor): the
#: drift is RK4 truncation, not a modelling error (which would not converge away).
ENERGY_CONVERGENCE = 16.0
#: Single SEA vs the exact zero-order-hold discretisation, 32 substeps of 1 ms: the fastest mode
#: (~710 rad/s) has h w ~ 0.022 and RK4's global error over 300 periods is ~(h w)^4 ~ 4e-8 of
#: the state's scale (measured 3.8e-8); 2e-7 is tight and still robust.
LTI_RTOL = 2e-7
#: Halving the step must shrink the LTI error by ~2^4 (fourth order); at least this factor.
LTI_CONVERGENCE = 10.0
#: Closed forms and symbolic expressions of the same quantity agree to float64 round-off on
#: O(1) magnitudes (a few hundred operations): 1e-12 relative leaves a wide margin.
ROUNDOFF_RTOL = 1e-12
#: Accelerations at rest_state are round-off of O(100 N m) torques over inertias of O(0.01):
#: ~1e-11 rad/s^2; 1e-8 is still far below any physical acceleration.
REST_ACCEL_ATOL = 1e-8
#: The Dahl state never leaves [-tau_max, tau_max] exactly; RK4 of its (locally linear) decay
#: toward the bound does not overshoot (e^-z's quartic Taylor polynomial is positive), so only
#: round-off can: 1e-9 relative.
DAHL_RTOL = 1e-9

SEED = 20240607

LINKS3 = (
    Link(length=0.40, mass=2.0, com=0.20, inertia=0.027),
    Link(length=0.35, mass=1.5, com=0.175, inertia=0.015),
    Link(length=0.30, mass=1.0, com=0.15, inertia=0.0075),
)
ACTUATORS3 = (
    Actuator(motor_inertia=2.78, motor_damping=15.0, stiffness=5000.0, link_damping=0.05),
    Actuator(motor_inertia=1.5, motor_damping=8.0, stiffness=3000.0, link_damping=0.03),
    Actuator(motor_inertia=0.8, motor_damping=4.0, stiffness=2000.0, link_damping=0.01),
)
UNDAMPED3 = tuple(dataclasses.replace(a, motor_damping=0.0, link_damping=0.0) for a in ACTUATORS3)


def lagrange_reference(p: Any) -> Any:
    """``(q, v, w) -> (M, h, V)`` by the literal Lagrangian derivation, automatic
    differentiation of T and V: ``M = d^2 T / dv^2``, ``h = d(M v)/dq v - dT/dq + dV/dq``.

    Slower than the recursions of ``_chain`` (which the simulation uses); kept as the
    independent check of them (no contact: ``h = C v + g``).
    """
    n = p.n_joints
    q, v, w = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("w", p.n_payloads)
    theta = ca.cumsum(q)
    joints = [ca.SX.zeros(2)]
    for i, link in enumerate(p.links):
        joints.append(joints[-1] + link.length * ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i])))
    T = ca.SX(0.0)
    V = ca.SX(0.0)
    for b in _bodies(p, w):
        i = b.link
        pos = joints[i] + b.distance * ca.vertcat(ca.cos(theta[i]), ca.sin(theta[i]))
        vel = ca.jtimes(pos, q, v)
        T = T + 0.5 * b.mass * ca.dot(vel, vel) + 0.5 * b.inertia * ca.sum1(v[: i + 1]) ** 2
        V = V + b.mass * p.gravity * pos[1]
    M = ca.hessian(T, v)[0]
    h = ca.jtimes(M @ v, q, v) - ca.gradient(T, q) + ca.gradient(V, q)
    return ca.Function("arm_lagrange", [q, v, w], [M, h, V], ["q", "v", "w"], ["M", "h", "V"])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1.0))


# ----------------------------------------------------------------------------------------------
# 1. Energy conservation


def test_energy_is_conserved_without_damping_friction_or_input() -> None:
    # Far from equilibrium: springs deflected, links moving, arm raised.
    x0 = np.concatenate(
        [[0.5, -0.2, 0.9], [1.0, -2.0, 3.0], [0.3, -0.5, 0.4], [0.5, 1.5, -2.0], np.zeros(3)]
    )
    u = np.zeros(3)

    def drift(substeps: int) -> tuple[float, float, np.ndarray]:
        arm = Arm(ArmParameters(LINKS3, UNDAMPED3), dt=0.5e-3, substeps=substeps)
        x = x0
        e0 = arm.outputs(x, u).energy
        worst = 0.0
        for i in range(4000):  # 2 s
            x = arm.step(x, u)
            if i % 10 == 9:
                worst = max(worst, abs(arm.outputs(x, u).energy - e0))
        return worst / e0, e0, x

    rel, e0, x = drift(4)
    assert e0 > 1.0  # a meaningful scale for the relative tolerance
    assert rel <= ENERGY_RTOL, rel
    assert drift(8)[0] <= rel / ENERGY_CONVERGENCE
    assert np.ptp(x[6:9] - x0[6:9]) > 0.1  # it really moved


# ----------------------------------------------------------------------------------------------
# 2. A single SEA against the Eq. (7) LTI model


def test_single_sea_matches_zoh_discretised_eq7() -> None:
    link = Link(length=0.3, mass=0.5, com=0.12, inertia=0.0028)
    act = Actuator(motor_inertia=2.78, motor_damping=15.0, stiffness=5000.0, link_damping=0.005)
    params = ArmParameters((link,), (act,), gravity=0.0)
    dt = 1e-3
    m = link.inertia + link.mass * link.com**2
    p = (act.motor_inertia, act.motor_damping, act.stiffness, m, act.link_damping)
    sym = symbolic_model()
    A, B = np.array(sym.A(p)), np.array(sym.b(p))
    sysd = control.sample_system(control.ss(A, B, np.eye(4), np.zeros((4, 1))), dt, method="zoh")
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B).reshape(4)
    rng = np.random.default_rng(SEED)
    inputs = np.repeat(rng.uniform(-50.0, 50.0, 20), 15)  # held for 15 periods each

    def error(substeps: int) -> float:
        arm = Arm(params, dt=dt, substeps=substeps)
        x, z = np.zeros(5), np.zeros(4)
        worst = scale = 0.0
        for u in inputs:
            x = arm.step(x, np.array([u]))
            z = Ad @ z + Bd * u
            worst = max(worst, float(np.max(np.abs(arm.measurement(x) - z))))
            scale = max(scale, float(np.max(np.abs(z))))
        assert scale > 1e-3
        return worst / scale

    fine = error(32)
    assert fine <= LTI_RTOL, fine
    assert error(16) >= LTI_CONVERGENCE * fine


# ----------------------------------------------------------------------------------------------
# 3. Link-side dynamics


def _chain_of(n: int) -> tuple[tuple[Link, ...], tuple[Actuator, ...]]:
    """LINKS3 / ACTUATORS3 for n = 3, else n distinct links and undamped actuators."""
    if n == 3:
        return LINKS3, ACTUATORS3
    links = tuple(Link(0.2 + 0.05 * i, 1.0 + 0.3 * i, 0.08 + 0.02 * i, 0.01) for i in range(n))
    return links, tuple(dataclasses.replace(ACTUATORS3[0], link_damping=0.02) for _ in range(n))


#: Central differences of g with step 1e-6 rad: truncation ~1e-12, round-off ~1e-16 / 1e-6
#: relative, so agreement to 1e-7 of the largest entry.
FD_RTOL = 1e-7


@pytest.mark.parametrize("n", [3, 5])
def test_mass_matrix_is_spd_and_matches_the_lagrangian_derivation(n: int) -> None:
    links, actuators = _chain_of(n)
    slots = (PayloadSlot(1, 0.2), PayloadSlot(n - 1, links[-1].length))
    params = ArmParameters(links, actuators, payload_slots=slots)
    arm = Arm(params, dt=1e-3, substeps=1)
    undamped = tuple(dataclasses.replace(a, motor_damping=0.0, link_damping=0.0) for a in actuators)
    free = Arm(dataclasses.replace(params, actuators=undamped), dt=1e-3, substeps=1)
    reference = lagrange_reference(params)  # T and V differentiated by CasADi
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, n)
        v = rng.uniform(-5.0, 5.0, n)
        w = rng.uniform(0.0, 3.0, 2)
        M = arm.mass_matrix(q, w)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
        M_ref, h_ref, _ = (np.array(r) for r in reference(q, v, w))
        assert _rel(M, M_ref) <= ROUNDOFF_RTOL
        # h via the plant's ODE: springs relaxed (qJ = qm), no damping, so M qm'' = -h.
        x = np.concatenate([q, np.zeros(n), q, v, np.zeros(n)])
        am = free.derivative(x, np.zeros(n), w)[3 * n : 4 * n]
        assert _rel(M @ am, -h_ref.reshape(n)) <= ROUNDOFF_RTOL
        # Coriolis and centrifugal torques: h - g of the Lagrangian derivation, quadratic in v.
        c = arm.coriolis(q, v, w)
        assert _rel(c, h_ref.reshape(n) - arm.gravity_torque(q, w)) <= ROUNDOFF_RTOL
        np.testing.assert_allclose(arm.coriolis(q, 2.0 * v, w), 4.0 * c, rtol=1e-12, atol=1e-12)
        g = arm.gravity_torque(q, w)
        assert np.max(np.abs(arm.coriolis(q, np.zeros(n), w))) <= ROUNDOFF_RTOL * max(
            1.0, float(np.max(np.abs(g)))
        )
        # Gravity stiffness: symmetric (g = dV/dq) and the derivative of g (central differences).
        G = arm.gravity_stiffness(q, w)
        assert _rel(G, G.T) <= ROUNDOFF_RTOL
        h = 1e-6
        fd = np.column_stack(
            [
                (arm.gravity_torque(q + h * e, w) - arm.gravity_torque(q - h * e, w)) / (2 * h)
                for e in np.eye(n)
            ]
        )
        assert _rel(G, fd) <= FD_RTOL


def test_two_link_matches_closed_form() -> None:
    (l1, m1, c1, i1), (_, m2, c2, i2) = (dataclasses.astuple(k) for k in LINKS3[:2])
    g = 9.81
    arm = Arm(ArmParameters(LINKS3[:2], UNDAMPED3[:2], gravity=g), dt=1e-3, substeps=1)
    rng = np.random.default_rng(SEED)
    for _ in range(10):
        q1, q2 = rng.uniform(-math.pi, math.pi, 2)
        v1, v2 = rng.uniform(-4.0, 4.0, 2)
        cq2 = math.cos(q2)
        M = np.array(
            [
                [m1 * c1**2 + i1 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cq2) + i2, 0.0],
                [m2 * (c2**2 + l1 * c2 * cq2) + i2, m2 * c2**2 + i2],
            ]
        )
        M[0, 1] = M[1, 0]
        gq = np.array(
            [
                (m1 * c1 + m2 * l1) * g * math.cos(q1) + m2 * c2 * g * math.cos(q1 + q2),
                m2 * c2 * g * math.cos(q1 + q2),
            ]
        )
        s = m2 * l1 * c2 * math.sin(q2)
        coriolis = np.array([-s * (2 * v1 * v2 + v2**2), s * v1**2])
        assert _rel(arm.mass_matrix([q1, q2]), M) <= ROUNDOFF_RTOL
        assert _rel(arm.gravity_torque([q1, q2]), gq) <= ROUNDOFF_RTOL
        x = np.array([q1, q2, 0.0, 0.0, q1, q2, v1, v2, 0.0, 0.0])
        am = arm.derivative(x, np.zeros(2))[6:8]
        assert _rel(am, np.linalg.solve(M, -(coriolis + gq))) <= ROUNDOFF_RTOL
    # Geometry: the stretched arm lies along +x, and a right angle at the base points it up.
    np.testing.assert_allclose(arm.points([0.0, 0.0]), [[0, 0], [l1, 0], [l1 + 0.35, 0]])
    np.testing.assert_allclose(
        arm.points([math.pi / 2, 0.0]), [[0, 0], [0, l1], [0, l1 + 0.35]], atol=1e-15
    )


def test_rest_state_has_zero_accelerations_and_stays_at_rest() -> None:
    fr = (Friction(0.5, 0.8, 0.01, 0.01),) * 3
    hy = (Hysteresis(0.3, 50.0),) * 3
    params = ArmParameters(LINKS3, ACTUATORS3, fr, fr, hy, payload_slots=(PayloadSlot(2, 0.3),))
    arm = Arm(params, dt=0.5e-3)
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 3)
        w = rng.uniform(0.0, 2.0, 1)
        x = arm.rest_state(q, w)
        u = arm.holding_torque(q, w)
        np.testing.assert_allclose(arm.derivative(x, u, w), 0.0, atol=REST_ACCEL_ATOL)
        out = arm.outputs(x, u, w)
        np.testing.assert_allclose(out.spring_torque, arm.gravity_torque(q, w), rtol=1e-12)
        for _ in range(20):
            x = arm.step(x, u, w)
        np.testing.assert_allclose(x[2 * 3 : 3 * 3], q, atol=1e-9)


def test_measurement_layout_and_step_determinism() -> None:
    arm = Arm(ArmParameters(LINKS3, ACTUATORS3), dt=0.5e-3, substeps=2)
    x = np.arange(15.0)
    np.testing.assert_array_equal(arm.measurement(x), [0, 3, 6, 9, 1, 4, 7, 10, 2, 5, 8, 11])
    x0 = arm.rest_state([0.2, 0.1, -0.3])
    u = np.array([1.0, -2.0, 0.5])
    a = arm.step(x0, u)
    b = arm.step(x0, u)
    np.testing.assert_array_equal(a, b)
    assert not np.shares_memory(a, b)
    clone = pickle.loads(pickle.dumps(arm))  # rebuilt, with its own buffers
    np.testing.assert_array_equal(clone.step(x0, u), a)
    np.testing.assert_array_equal(arm.step(x0, u), a)


# ----------------------------------------------------------------------------------------------
# 4. Contact


def _ball_arm(
    q: np.ndarray, delta: float, direction: float, stiffness: float = 2e4, damping: float = 30.0
) -> tuple[Arm, np.ndarray]:
    """An arm whose tip at ``q`` penetrates a ball by ``delta``; the ball's centre lies from the
    tip in the direction ``direction`` (rad). Returns the arm and the outward unit normal."""
    plain = Arm(ArmParameters(LINKS3, ACTUATORS3), dt=1e-3, substeps=1)
    tip = plain.points(q)[-1]
    radius, tip_radius = 0.1, 0.01
    inward = np.array([math.cos(direction), math.sin(direction)])
    centre = tip + (radius + tip_radius - delta) * inward
    ball = Ball(float(centre[0]), float(centre[1]), radius, stiffness, damping)
    params = ArmParameters(LINKS3, ACTUATORS3, tip_radius=tip_radius, ball=ball)
    return Arm(params, dt=1e-3, substeps=1), -inward


def test_contact_force_is_k_delta_along_the_normal_at_rest() -> None:
    q = np.array([0.3, -0.6, 0.8])
    delta, K = 2e-3, 2e4
    arm, normal = _ball_arm(q, delta, direction=-2.0, stiffness=K)
    x = np.concatenate([q, np.zeros(3), q, np.zeros(3), np.zeros(3)])
    out = arm.outputs(x, np.zeros(3))
    np.testing.assert_allclose(out.contact_force, K * delta * normal, rtol=1e-9)
    # Applied through the tip Jacobian: the link accelerations change by M^-1 J^T F.
    plain = Arm(ArmParameters(LINKS3, ACTUATORS3), dt=1e-3, substeps=1)
    extra = arm.derivative(x, np.zeros(3))[9:12] - plain.derivative(x, np.zeros(3))[9:12]
    expected = np.linalg.solve(arm.mass_matrix(q), arm.tip_jacobian(q).T @ out.contact_force)
    assert _rel(extra, expected) <= 1e-9
    # The rest state accounts for the contact (the spring holds gravity minus the ball's push).
    xr = arm.rest_state(q)
    np.testing.assert_allclose(arm.derivative(xr, arm.holding_torque(q)), 0.0, atol=REST_ACCEL_ATOL)


def test_no_contact_force_when_not_touching_or_pulling() -> None:
    q = np.array([0.3, -0.6, 0.8])
    x = np.concatenate([q, np.zeros(3), q, np.zeros(3), np.zeros(3)])
    far, _ = _ball_arm(q, -1e-3, direction=0.7)  # a 1 mm gap
    np.testing.assert_array_equal(far.outputs(x, np.zeros(3)).contact_force, 0.0)
    # Touching but leaving fast: K delta + D delta' < 0, and the ball does not pull.
    arm, normal = _ball_arm(q, 1e-4, direction=0.7, stiffness=2e4, damping=100.0)
    J = arm.tip_jacobian(q)
    v = np.linalg.lstsq(J, 0.5 * normal, rcond=None)[0]  # tip leaves at 0.5 m/s
    xm = np.concatenate([q, np.zeros(3), q, v, np.zeros(3)])
    out = arm.outputs(xm, np.zeros(3))
    np.testing.assert_allclose(out.tip_velocity, 0.5 * normal, atol=1e-12)
    np.testing.assert_array_equal(out.contact_force, 0.0)
    # Entering: damping adds to the spring.
    xin = np.concatenate([q, np.zeros(3), q, -0.01 * v, np.zeros(3)])
    f = arm.outputs(xin, np.zeros(3)).contact_force
    np.testing.assert_allclose(f, (2e4 * 1e-4 + 100.0 * 0.005) * normal, rtol=1e-9)


# ----------------------------------------------------------------------------------------------
# 5. Payload


def test_payload_at_tip_adds_point_mass_terms() -> None:
    tip = PayloadSlot(2, LINKS3[2].length)
    params = ArmParameters(LINKS3, ACTUATORS3, payload_slots=(tip,))
    arm = Arm(params, dt=0.5e-3, substeps=2)
    plain = Arm(ArmParameters(LINKS3, ACTUATORS3), dt=0.5e-3, substeps=2)
    mp = 1.7
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 3)
        J = arm.tip_jacobian(q)
        dM = arm.mass_matrix(q, [mp]) - plain.mass_matrix(q)
        assert _rel(dM, mp * J.T @ J) <= ROUNDOFF_RTOL
        dg = arm.gravity_torque(q, [mp]) - plain.gravity_torque(q)
        assert _rel(dg, mp * 9.81 * J[1]) <= ROUNDOFF_RTOL
        # Diagonal = the tip's squared lever arms.
        diag = arm.link_inertia_diagonal(q, [mp]) - plain.link_inertia_diagonal(q)
        assert _rel(diag, mp * np.sum(J**2, axis=0)) <= ROUNDOFF_RTOL
        # Zero payload = no payload.
        np.testing.assert_allclose(arm.mass_matrix(q, [0.0]), plain.mass_matrix(q), rtol=1e-15)


def test_payload_attaches_mid_simulation() -> None:
    params = ArmParameters(LINKS3, ACTUATORS3, payload_slots=(PayloadSlot(2, 0.3),))
    arm = Arm(params, dt=0.5e-3, substeps=2)
    q = np.array([0.2, 0.3, -0.1])
    x = arm.rest_state(q)
    u = arm.holding_torque(q)
    for _ in range(10):
        x = arm.step(x, u, np.array([0.0]))
    np.testing.assert_allclose(x[6:9], q, atol=1e-9)  # at rest without the payload
    tip_y = arm.points(q)[-1, 1]
    for _ in range(50):
        x = arm.step(x, u, np.array([2.0]))  # attached: the same Arm, no rebuild
    assert arm.points(x[6:9])[-1, 1] < tip_y - 1e-4  # the added weight pulls the tip down
    assert arm.outputs(x, u, [2.0]).energy != arm.outputs(x, u, [0.0]).energy


# ----------------------------------------------------------------------------------------------
# 6. Friction and hysteresis


def _friction(f: Friction, v: np.ndarray) -> np.ndarray:
    level = f.coulomb + (f.static - f.coulomb) * np.exp(-((v / f.stribeck_velocity) ** 2))
    return np.asarray(level * np.tanh(v / f.smoothing_velocity))


def test_friction_opposes_velocity_with_the_stribeck_law() -> None:
    fm = Friction(coulomb=1.0, static=1.5, stribeck_velocity=0.05, smoothing_velocity=0.01)
    fl = Friction(coulomb=0.3, static=0.5, stribeck_velocity=0.1, smoothing_velocity=0.02)
    base = ArmParameters(LINKS3, ACTUATORS3, gravity=0.0)
    arm = Arm(dataclasses.replace(base, motor_friction=(fm,) * 3, link_friction=(fl,) * 3), 1e-3)
    plain = Arm(base, 1e-3, substeps=1)
    J = np.array([a.motor_inertia for a in ACTUATORS3])
    q = np.array([0.1, 0.2, 0.3])
    for v in ([0.03, -0.2, 2.0], [-0.001, 0.05, -0.5]):
        vel = np.array(v)
        x = np.concatenate([q, vel, q, vel, np.zeros(3)])
        d, d0 = arm.derivative(x, np.zeros(3)), plain.derivative(x, np.zeros(3))
        motor = -(d[3:6] - d0[3:6]) * J  # friction torque on the motor side
        link = -arm.mass_matrix(q) @ (d[9:12] - d0[9:12])
        assert np.all(motor * vel > 0.0) and np.all(link * vel > 0.0)  # opposes the motion
        np.testing.assert_allclose(motor, _friction(fm, vel), rtol=1e-12)
        np.testing.assert_allclose(link, _friction(fl, vel), rtol=1e-9)
    # A joint left to itself under friction comes to rest.
    x = np.concatenate([q, [1.0, -1.0, 2.0], q, np.zeros(3), np.zeros(3)])
    for _ in range(2000):
        x = arm.step(x, np.zeros(3))
    assert np.max(np.abs(x[3:6])) < 0.05


def test_dahl_state_stays_within_its_bound_and_saturates() -> None:
    tmax = 0.4
    hy = Hysteresis(max_torque=tmax, stiffness_sigma=200.0)
    params = ArmParameters(LINKS3, ACTUATORS3, hysteresis=(hy,) * 3, gravity=0.0)
    arm = Arm(params, dt=0.5e-3, substeps=4)
    rng = np.random.default_rng(SEED)
    x = np.zeros(15)
    hist = []
    amplitudes = rng.uniform(50.0, 150.0, 3)
    for i in range(4000):
        t = i * arm.dt
        u = amplitudes * np.sign(np.sin(2 * math.pi * 2.0 * t + np.arange(3)))
        x = arm.step(x, u)
        hist.append(x[12:15].copy())
    tau_h = np.array(hist)
    assert np.max(np.abs(tau_h)) <= tmax * (1.0 + DAHL_RTOL)
    assert np.max(tau_h) > 0.95 * tmax and np.min(tau_h) < -0.95 * tmax  # a full loop
    # The torque opposes the motor's motion once saturated (tau_h ~ tmax sign(qJ')).
    out = arm.outputs(x, np.zeros(3))
    moving = np.abs(x[3:6]) > 0.05
    assert np.all(np.sign(out.hysteresis_torque[moving]) == np.sign(x[3:6][moving]))
    # No hysteresis: the state stays exactly zero.
    free = Arm(dataclasses.replace(params, hysteresis=()), dt=0.5e-3, substeps=1)
    y = free.step(np.concatenate([np.zeros(3), [1.0, 2.0, 3.0], np.zeros(9)]), np.ones(3))
    np.testing.assert_array_equal(y[12:15], 0.0)


# ----------------------------------------------------------------------------------------------
# Substeps and validation


def test_suggested_substeps_follow_the_fastest_mode() -> None:
    plain = ArmParameters(LINKS3, ACTUATORS3)
    # Spring modes: sqrt(k / J) for the motors, sqrt(k / M) for the link side, below |A|.
    assert Arm.fastest_mode(plain) >= math.sqrt(2000.0 / 0.03)
    stiff = dataclasses.replace(plain, ball=Ball(0.5, 0.5, 0.1, 1e7, 0.0))
    lean = Arm.suggest_substeps(plain, 0.5e-3)
    assert Arm.suggest_substeps(stiff, 0.5e-3) > lean >= 1
    # Steep friction is a fast real mode: Fs / (v_eps J).
    steep = (Friction(1.0, 1.0, 0.0, 1e-4),) * 3
    rough = dataclasses.replace(plain, motor_friction=steep)
    assert Arm.fastest_mode(rough) >= 1.0 / 1e-4 / 2.78
    # With the suggestion the steep-friction arm integrates stably from rest under a push.
    arm = Arm(rough, dt=0.5e-3)
    x = arm.rest_state([0.1, 0.2, 0.3])
    for _ in range(200):
        x = arm.step(x, arm.holding_torque([0.1, 0.2, 0.3]) + 0.5)
    assert np.all(np.isfinite(x)) and np.max(np.abs(x[3:6])) < 1.0


def test_invalid_parameters_are_refused_with_every_problem() -> None:
    bad = dataclasses.replace(ACTUATORS3[0], stiffness=0.0)
    with pytest.raises(SpecError) as err:
        ArmParameters(
            LINKS3,
            (bad, *ACTUATORS3[1:]),
            motor_friction=(Friction(1.0, 1.0, 0.0, 0.0),) * 3,
            payload_slots=(PayloadSlot(3, 0.1),),
        )
    paths = {p.path for p in err.value.problems}
    assert {"actuators[0].stiffness", "motor_friction[0].smoothing_velocity"} <= paths
    assert "payload_slots[0].link" in paths
    with pytest.raises(ValueError, match="substeps"):
        Arm(ArmParameters(LINKS3, ACTUATORS3), dt=1e-3, substeps=0)
    arm = Arm(ArmParameters(LINKS3, ACTUATORS3), dt=1e-3, substeps=1)
    with pytest.raises(ValueError, match="qm needs 3"):
        arm.rest_state([0.0, 0.0])


def test_building_a_new_parameter_set_works() -> None:
    # A parameter set not built before (the symbolic derivation is cached per parameter set).
    params = ArmParameters(
        LINKS3,
        ACTUATORS3,
        gravity=9.80665,
        tip_radius=0.01,
        ball=Ball(0.6, 0.2, 0.1, 1e4, 20.0),
        payload_slots=(PayloadSlot(2, 0.3),),
    )
    arm = Arm(params, dt=0.5e-3, substeps=4)
    assert np.all(np.isfinite(arm.step(arm.rest_state(np.zeros(3)), np.zeros(3))))


# ----------------------------------------------------------------------------------------------
# 4b. Contact friction

#: A tip sliding at 500 v_eps feels tanh(500) = 1 - 1e-434 of mu F_n: the friction is Coulomb's
#: to round-off; with constant normal force RK4 integrates the constant deceleration exactly, so
#: the speed after 0.2 s matches v0 - mu F_n t / m to round-off of O(1) values (1e-9 is wide).
SLIDE_RTOL = 1e-9


def _ring_arm(mu: float, tip_radius: float = 0.0) -> tuple[Arm, float, float, float]:
    """One link, a point mass m at its tip (length l), no gravity, a near-zero spring; the ball is
    centred on the joint, so the tip slides along the ball's surface at a constant penetration
    delta (radial normal, tangential motion): normal force K delta, friction mu K delta."""
    length, mass, K, delta = 0.5, 2.0, 1e4, 1e-3
    ball = Ball(0.0, 0.0, length + delta - tip_radius, K, 0.0, mu, 1e-3, 2 * K * delta)
    params = ArmParameters(
        (Link(length=length, mass=mass, com=length, inertia=0.0),),
        (Actuator(motor_inertia=1.0, motor_damping=0.0, stiffness=1e-9, link_damping=0.0),),
        gravity=0.0,
        tip_radius=tip_radius,
        ball=ball,
    )
    return Arm(params, dt=1e-3), length, mass, K * delta


def test_friction_decelerates_a_sliding_tip_by_mu_times_normal_force() -> None:
    mu, v0 = 0.5, 1.0
    arm, length, mass, normal = _ring_arm(mu)
    x = np.array([0.0, 0.0, 0.0, v0 / length, 0.0])  # [qJ, qJ', qm, qm', tau_h]
    out = arm.outputs(x, np.zeros(1))
    t_dir = np.array([0.0, 1.0])  # tip at (l, 0) moving along +y
    expected_force = normal * np.array([1.0, 0.0]) - mu * normal * t_dir
    np.testing.assert_allclose(out.contact_force, expected_force)
    for _ in range(200):  # 0.2 s
        x = arm.step(x, np.zeros(1))
    speed = x[3] * length
    expected = v0 - mu * normal / mass * 0.2
    assert abs(speed - expected) <= SLIDE_RTOL * v0, (speed, expected)
    # It comes to rest (at 0.4 s) and stays there: friction only dissipates (what is left is
    # the near-zero spring's pull, ~1e-13 m/s).
    for _ in range(600):
        x = arm.step(x, np.zeros(1))
    assert abs(x[3] * length) < 1e-9


def test_friction_acts_at_the_contact_point_of_a_round_tip() -> None:
    # With tip radius r, the contact point (at l - r from the joint here) slips at (l - r) w and
    # the friction's moment r F_t about the tip's centre loads the link: (l - r) mu F_n in all.
    mu, r, w = 0.8, 0.02, 3.0
    arm, length, mass, normal = _ring_arm(mu, tip_radius=r)
    x = np.array([0.0, 0.0, 0.0, w, 0.0])
    acc = arm.derivative(x, np.zeros(1))[3]
    expected = -(length - r) * mu * normal / (mass * length**2)
    assert abs(acc - expected) <= ROUNDOFF_RTOL * 1e3 * abs(expected)


def test_contact_forces_are_the_outputs_row_by_row() -> None:
    """The mapped evaluation is the per-state one, bit for bit (the same operations)."""
    q = np.array([0.3, -0.6, 0.8])
    arm, _ = _ball_arm(q, 2e-3, direction=-2.0)
    b = arm.params.ball
    assert b is not None
    rough = dataclasses.replace(b, friction=0.5, slip_velocity=0.01)
    arm = Arm(dataclasses.replace(arm.params, ball=rough), dt=1e-3, substeps=1)
    rng = np.random.default_rng(SEED)
    states = np.tile(arm.rest_state(q), (50, 1))
    states[:, 6:12] += rng.normal(0.0, 1e-3, (50, 6))  # link angles and velocities
    rows = np.array([arm.outputs(x, np.zeros(3)).contact_force for x in states])
    forces = arm.contact_forces(states)
    assert np.abs(rows).max() > 0.0
    np.testing.assert_array_equal(forces, rows)


def test_zero_friction_is_the_frictionless_plant_bit_for_bit() -> None:
    q = np.array([0.3, -0.6, 0.8])
    arm, _ = _ball_arm(q, 2e-3, direction=-2.0)
    b = arm.params.ball
    assert b is not None
    unused = dataclasses.replace(b, friction=0.0, slip_velocity=0.01, normal_force_bound=30.0)
    other = Arm(dataclasses.replace(arm.params, ball=unused), dt=1e-3, substeps=1)
    rng = np.random.default_rng(SEED)
    x = y = arm.rest_state(q)
    for _ in range(300):
        u = arm.holding_torque(q) + rng.normal(0.0, 5.0, 3)
        x, y = arm.step(x, u), other.step(y, u)
    np.testing.assert_array_equal(x, y)
    assert Arm.fastest_mode(other.params) == Arm.fastest_mode(arm.params)


def test_friction_slope_raises_the_suggested_substeps() -> None:
    q = np.array([0.3, -0.6, 0.8])
    arm, _ = _ball_arm(q, 2e-3, direction=-2.0)
    b = arm.params.ball
    assert b is not None
    base = Arm.suggest_substeps(arm.params, 5e-4)
    steep = dataclasses.replace(b, friction=1.0, slip_velocity=1e-3, normal_force_bound=40.0)
    assert Arm.suggest_substeps(dataclasses.replace(arm.params, ball=steep), 5e-4) > base
    with pytest.raises(SpecError, match=r"ball\.slip_velocity"):
        ArmParameters(LINKS3, ACTUATORS3, ball=dataclasses.replace(b, friction=0.5))


def test_suggested_substeps_keep_the_friction_modes_stable_with_margin() -> None:
    """Only the overdamped modes of the contact friction's slope get the stability-only limit:
    at the suggested step every one of them stays in RK4's stability region at DECAY_MARGIN
    times its rate, and every other mode within RK4_SAFE_STEP."""
    from seadesign.plants.arm import DECAY_MARGIN, OVERDAMPED, RK4_DECAY_STEP

    q = np.array([0.3, -0.6, 0.8])
    arm, _ = _ball_arm(q, 2e-3, direction=-2.0)
    b = arm.params.ball
    assert b is not None
    rough = dataclasses.replace(b, friction=0.5, slip_velocity=0.01, normal_force_bound=40.0)
    params = dataclasses.replace(arm.params, ball=rough)
    dt = 5e-4
    h = dt / Arm.suggest_substeps(params, dt)

    def rk4_gain(z: np.ndarray) -> np.ndarray:
        return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)

    relaxed = 0
    for ev, friction in Arm.sampled_modes(params):
        overdamped = friction & (-ev.real >= OVERDAMPED * np.abs(ev))
        assert np.all(np.abs(ev[~overdamped]) * h <= RK4_SAFE_STEP)
        assert np.all(np.abs(ev[overdamped]) * h <= RK4_DECAY_STEP)
        assert np.all(rk4_gain(DECAY_MARGIN * h * ev[overdamped]) <= 1.0)
        relaxed += int(np.sum(np.abs(ev[overdamped]) * h > RK4_SAFE_STEP))
    assert relaxed > 0  # the friction modes are what the relaxed limit is for
