"""The loop that runs on the coupled arm (``design.arm.loop``, ``design.arm.sampled_scan``):
equal to the single-joint certified loop for one joint, gravity's stiffness in it, and its
verdict against the nonlinear arm in closed loop (a loop it certifies stays bounded, one it
rejects diverges)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.design.arm.loop import (
    LinearController,
    coupled_loop,
    linearised_arm,
    spectrum,
)
from seadesign.design.arm.postures import Posture
from seadesign.design.arm.sampled_scan import proposed_linear_map, sampled_check
from seadesign.design.controller import ProposedController
from seadesign.design.pipeline import Design, design, discretise
from seadesign.design.sampled import split_delay
from seadesign.plants.parameters import Actuator
from seadesign.spec.spec import validate_spec

from .conftest import SPECS

#: Eigenvalue moduli of two constructions of the same loop: the same floating-point steps up to
#: the order of summation (measured: equal to the last bit for bench_sea).
EIG_RTOL = 1e-12


@dataclass(frozen=True)
class OneJoint:
    """The bench joint's paper law on a rigid link of its nominal inertia, as the arm loop
    takes it (``linearised_arm``, its linear map as a ``LinearController``)."""

    design: Any
    joint: Any
    T: float
    A: Any
    B: Any
    ctrl: LinearController
    vf: float | None


def one_joint(bench_design: Design) -> OneJoint:
    jd = bench_design.joints[0]
    T = bench_design.spec.sample_time
    joint = discretise(jd, T, jd.spec.torque_limit)
    Ac, Bc, _, Cc, Dc, _ = ProposedController([joint]).linear_map()
    nom, impl = jd.spec.nominal, jd.spec.implementation
    act = Actuator(nom.motor_inertia, nom.motor_damping, nom.stiffness, nom.link_damping)
    A, B = linearised_arm([act], np.array([[nom.link_inertia]]), np.zeros((1, 1)))
    vf = impl.velocity_filter if impl.velocity == "difference" else None
    return OneJoint(jd, joint, T, A, B, LinearController(Ac, Bc, Cc, Dc), vf)


def test_one_joint_is_the_single_joint_certified_loop(bench_design: Design) -> None:
    """For one joint on a rigid link of its nominal inertia (no gravity), the arm loop has the
    eigenvalues of ``design.sampled.closed_loop``, at no delay, fractional and over a sample."""
    from seadesign.design import sampled

    j = one_joint(bench_design)
    T, joint, A, B, ctrl, vf = j.T, j.joint, j.A, j.B, j.ctrl, j.vf
    As, bs = sampled.plant_matrices(j.design.spec.nominal)
    impl = j.design.spec.implementation
    for delay in (0.0, 0.3 * T, T, 1.7 * T):
        ours = coupled_loop(A, B, T, delay, ctrl, [vf]).A
        ref = sampled.closed_loop(As, bs, T, delay, sampled.ControllerMap.of(joint), impl)
        a, b = np.sort(np.abs(np.linalg.eigvals(ours))), np.sort(np.abs(np.linalg.eigvals(ref)))
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) <= EIG_RTOL, delay


def test_gravity_stiffness_destabilises_an_upright_link() -> None:
    """One link balanced upright (dg/dq < 0) on a soft spring under a weak motor PD: stable
    without gravity's stiffness, unstable with it, as the open-loop physics says."""
    act = Actuator(motor_inertia=1.0, motor_damping=1.0, stiffness=50.0, link_damping=0.1)
    M = np.array([[0.5]])
    ctrl = LinearController(  # u = -10 qJ - 5 qJ' (no states)
        np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((1, 0)), np.array([[-10.0, -5.0, 0.0, 0.0]])
    )
    T = 1e-3
    for G, stable in ((0.0, True), (-80.0, False)):
        A, B = linearised_arm([act], M, np.array([[G]]))
        z, _ = spectrum(coupled_loop(A, B, T, 0.0, ctrl, [None]).A, T)
        assert (max(abs(z)) < 1.0) == stable, G
        # The continuous link alone: k - |G| < 0 is a negative stiffness, an unstable pole.
        assert (max(np.linalg.eigvals(A).real) < 1e-9) == (-act.stiffness < G)


