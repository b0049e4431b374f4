"""The fast paths of planar3's contact scenarios against their references: the compiled
contact-force step against ``ProposedController``."""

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
    from seadesign.design.controller import ProposedController
    from seadesign.sim.arm_force import ArmForceController
    from seadesign.sim.runs import make_controller
    from seadesign.sim.simulate import build_plant, simulate

    spec, d = contact
    sc = dataclasses.replace(_scenario(spec, "force_soft"), duration=1.0)
    run = simulate(d.spec, sc, make_controller("arm", d, sc), build_plant(d.spec, sc))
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
