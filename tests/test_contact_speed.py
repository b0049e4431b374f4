"""The fast paths of planar3's contact scenarios against their references: the compiled
contact-force step against ``ProposedController``, and the plant at its suggested substeps
(the ball friction's overdamped modes kept stable, not resolved) against 4x the substeps."""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np
import pytest

from seadesign.spec.spec import load_spec

from .conftest import SPECS

#: One step of the compiled law against ``ProposedController`` from the same state: each row of
#: ``M q`` is a dot product of at most 84 terms, which either summation order computes to within
#: ``gamma_84 (|M| |q|)`` (gamma_m = m eps / (1 - m eps), Higham, *Accuracy and Stability of
#: Numerical Algorithms*, sec. 3.1); two orders differ by at most twice that. |M| reaches 1e8
#: (the law's gains), so this is ~1e-8 N m absolute on torques of O(10) N m.
DOT_TERMS = 84
ROUNDOFF = 2.0 * DOT_TERMS * np.finfo(np.float64).eps / (1.0 - DOT_TERMS * np.finfo(np.float64).eps)

#: One period from the same state, suggested substeps against 4x them, along a whole run: RK4's
#: local error, measured 3e-12 rad and 1.8e-7 N on both balls (it shrinks 28x from 4 to 9
#: substeps: fourth order, the friction modes included). The bounds are 30x that and still four
#: orders of magnitude below the encoders' quantum (7.5e-7 rad) and the force's 1 N requirement.
LOCAL_ANGLE_ATOL = 1e-10
LOCAL_FORCE_ATOL = 1e-5

#: Closed loop, suggested substeps against 4x them: the loop re-quantises every round-off-level
#: difference through the 23-bit encoders (quantum 7.5e-7 rad, noise 2e-6 rad), so the runs part
#: at that level whatever the step: measured 2.7e-3 / 4.1e-3 N and 4.1e-6 / 2.2e-6 rad (soft /
#: stiff), against 1.5e-3 / 4.2e-3 N and 3.3e-6 / 2.5e-6 rad for the former 9 substeps. The
#: bounds leave 2.5x: 1 % of the contact test's 1 N bound, 0.1 % of the planar3 angle limit.
FORCE_ATOL = 1e-2
ANGLE_ATOL = 1e-5

#: The reference run's substeps, as a multiple of the suggested ones.
REFERENCE_FACTOR = 4


