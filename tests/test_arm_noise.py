"""The arm's noise torque (``design.arm.noise``): equal, for one joint, to the single joint's
``design.loop_performance.torque_noise`` (a different construction of the loop and a direct
impulse-response sum), and to the variance of a simulated linear loop driven by white errors."""

from __future__ import annotations

import numpy as np
import pytest

from seadesign.design.arm.loop import coupled_loop
from seadesign.design.arm.noise import error_covariance, torque_noise
from seadesign.design.loop_performance import measurement_variance
from seadesign.design.loop_performance import torque_noise as joint_torque_noise
from seadesign.design.pipeline import Design
from tests.test_arm_loop import one_joint

#: The doubling sum against the impulse-response sum (both converge to ~1e-12 relative).
NOISE_RTOL = 1e-8
#: A 200,000-sample simulation's variance: its standard error is ~sqrt(2 tau / N) with a
#: correlation time tau of a few tens of samples, ~2 %.
SIMULATION_RTOL = 0.08
SIMULATION_SEED = 7


def _one_joint_loop(bench_design: Design):  # type: ignore[no-untyped-def]
    j = one_joint(bench_design)
    impl = j.design.spec.implementation
    return j.design, j.joint, coupled_loop(j.A, j.B, j.T, impl.max_delay, j.ctrl, [j.vf])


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
