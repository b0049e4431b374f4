"""The payload step's error the arm-level gains are refined for (``design.arm.gain_performance``):
its input to the loop against an integration of the linearised arm, its gradient against
central differences, and the second stage (``gain_refine``) lowering it without losing the
damping the first stage reached."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from seadesign.spec.spec import Spec, validate_spec
from tests.conftest import spec_data

#: The integration's tolerances against the matrix exponential (both exact to ~1e-12 here).
INTEGRATION_RTOL = 1e-8
#: The forward-difference gradient (step 1e-6) against central differences at 1e-5: the peak is
#: smooth in the gains while its sample does not change; ~1e-5 relative here.
PEAK_GRADIENT_TOL = 1e-3


def _reduced() -> Spec:
    data = spec_data("planar3")
    data["robot"]["control"] = {"mode": "collocated", "min_damping": 0.1}
    return validate_spec(data)


def _law(spec: Spec) -> Any:
    from seadesign.design.arm.gain_models import ParametricLaw
    from seadesign.design.arm.law import LawParts
    from seadesign.spec.arm_control import ArmControl

    given = ArmControl.of(spec.data)
    return ParametricLaw(spec, given, given.free, LawParts(True, True, True))


def test_payload_torque_enters_as_the_linearised_arm_integrates_it() -> None:
    """``disturbance_input`` equals one sample of ``x' = A x + [0; M^-1] d`` from rest,
    integrated by an ODE solver with ``M`` from the link-side model itself; ``d`` is the
    payload's share of the static load."""
    from scipy.integrate import solve_ivp

    from seadesign.design.arm.gain_models import design_postures, link_side
    from seadesign.design.arm.gain_performance import disturbance_input, payload_steps

    spec = _reduced()
    steps = payload_steps(spec, _law(spec))
    assert steps, "planar3's position scenarios carry payloads"
    s = steps[0]
    slots, _ = design_postures(spec)
    arm = link_side(spec, slots)
    M, _, load = arm.at(s.model.posture.q, s.model.posture.payload)
    empty = arm.at(s.model.posture.q, np.zeros_like(s.model.posture.payload))[2]
    assert s.torque == pytest.approx(load - empty, rel=1e-12)
    n = len(spec.joints)
    f = np.zeros(4 * n)
    f[4 * np.arange(n) + 3] = np.linalg.solve(M, s.torque)
    A = s.model.A
    sol = solve_ivp(
        lambda _t, x: A @ x + f,
        (0.0, spec.sample_time),
        np.zeros(4 * n),
        method="DOP853",
        rtol=1e-12,
        atol=1e-16,
    )
    expected = sol.y[:, -1]
    assert disturbance_input(spec, s) == pytest.approx(expected, rel=INTEGRATION_RTOL, abs=1e-14)


def test_peak_gradient_matches_differences() -> None:
    """``step_peaks``' gradient against central differences of the worst joint's peak."""
    from seadesign.design.arm.gain_performance import payload_steps, step_peaks
    from seadesign.design.arm.gain_space import Space
    from seadesign.spec.arm_control import ArmControl

    spec = _reduced()
    law = _law(spec)
    steps = payload_steps(spec, law)[:1]
    space = Space(ArmControl.of(spec.data).free, (25.0, 700.0), 3.0)
    u = np.random.default_rng(5).uniform(0.3, 0.7, len(space.free))
    p = step_peaks(spec, law, steps, space.theta, u, 1e-6)
    i = int(np.argmax(p.value))
    h = 1e-5
    for j in range(u.size):
        e = np.zeros_like(u)
        e[j] = h
        hi = step_peaks(spec, law, steps, space.theta, u + e, h).value[i]
        lo = step_peaks(spec, law, steps, space.theta, u - e, h).value[i]
        fd = (hi - lo) / (2 * h)
        assert p.gradient[i, j] == pytest.approx(fd, rel=PEAK_GRADIENT_TOL, abs=1e-6), j


@pytest.mark.slow
def test_noise_torque_over_the_limit_is_said() -> None:
    """Angle noise of 2e-5 rad on planar3 with only the motor damping free: the noise torque the
    design reports is the arm loop's (recomputed at the designed gains), and where 3 sigma
    passes a joint's limit the design warns and names the ways out."""
    from seadesign.design.arm.gain_models import model_bank
    from seadesign.design.arm.gain_noise import noise_loops, noise_torques
    from seadesign.design.arm.gains import design_gains
    from seadesign.design.pipeline import NOISE_SIGMAS

    data = spec_data("planar3")
    data["implementation"].update(motor_angle_noise=2e-5, link_angle_noise=2e-5)
    hand = {k: v for k, v in data["robot"]["control"].items() if k != "damping"}
    data["robot"]["control"] = {**hand, "min_damping": 0.1}
    spec = validate_spec(data)
    g = design_gains(spec)
    assert g.designed == ("damping",)
    law = _law(spec)
    loops = noise_loops(spec, model_bank(spec, law))
    assert loops is not None
    sigma = noise_torques(spec, law, loops, np.array([g.settings["damping"]]))
    assert np.array(g.noise_torque) == pytest.approx(sigma, rel=1e-9)
    limits = np.array([j.torque_limit for j in spec.joints])
    over = NOISE_SIGMAS * sigma > limits
    assert over.any()
    text = [w for w in g.warnings if "angle measurements' errors" in w]
    assert len(text) == 1 and "more encoder bits" in text[0]
    for j, o in zip(spec.joints, over, strict=True):
        assert (j.name in text[0]) == o