@pytest.fixture(scope="module")
def contact() -> tuple[Any, Any]:
    """planar3 and its force-mode design (both balls share it)."""
    from seadesign.sim.runs import Designs

    spec = load_spec(SPECS / "planar3.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(spec.scenarios[2])
    return spec, d


def _scenario(spec: Any, name: str) -> Any:
    return next(s for s in spec.scenarios if s.name == name)


def test_compiled_force_step_is_the_reference_law_to_round_off(contact: tuple[Any, Any]) -> None:
    """Every step of a 1 s soft-ball run, from the compiled step's own state: torques, next
    state and flags as ``ProposedController`` computes them on the outer map's reference."""
    from seadesign.design.arm.force import ArmForceController
    from seadesign.design.controller import ProposedController
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.registry import make_controller
    from seadesign.sim.simulate import simulate

    spec, d = contact
    sc = dataclasses.replace(_scenario(spec, "force_soft"), duration=1.0)
    run = simulate(d.spec, sc, make_controller("arm-contact", d, sc), build_plant(d.spec, sc))
    ball = sc.ball
    assert ball is not None
    ctrl = ArmForceController(d.spec, d, (ball.x, ball.y))
    ref = ProposedController(ctrl.joints)
    law = ref.step_map()
    absM = np.abs(law.M)
    ctrl.reset(run.y[0])
    ref.reset(run.y[0])
    ref.step(run.y[0], ctrl.reference(run.y[0], run.r[0]))  # past the first (M0) step
    ctrl.step(run.y[0], run.r[0])
    n = ctrl.n_joints
    for y, r in zip(run.y[1:], run.r[1:], strict=True):
        S = ctrl._S.copy()
        u = ctrl.step(y, r)
        r_inner = ctrl.reference(y, r)
        ref.state = S
        u_ref = ref.step(y, r_inner)
        bound = ROUNDOFF * (absM @ np.abs(np.concatenate([S, y, r_inner])))
        m = law.integrated
        assert np.all(np.abs(u - u_ref) <= bound[m:])
        # S' = [z', g', y, u, r_inner]: z', g' and u within the bound, y and r_inner exact.
        new, old = ctrl._S, ref.state
        assert np.all(np.abs(new[:m] - old[:m]) <= bound[:m])
        assert np.all(np.abs(new[m + 4 * n : m + 5 * n] - u_ref) <= bound[m:])
        np.testing.assert_array_equal(new[m : m + 4 * n], y)
        np.testing.assert_array_equal(new[m + 5 * n :], r_inner)
        np.testing.assert_array_equal(ctrl.flags, ref.flags)
        # dhat = scale (z' - Lx y): z''s bound, that of Lx y, and the rounding of the product.
        dhat = ref.estimates()
        z_bound = bound[: law.observers] + ROUNDOFF * (np.abs(law.Lx) @ np.abs(y))
        slack = np.abs(law.scale) * z_bound + ROUNDOFF * np.abs(dhat)
        assert np.all(np.abs(ctrl.estimates() - dhat) <= slack)
        shown = ctrl.internals()
        np.testing.assert_array_equal(shown["spring_torque_reference"], r_inner[0::5])
        assert np.all(
            np.abs(shown["commanded_torque"] - ref.internals()["commanded_torque"]) <= bound[m:]
        )


def _advance(arm: Any, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    w = np.zeros(arm.n_payloads) if arm.n_payloads else None
    out: np.ndarray = arm.step(x, u, w)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("ball", ["force_soft", "force_stiff"])
def test_ball_scenarios_agree_with_four_times_the_substeps(
    contact: tuple[Any, Any], ball: str
) -> None:
    """Both balls: one period's error along the run (the integrator's own), and the closed
    loop's contact force and link angles (what the reports show) against the reference run."""
    from seadesign.plants import Arm
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.registry import make_controller
    from seadesign.sim.simulate import simulate

    spec, d = contact
    sc = _scenario(spec, ball)
    plant = build_plant(d.spec, sc)
    arm = plant.arms[0]
    fine_sc = dataclasses.replace(sc, substeps=REFERENCE_FACTOR * arm.substeps)
    fine = build_plant(d.spec, fine_sc).arms[0]
    run = simulate(d.spec, sc, make_controller("arm-contact", d, sc), plant)
    ref = simulate(
        d.spec, fine_sc, make_controller("arm-contact", d, fine_sc), build_plant(d.spec, fine_sc)
    )
    assert isinstance(fine, Arm) and fine.substeps == REFERENCE_FACTOR * arm.substeps

    # One period from the same state, along the run's torques.
    x = arm.rest_state(np.array(sc.initial))
    coarse_next, fine_next = [], []
    for u in run.motor_torque[:-1]:
        coarse_next.append(_advance(arm, x, u))
        fine_next.append(_advance(fine, x, u))
        x = coarse_next[-1]
    a, b = np.array(coarse_next), np.array(fine_next)
    n = arm.n_joints
    local_angle = float(np.abs(a[:, 2 * n : 3 * n] - b[:, 2 * n : 3 * n]).max())
    local_force = float(np.abs(arm.contact_forces(a) - arm.contact_forces(b)).max())
    assert local_angle <= LOCAL_ANGLE_ATOL, local_angle
    assert local_force <= LOCAL_FORCE_ATOL, local_force

    # The closed loop.
    assert run.contact_normal_force is not None and ref.contact_normal_force is not None
    force = float(np.abs(run.contact_normal_force - ref.contact_normal_force).max())
    vector = float(np.abs(run.contact_force - ref.contact_force).max())
    angle = float(np.abs(run.x[:, 2::4] - ref.x[:, 2::4]).max())
    assert max(force, vector) <= FORCE_ATOL, (force, vector)
    assert angle <= ANGLE_ATOL, angle
