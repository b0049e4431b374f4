"""The loop that runs: the sampled-loop model against an independent time-domain simulation,
the delay model, a design that holds without delay and breaks at a quarter sample, the
torque-limit certificate against the worst initial error, and robust synth's policies."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import warnings
from typing import Any

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from seadesign.design.adjustment import robust_design, sampled_certificate
from seadesign.design.controller import ProposedController
from seadesign.design.pipeline import JointDesign, design_joint, discretise
from seadesign.design.sampled import (
    ControllerMap,
    LinearSEA,
    sampled_loop,
    slow_targets,
    spectral_radius,
)
from seadesign.design.sampled_certificate import certify
from seadesign.design.saturation import torque_limit_certificate, worst_direction
from seadesign.errors import DesignError
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import validate_spec

#: Agreement of the loop model with the independent simulation (relative to the peak state):
#: solve_ivp at rtol 1e-11 against matrix exponentials, through gains of ~1e9.
MODEL_RTOL = 1e-6
#: Samples compared.
STEPS = 300


def _joint(data: dict[str, Any], w_max: float, g: float, **impl: Any) -> JointDesign:
    d = copy.deepcopy(data)
    d["joints"][0]["design"]["max_natural_frequency"] = w_max
    d["joints"][0]["observer"] = {"bandwidth": g}
    if impl:
        d["implementation"] = impl
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_joint(validate_spec(d, "test"), 0)


@pytest.fixture(scope="module")
def fast_joint(bench_data: dict[str, Any]) -> JointDesign:
    """The bench SEA with the region of the first bench spec (400 rad/s, observer 300 rad/s):
    the design the issue measured diverging at a quarter sample of delay."""
    return _joint(bench_data, 400.0, 300.0)


@pytest.fixture(scope="module")
def slow_joint(bench_data: dict[str, Any]) -> JointDesign:
    return _joint(bench_data, 200.0, 150.0)


def _simulate(
    jd: JointDesign, impl: Implementation, delay: float, steps: int, x0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, ProposedController, list[float], np.ndarray]:
    """The loop written out step by step, independently of ``sampled``: the plant of the
    design's own model integrated by solve_ivp with the torque switching when each computed
    torque arrives, the velocity estimate by its formula, the controller stepped as it runs.
    Returns the plant states at the samples, the measurements, the controller, the torques and
    the loop state after the first sample (for the model's comparison)."""
    T = 0.0005
    dj = discretise(jd, T, math.inf)
    ctrl = ProposedController([dj])
    A, b = jd.model.A, jd.model.b
    a = math.exp(-impl.velocity_filter * T)
    us: list[float] = []
    arrivals: list[float] = []
    x = x0.copy()
    X, Y = [x.copy()], []
    q_prev = x[[0, 2]].copy()
    v = x[[1, 3]].copy()
    y = np.array([x[0], v[0], x[2], v[1]])
    ctrl.reset(y)
    s1 = np.empty(0)
    for k in range(steps):
        u = float(ctrl.step(y, np.zeros(5))[0])
        us.append(u)
        arrivals.append(k * T + delay)
        t0, t1 = k * T, (k + 1) * T
        cuts = sorted({t0, t1, *(c for c in arrivals if t0 < c < t1)})

        def torque(t: float) -> float:
            live = [i for i, c in enumerate(arrivals) if c <= t + 1e-15]
            return us[live[-1]] if live else 0.0

        for c0, c1 in itertools.pairwise(cuts):
            ui = torque(c0)
            sol = scipy.integrate.solve_ivp(
                lambda _t, z, ui=ui: A @ z + b * ui, (c0, c1), x, rtol=1e-11, atol=1e-16
            )
            x = sol.y[:, -1]
        X.append(x.copy())
        q = x[[0, 2]]
        v_prev = v.copy()
        differenced = a * v + (1 - a) * (q - q_prev) / T
        v = differenced if impl.velocity == "difference" else x[[1, 3]]
        if k == 0:
            # Loop state at sample 1: plant, past torques (u_0 first), estimator, controller.
            m = math.floor(delay / T + 1e-9)
            m = m - 1 if m > 0 and abs(delay - m * T) < 1e-12 else m
            past = [us[0]] + [0.0] * m
            est = [*q_prev, *v_prev] if impl.velocity == "difference" else []
            s1 = np.concatenate([x, past, est, ctrl.state])
        q_prev = q.copy()
        y = np.array([q[0], v[0], q[1], v[1]])
        Y.append(y)
    return np.array(X), np.array(Y), ctrl, us, s1


@pytest.mark.parametrize(
    ("delay_samples", "velocity"),
    [
        (0.0, "difference"),
        (0.3, "difference"),
        (1.0, "difference"),
        (1.6, "difference"),
        (0.5, "measured"),
    ],
)
def test_loop_model_matches_an_independent_simulation(
    slow_joint: JointDesign, delay_samples: float, velocity: str
) -> None:
    T = 0.0005
    impl = dataclasses.replace(slow_joint.spec.implementation, velocity=velocity)
    delay = delay_samples * T
    X, _, _, _, s1 = _simulate(slow_joint, impl, delay, STEPS, np.array([1e-3, 0, 0, 0.0]))
    dj = discretise(slow_joint, T, math.inf)
    loop = sampled_loop(
        LinearSEA.free(slow_joint.spec.nominal), T, delay, ControllerMap.of(dj), impl
    )
    assert loop.A.shape[0] == s1.size
    s = s1.copy()
    pred = [s[:4].copy()]
    for _ in range(STEPS - 1):
        s = loop.A @ s
        pred.append(s[:4].copy())
    err = np.max(np.abs(np.array(pred) - X[1:]))
    assert err <= MODEL_RTOL * np.max(np.abs(X)), err


def test_quarter_sample_of_delay_breaks_the_fast_design(fast_joint: JointDesign) -> None:
    """Holds without delay, breaks at 0.25 sample: the certificate says so, and the
    independent simulation diverges at 0.25 sample while it converges at 0."""
    T = 0.0005
    base = fast_joint.spec.implementation
    dj = discretise(fast_joint, T, math.inf)
    at0 = certify(dj, fast_joint.spec.nominal, dataclasses.replace(base, max_delay=0.0))
    at25 = certify(dj, fast_joint.spec.nominal, dataclasses.replace(base, max_delay=T / 4))
    assert at0.holds and not at25.holds
    assert at25.worst_radius > 1.0  # unstable, not just short of margin
    x0 = np.array([1e-4, 0, 0, 0.0])
    X0 = _simulate(fast_joint, base, 0.0, 1500, x0)[0]
    X25 = _simulate(fast_joint, base, T / 4, 1500, x0)[0]
    assert np.max(np.abs(X0[-100:])) < 1e-3 * np.max(np.abs(X0))
    assert np.max(np.abs(X25[-100:])) > 100 * np.max(np.abs(X25[:100]))
    # Eigenvalues vs the simulated growth: the envelope grows by the spectral radius per sample.
    slow = slow_targets(dj, base.min_decay_rate, fast_joint.spec.nominal)
    A25 = sampled_loop(
        LinearSEA.free(fast_joint.spec.nominal), T, T / 4, ControllerMap.of(dj), base
    )
    rho = spectral_radius(A25.A, slow)
    env = [np.max(np.abs(X25[k : k + 100, 0])) for k in (900, 1300)]
    measured = (env[1] / env[0]) ** (1 / 400)
    assert measured == pytest.approx(rho, rel=2e-3), (measured, rho)
    # The nominal delay margin lies between the two.
    assert 0.0 < at0.delay_margin < T / 4


def test_robust_design_refuses_adjusts_or_marks_fragile(bench_data: dict[str, Any]) -> None:
    d = copy.deepcopy(bench_data)
    d["joints"][0]["design"]["max_natural_frequency"] = 400.0
    d["joints"][0]["observer"] = {"bandwidth": 300.0}
    spec = validate_spec(d, "fast.yaml")
    with pytest.raises(DesignError) as info:
        robust_design(spec, "refuse")
    text = str(info.value)
    assert "max_delay" in text and "design.max_natural_frequency" in text
    adjusted = robust_design(spec, "adjust")
    jd = adjusted.joints[0]
    assert jd.sampled is not None and jd.sampled.holds and jd.adjustment
    w = adjusted.spec.joints[0].design.max_natural_frequency
    assert w < 400.0 and f"{w:g}" in jd.adjustment
    # The adjusted spec is what the design used, and it holds when certified again.
    assert sampled_certificate(jd, spec.sample_time).holds
    fragile = robust_design(spec, "fragile").joints[0]
    assert fragile.fragile and fragile.sampled is not None and not fragile.sampled.holds


def test_torque_limit_certificate_against_the_worst_initial_error(
    slow_joint: JointDesign,
) -> None:
    """From the worst error on the certified level set the feedback torque starts at the limit
    and never exceeds it (the level set is invariant); from 10 % further out it exceeds it at
    once; random errors inside never exceed it."""
    syn = slow_joint.synthesis
    limit = 150.0
    tc = torque_limit_certificate(
        syn.K, syn.P, syn.X, slow_joint.model.flat_output_gain, syn.output, limit
    )
    assert tc.covers and tc.level > 1.0
    Acl = slow_joint.model.Lambda - np.outer(slow_joint.model.beta, syn.K)
    ts = np.linspace(0.0, 0.2, 4001)
    E = np.array([scipy.linalg.expm(Acl * t) for t in ts])

    def peak(e0: np.ndarray) -> float:
        return float(np.max(np.abs(np.einsum("i,tij,j->t", syn.K, E, e0))))

    e0 = worst_direction(syn.K, syn.P, tc.level)
    assert abs(syn.K @ e0) == pytest.approx(limit, rel=1e-9)
    assert peak(e0) <= limit * (1 + 1e-7)
    assert abs(syn.K @ (1.1 * e0)) > limit
    rng = np.random.default_rng(7)
    L = np.linalg.cholesky(np.linalg.inv(syn.P))
    for _ in range(20):
        z = rng.standard_normal(4)
        e = L @ (z / np.linalg.norm(z)) * math.sqrt(tc.level) * rng.uniform(0.2, 1.0)
        assert peak(e) <= limit * (1 + 1e-7)
    # The link-angle figure: an angle-only error of that size lies on the level set.
    ea = np.array([tc.max_angle_error * slow_joint.model.flat_output_gain, 0, 0, 0])
    assert ea @ syn.P @ ea == pytest.approx(tc.level, rel=1e-9)


def test_a_sine_starting_at_rest_saturates_briefly_and_recovers(slow_joint: JointDesign) -> None:
    """The issue's start-up case on a 150 N m drive: a sine reference from zero phase (a link
    velocity the link at rest does not have) clips at the limit for a few samples, never
    beyond it, and the loop (one sample of delay, differenced velocities) then tracks."""
    from seadesign.sim import bench

    T, limit = 0.0005, 150.0
    # 23-bit encoders, as the bench scenarios: with the default 16 bits the differenced velocity's
    # quantisation alone (~0.2 rad/s) asks for ~100 N m of torque noise on this joint.
    impl = dataclasses.replace(slow_joint.spec.implementation, encoder_bits=23)
    ctrl = ProposedController([discretise(slow_joint, T, limit)])
    t = np.arange(4000) * T
    R = np.zeros((t.size, 5))
    w = 2 * math.pi * 1.0
    for d in range(5):
        R[:, d] = 0.05 * w**d * np.sin(w * t + d * math.pi / 2)
    run = bench.run(ctrl, LinearSEA.free(slow_joint.spec.nominal), impl, T, T, R, np.eye(4)[2])
    assert np.max(np.abs(run.u)) == pytest.approx(limit)  # it does clip, at the limit
    clipped = np.flatnonzero(np.abs(run.u) >= limit)
    assert clipped.size < 100 and clipped[-1] < 200  # a few samples at the start
    e = R[:, 0] - run.output
    assert np.max(np.abs(e[t > 1.0])) < 1e-3 * 0.05 * 20  # then tracks to ~1e-3 rad


def test_torque_noise_prediction_matches_a_noisy_simulation(slow_joint: JointDesign) -> None:
    """The stationary torque variance the sampled loop predicts for white angle noise equals
    the one a long simulation with that noise shows (32-bit encoders: the quantum is
    negligible; 20000 samples: the rms estimate is good to ~1 %)."""
    from seadesign.design.loop_performance import torque_noise
    from seadesign.sim import bench

    T = 0.0005
    impl = dataclasses.replace(
        slow_joint.spec.implementation,
        encoder_bits=32,
        motor_angle_noise=2e-6,
        link_angle_noise=1e-6,
        seed=11,
    )
    dj = discretise(slow_joint, T, math.inf)
    predicted = torque_noise(dj, slow_joint.spec.nominal, impl)
    R = np.zeros((20000, 5))
    run = bench.run(
        ProposedController([dj]),
        LinearSEA.free(slow_joint.spec.nominal),
        impl,
        impl.max_delay,
        T,
        R,
        np.eye(4)[2],
    )
    measured = float(np.sqrt(np.mean(run.u[2000:] ** 2)))
    assert measured == pytest.approx(predicted, rel=0.05), (measured, predicted)
    # The default 16-bit quantum on this joint: tens of N m (docs/engineering-notes.md).
    assert torque_noise(dj, slow_joint.spec.nominal, slow_joint.spec.implementation) > 50.0


def test_a_slow_observer_is_not_exempt_from_the_decay_requirement(
    bench_data: dict[str, Any],
) -> None:
    """Only a force joint's reference modes are exempt: a position joint whose observer is
    slower than min_decay_rate fails, with the diagnosis saying why."""
    jd = _joint(bench_data, 200.0, 10.0)
    cert = sampled_certificate(jd, 0.0005)
    assert not cert.holds and cert.worst_decay_rate < jd.spec.implementation.min_decay_rate
    d = copy.deepcopy(bench_data)
    d["joints"][0]["observer"] = {"bandwidth": 10.0}
    with pytest.raises(DesignError) as info:
        robust_design(validate_spec(d, "slow.yaml"), "refuse")
    assert "a pole of the design" in str(info.value)


def test_every_failing_joint_is_reported_at_once() -> None:
    from seadesign.spec.spec import load_spec

    from .conftest import SPECS

    data = load_spec(SPECS / "bench_force.yaml").data
    for j in data["joints"]:
        j["design"]["max_natural_frequency"] = 450.0
        j["observer"] = {"bandwidth": 350.0}
    with pytest.raises(DesignError) as info:
        robust_design(validate_spec(data, "fast.yaml"), "refuse")
    text = str(info.value)
    assert "2 joints do not hold" in text
    assert "joint torque_axis:" in text and "joint position_axis:" in text


def test_a_torque_limit_the_certificate_does_not_cover_is_refused(
    bench_data: dict[str, Any],
) -> None:
    d = copy.deepcopy(bench_data)
    d["joints"][0]["torque_limit"] = 0.01
    spec = validate_spec(d, "tiny_limit.yaml")
    with pytest.raises(DesignError) as info:
        robust_design(spec, "refuse")
    assert "does not cover the torque limit" in str(info.value)
    assert robust_design(spec, "fragile").joints[0].fragile


def test_force_joint_torque_noise_matches_a_noisy_simulation() -> None:
    """A force joint against a rigid environment (its running bench): the errors do not drive
    its reference modes, so the stationary torque variance exists, and a long noisy run shows
    it. bench_force's force joint commands ~144 N m rms from its default encoders (it has no
    torque limit; with one it would saturate on noise, as the running check now says)."""
    from seadesign.design.loop_performance import torque_noise
    from seadesign.design.pipeline import design
    from seadesign.design.sampled import LinearSEA
    from seadesign.sim import bench
    from seadesign.spec.spec import Mode, load_spec

    from .conftest import SPECS

    spec = load_spec(SPECS / "bench_force.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        jd = next(j for j in design(spec, workers=1).joints if j.spec.mode is Mode.FORCE)
    T = spec.sample_time
    impl = dataclasses.replace(
        jd.spec.implementation, encoder_bits=32, motor_angle_noise=2e-6, link_angle_noise=1e-6
    )
    dj = discretise(jd, T, math.inf)
    predicted = torque_noise(dj, jd.spec.nominal, impl)
    act = LinearSEA.locked(jd.spec.nominal)
    run = bench.run(
        ProposedController([dj]), act, impl, impl.max_delay, T, np.zeros((20000, 5)), act.torque
    )
    measured = float(np.sqrt(np.mean(run.u[2000:] ** 2)))
    assert measured == pytest.approx(predicted, rel=0.05), (measured, predicted)
    assert 100.0 < torque_noise(dj, jd.spec.nominal, jd.spec.implementation) < 200.0