def _stiff(max_delay: float) -> tuple[Any, Any, Design]:
    data = yaml.safe_load((SPECS / "planar3_stiff.yaml").read_text())
    data["implementation"]["max_delay"] = max_delay
    data["actual"].pop("joints", None)  # no friction or hysteresis: the linear loop's modes
    spec = validate_spec(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = design(spec, workers=1)
    from seadesign.sim.actual_plant import build_plant

    return spec, build_plant(spec, spec.scenarios[0]).arms[0], d


@pytest.mark.parametrize(("fraction", "stable"), [(0.5, True), (1.0, False)])
def test_sampled_verdict_predicts_the_nonlinear_arm(fraction: float, stable: bool) -> None:
    """planar3_stiff's decentralised law at the stretched posture: certified with half a sample
    of actuation delay, rejected with a whole sample (the light link mode at ~1345 rad/s). The
    nonlinear arm in closed loop with that delay, kicked by 1 urad, decays in the first case
    and, in the second, grows at the rate of the mode the check found."""
    spec, arm, d = _stiff(fraction * 0.0005)
    T = spec.sample_time
    joints = [discretise(jd, T, jd.spec.torque_limit) for jd in d.joints]
    q0 = np.zeros(3)
    chk = sampled_check(
        spec, proposed_linear_map(joints), arm, Posture(0.0, q0, np.zeros(2)), fraction * T
    )
    assert chk.stable == stable
    n, w = 3, np.zeros(arm.n_payloads)
    x = arm.rest_state(q0, w)
    hold = arm.holding_torque(q0, w)
    a = np.exp(-spec.joints[0].implementation.velocity_filter * T)
    prev, vel = np.concatenate([x[:n], x[2 * n : 3 * n]]), np.zeros(2 * n)

    def measure(x: np.ndarray) -> np.ndarray:
        nonlocal prev, vel
        q = np.concatenate([x[:n], x[2 * n : 3 * n]])
        vel = a * vel + (1.0 - a) * (q - prev) / T
        prev = q
        return np.stack([q[:n], vel[:n], q[n:], vel[n:]], axis=1).reshape(-1)

    ctrl = ProposedController(joints)
    y = measure(x)
    ctrl.reset(y)
    r = np.zeros(5 * n)
    x[2 * n + 2] += 1e-6  # kick the wrist link
    u_old = hold.copy()
    m, delta = split_delay(fraction * T, T)
    assert m == 0
    peak = []
    for _ in range(4000):  # 2 s
        u = ctrl.step(y, r)
        # The motor sees the last torque for the delay's part of the period, then the new one.
        x = _advance(arm, x, u_old, w, delta)
        if delta < T:
            x = _advance(arm, x, u, w, T - delta)
        u_old = u
        y = measure(x)
        peak.append(float(np.max(np.abs(u - hold))))
    # Past the reset's transient: the peak over 0.2-0.3 s and over the last 0.1 s.
    mid, late = max(peak[400:600]), max(peak[-200:])
    if stable:
        assert late <= 0.1 * mid, (mid, late)
    else:  # it grows at the slowest mode's rate (measured 3.6 1/s against 3.66 predicted)
        rate = np.log(late / mid) / ((len(peak) - 100 - 500) * T)
        assert abs(rate - chk.worst.real) <= GROWTH_RTOL * chk.worst.real, (rate, chk.worst)


#: Growth rate of the kicked nonlinear loop against the linear loop's slowest mode: the peaks
#: sample an oscillation at ~214 Hz and the mode beats with faster decaying ones.
GROWTH_RTOL = 0.2


def _advance(arm: Any, x: np.ndarray, u: np.ndarray, w: np.ndarray, length: float) -> np.ndarray:
    """``x`` after ``length`` seconds with ``u`` held (an arm of that period)."""
    from seadesign.plants import Arm

    key = round(length / arm.dt, 9)
    if key == 1.0:
        return arm.step(x, u, w)
    cache = _advance.__dict__.setdefault("arms", {})
    if key not in cache:
        cache[key] = Arm(arm.params, length, max(1, round(arm.substeps * key)))
    return cache[key].step(x, u, w)


#: The contact linearisation leaves out ``dJ^T/dq F`` (order F_n l against K l^2: 20 N over
#: 2000 N/m x 0.5 m ~ 2 % for planar3's soft ball) and is compared to differences of the plant.
CONTACT_RTOL = 0.05


def test_contact_linearisation_matches_the_plant() -> None:
    """``arm_loop.contact_stiffness`` against central differences of the plant's own contact
    torque ``J^T F`` (``Arm.holding_torque`` = g - J^T F at rest; ``ArmOutputs.contact_force``
    in motion) with the tip pressed 20 N into planar3's soft ball (friction on)."""
    import dataclasses

    from seadesign.design.arm.loop import contact_stiffness
    from seadesign.plants import Arm
    from seadesign.sim.actual_plant import build_plant
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == "force_soft")
    base = build_plant(spec, sc).arms[0]
    params = dataclasses.replace(base.params, tip_radius=0.0)
    ball = params.ball
    assert ball is not None and ball.has_friction
    arm = Arm(params, spec.sample_time, base.substeps)
    w = np.zeros(arm.n_payloads)
    # A posture with the tip 20 N deep: move the arm along the tip's normal by Newton steps.
    q = np.array(sc.initial, dtype=float)
    centre = np.array([ball.x, ball.y])
    target = 20.0 / ball.stiffness
    for _ in range(20):
        d = arm.points(q)[-1] - centre
        depth = ball.radius - np.hypot(*d)
        J = arm.tip_jacobian(q)
        nvec = d / np.hypot(*d)
        q = q + np.linalg.pinv((nvec @ J)[None, :]) @ np.array([depth - target])
    n = len(q)
    J = arm.tip_jacobian(q)
    Fn = ball.stiffness * (ball.radius - np.hypot(*(arm.points(q)[-1] - centre)))
    assert Fn == pytest.approx(20.0, rel=1e-6)
    slope = ball.friction * Fn / ball.slip_velocity
    Kc, _ = contact_stiffness(
        J, arm.points(q)[-1], centre, ball.stiffness, ball.damping, Fn, slope, 0.0
    )
    h = 1e-7

    def contact_torque(qq: np.ndarray) -> np.ndarray:
        return arm.gravity_torque(qq, w) - arm.holding_torque(qq, w)  # J^T F at rest

    fd_K = -np.column_stack(
        [(contact_torque(q + h * e) - contact_torque(q - h * e)) / (2 * h) for e in np.eye(n)]
    )
    assert np.max(np.abs(Kc - fd_K)) <= CONTACT_RTOL * np.max(np.abs(fd_K))

    # Damping with the tip's real radius: the friction's moment acts on every joint. The
    # contact's share of the link side, M q'' with the ball minus without, differenced in q'.
    rounded = Arm(
        dataclasses.replace(params, tip_radius=base.params.tip_radius),
        spec.sample_time,
        base.substeps,
    )
    free = Arm(dataclasses.replace(rounded.params, ball=None), spec.sample_time, base.substeps)
    r_tip = rounded.params.tip_radius
    assert r_tip > 0.0
    q_r = q + np.linalg.pinv((nvec @ J)[None, :]) @ np.array([-r_tip])  # same depth, bigger tip

    def contact_share(v: np.ndarray) -> np.ndarray:
        x = rounded.rest_state(q_r, w)
        x[3 * n : 4 * n] = v
        Mq = rounded.mass_matrix(q_r, w)
        acc = rounded.derivative(x, np.zeros(n), w)[3 * n : 4 * n]
        acc_free = free.derivative(x, np.zeros(n), w)[3 * n : 4 * n]
        return Mq @ (acc - acc_free)

    Jr = rounded.tip_jacobian(q_r)
    Fr = ball.stiffness * (ball.radius + r_tip - np.hypot(*(rounded.points(q_r)[-1] - centre)))
    _, Dr = contact_stiffness(
        Jr,
        rounded.points(q_r)[-1],
        centre,
        ball.stiffness,
        ball.damping,
        Fr,
        ball.friction * Fr / ball.slip_velocity,
        r_tip,
    )
    fd_D = -np.column_stack(
        [(contact_share(h * e) - contact_share(-h * e)) / (2 * h) for e in np.eye(n)]
    )
    assert np.max(np.abs(Dr - fd_D)) <= 1e-6 * np.max(np.abs(fd_D)), (Dr, fd_D)
