"""The symbolic model and Brunovsky form against the closed forms of the notes (section 1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from seadesign.design.model import MAX_CONDITION, joint_model, symbolic_model
from seadesign.errors import ModelError
from seadesign.spec.spec import NominalParameters

from .strategies import nominal_parameters

#: Closed forms and evaluated symbolic expressions agree to float64 round-off amplified by the
#: (bounded, <= MAX_CONDITION) conditioning; 1e-9 relative leaves a wide margin.
CLOSED_FORM_RTOL = 1e-9

BENCH = NominalParameters(2.78, 15.0, 5000.0, 0.07, 0.005)


def closed_forms(p: NominalParameters) -> dict[str, np.ndarray]:
    J, bJ, k, m, bm = p.as_tuple()
    return {
        "t1": np.array([0.0, 0.0, J * m / k, 0.0]),
        "a_c": np.array(
            [
                0.0,
                -k * (bJ + bm) / (J * m),
                -(J * k + bJ * bm + k * m) / (J * m),
                -(bm / m + bJ / J),
            ]
        ),
        # Gamma = G @ [tau_m, tau_mm]
        "G": np.array(
            [
                [0.0, 0.0],
                [0.0, J / k],
                [0.0, -J * bm / (k * m)],
                [1.0, J * bm**2 / (k * m**2) - J / m],
            ]
        ),
        "spring": np.array([0.0, k * bm / (J * m), k / J, 0.0]),
    }


def assert_model_matches_closed_forms(p: NominalParameters) -> None:
    m = joint_model(p, 400.0)
    cf = closed_forms(p)
    np.testing.assert_allclose(m.T[0], cf["t1"], rtol=CLOSED_FORM_RTOL, atol=0)
    np.testing.assert_allclose(m.a_c, cf["a_c"], rtol=CLOSED_FORM_RTOL, atol=0)
    scale = np.abs(cf["G"]).max(axis=0)
    np.testing.assert_allclose(m.G / scale, cf["G"] / scale, rtol=0, atol=CLOSED_FORM_RTOL)
    s = m.spring_torque_row()
    np.testing.assert_allclose(s, cf["spring"], rtol=0, atol=CLOSED_FORM_RTOL * abs(s).max())
    # Lambda is companion with last row a_c, beta = e4, and T A T^-1 = Lambda.
    np.testing.assert_allclose(m.Lambda[:3], np.eye(4)[1:], atol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(m.Lambda[3], m.a_c, rtol=CLOSED_FORM_RTOL)
    np.testing.assert_allclose(m.beta, np.eye(4)[3], atol=CLOSED_FORM_RTOL)
    TAT = m.T @ m.A @ m.T_inv
    np.testing.assert_allclose(TAT, m.Lambda, rtol=1e-7, atol=1e-7 * np.abs(m.Lambda).max())
    # T is the Brunovsky transform: rows t1 A^i.
    for i in range(4):
        np.testing.assert_allclose(m.T[i], cf["t1"] @ np.linalg.matrix_power(m.A, i), rtol=1e-9)


def test_bench_model_matches_closed_forms() -> None:
    assert_model_matches_closed_forms(BENCH)


@settings(
    max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(nominal_parameters)
def test_random_admissible_models_match_closed_forms(p: NominalParameters) -> None:
    m = joint_model(p, 400.0)
    assert np.isfinite(np.linalg.cond(m.T))
    assert m.ctrb_condition <= MAX_CONDITION and m.T_condition <= MAX_CONDITION
    assert_model_matches_closed_forms(p)


def test_functions_are_named_casadi_functions() -> None:
    sym = symbolic_model()
    names = {
        f.name() for f in (sym.A, sym.b, sym.ctrb, sym.T, sym.Lambda, sym.beta, sym.a_c, sym.Gamma)
    }
    assert names == {
        "sea_A",
        "sea_b",
        "sea_ctrb",
        "sea_T",
        "sea_Lambda",
        "sea_beta",
        "sea_a_c",
        "sea_Gamma",
    }
    assert sym.Gamma.n_in() == 3 and sym.T.n_in() == 1


def test_brunovsky_matches_python_control_canonical_form() -> None:
    control = pytest.importorskip("control")
    m = joint_model(BENCH, 400.0)
    sys = control.ss(m.A, m.b[:, None], np.eye(4)[2:3], np.zeros((1, 1)))
    _, Tc = control.canonical_form(sys, "reachable")
    # python-control's reachable form orders the states the other way round (z = Tc x).
    scale = Tc[::-1][0, 2] / m.T[0, 2]
    np.testing.assert_allclose(Tc[::-1] / scale, m.T, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize(
    ("index", "factor", "blamed"),
    [
        pytest.param(0, 1e-8, "motor_inertia", id="tiny-motor-inertia"),
        pytest.param(1, 1e8, "motor_damping", id="huge-motor-damping"),
        pytest.param(2, 1e-12, "stiffness", id="tiny-stiffness"),
        pytest.param(3, 1e-8, "link_inertia", id="tiny-link-inertia"),
        pytest.param(4, 1e8, "link_damping", id="huge-link-damping"),
        pytest.param(1, 1e6 / 15, "motor_damping", id="large-motor-damping"),
        pytest.param(3, 1e12 / 0.07, "link_inertia", id="huge-link-inertia"),
        pytest.param(0, 1e-300, "motor_inertia", id="denormal-motor-inertia"),
    ],
)
def test_ill_conditioned_joint_is_refused_naming_the_parameter(
    index: int, factor: float, blamed: str
) -> None:
    p = list(BENCH.as_tuple())
    p[index] *= factor
    with pytest.raises(ModelError) as info:
        joint_model(NominalParameters(*p), 400.0, "joints[0].nominal")
    problem = info.value.problems[0]
    assert problem.path == f"joints[0].nominal.{blamed}"
    assert "condition number" in problem.message
    assert info.value.exit_code == 2


def test_design_frequency_far_from_the_joint_is_blamed() -> None:
    with pytest.raises(ModelError) as info:
        joint_model(BENCH, 1e-3, "joints[0].nominal")
    assert info.value.problems[0].path == "joints[0].design.max_natural_frequency"
