"""The arm's noise torque (``design.arm.noise``): equal, for one joint, to the single joint's
``design.loop_performance.torque_noise`` (a different construction of the loop and a direct
impulse-response sum), and to the variance of a simulated linear loop driven by white errors."""

from __future__ import annotations

import numpy as np
import pytest

from seadesign.design.arm.loop import LinearController, coupled_loop, linearised_arm
from seadesign.design.arm.noise import error_covariance, torque_noise
from seadesign.design.controller import ProposedController
from seadesign.design.loop_performance import measurement_variance
from seadesign.design.loop_performance import torque_noise as joint_torque_noise
from seadesign.design.pipeline import Design, discretise
from seadesign.plants.parameters import Actuator

#: The doubling sum against the impulse-response sum (both converge to ~1e-12 relative).
NOISE_RTOL = 1e-8
#: A 200,000-sample simulation's variance: its standard error is ~sqrt(2 tau / N) with a
#: correlation time tau of a few tens of samples, ~2 %.
SIMULATION_RTOL = 0.08
SIMULATION_SEED = 7


def _one_joint_loop(bench_design: Design):  # type: ignore[no-untyped-def]
    jd = bench_design.joints[0]
    T = bench_design.spec.sample_time
    joint = discretise(jd, T, jd.spec.torque_limit)
    Ac, Bc, _, Cc, Dc, _ = ProposedController([joint]).linear_map()
    nom, impl = jd.spec.nominal, jd.spec.implementation
    act = Actuator(nom.motor_inertia, nom.motor_damping, nom.stiffness, nom.link_damping)
    A, B = linearised_arm([act], np.array([[nom.link_inertia]]), np.zeros((1, 1)))
    vf = impl.velocity_filter if impl.velocity == "difference" else None
    loop = coupled_loop(A, B, T, impl.max_delay, LinearController(Ac, Bc, Cc, Dc), [vf])
    return jd, joint, loop


def test_one_joint_equals_the_single_joint_noise_torque(bench_design: Design) -> None:
    jd, joint, loop = _one_joint_loop(bench_design)
    ours = torque_noise(loop, error_covariance(bench_design.spec))
    ref = joint_torque_noise(joint, jd.spec.nominal, jd.spec.implementation)
    assert ours[0] == pytest.approx(ref, rel=NOISE_RTOL)


def test_noise_torque_is_the_simulated_variance(bench_design: Design) -> None:
    """The linear loop driven by seeded white errors of the stated variance."""
    jd, _, loop = _one_joint_loop(bench_design)
    var = measurement_variance(jd.spec.implementation)
    rng = np.random.default_rng(SIMULATION_SEED)
    steps = 200_000
    noise = rng.standard_normal((steps, 2)) * np.sqrt(var)[None, :]
    z = np.zeros(loop.A.shape[0])
    u = np.empty(steps)
    for k in range(steps):
        u[k] = loop.A[loop.torque][0] @ z + loop.noise[loop.torque][0] @ noise[k]
        z = loop.A @ z + loop.noise @ noise[k]
    ours = torque_noise(loop, var)[0]
    assert float(np.sqrt(np.mean(u[1000:] ** 2))) == pytest.approx(ours, rel=SIMULATION_RTOL)


def test_an_unstable_loop_has_infinite_noise_torque(bench_design: Design) -> None:
    _, _, loop = _one_joint_loop(bench_design)
    from dataclasses import replace

    unstable = replace(loop, A=loop.A * 1.5)
    assert np.isinf(torque_noise(unstable, np.ones(2))).all()
