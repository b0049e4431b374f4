"""LMI synthesis of K and P (Eq. 18): certificates re-checked, regions met, bound meaningful."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seadesign.design.certificate import recheck
from seadesign.design.law import error_input_map, output_row
from seadesign.design.model import joint_model
from seadesign.design.observer import design_observer
from seadesign.design.pipeline import design_joint
from seadesign.design.synthesis import synthesise
from seadesign.errors import DesignError
from seadesign.spec.spec import DesignRegion, Mode, NominalParameters, validate_spec

from .strategies import nominal_parameters, regions

#: Closed-loop poles from the characteristic polynomial vs from the certificate: roots of a
#: quartic with coefficients spanning ~1e10 lose a few digits; relative 1e-6 of |s|max.
POLE_RTOL = 1e-6


def error_system(
    p: NominalParameters,
    mode: Mode,
    g: float,
    d3: tuple[float, float],
    region: DesignRegion | None = None,
) -> Any:
    m = joint_model(p, region.max_natural_frequency if region else 400.0)
    obs = design_observer((complex(-g),) * 3)
    M = error_input_map(m, obs.L, mode)
    D = M @ m.G @ np.diag([obs.error_gains[0] * d3[0], obs.error_gains[0] * d3[1]])
    return m, D, output_row(m, mode)


def assert_in_region(poles: np.ndarray, region: DesignRegion) -> None:
    tol = POLE_RTOL * region.max_natural_frequency
    assert np.all(-poles.real >= region.decay_rate - tol)
    assert np.all(np.abs(poles) <= region.max_natural_frequency + tol)
    assert np.all(-poles.real / np.abs(poles) >= region.min_damping - 1e-9)


def synth(m: Any, D: np.ndarray, c: np.ndarray, region: DesignRegion) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return synthesise("j", m.Lambda, m.beta, D, c, region)


BENCH = NominalParameters(2.78, 15.0, 5000.0, 0.07, 0.005)
REGION = DesignRegion(30.0, 0.7, 400.0)


@pytest.fixture(scope="module")
def bench_synthesis() -> tuple[Any, ...]:
    m, D, c = error_system(BENCH, Mode.POSITION, 300.0, (1000.0, 1000.0))
    return m, D, c, synth(m, D, c, REGION)


def test_certificate_rechecks_and_poles_are_in_the_region(bench_synthesis: tuple[Any, ...]) -> None:
    m, _, _, syn = bench_synthesis
    assert syn.certificate.passed, syn.certificate.failures
    # Independent of the certificate: roots of the closed-loop characteristic polynomial.
    coeffs = np.concatenate([[1.0], (syn.K - m.a_c)[::-1]])
    roots = np.roots(coeffs)
    assert_in_region(roots, REGION)
    np.testing.assert_allclose(
        np.sort_complex(roots),
        np.sort_complex(np.array(syn.closed_loop_poles)),
        atol=POLE_RTOL * REGION.max_natural_frequency,
    )
    # Eq. (18): P > 0 and Q > 0 (Cholesky is invariant to the diagonal scaling of P and Q).
    np.linalg.cholesky(syn.P)
    S = np.diag(1.0 / np.sqrt(np.diag(syn.Q)))
    np.linalg.cholesky(S @ syn.Q @ S)
    # P is the inverse of the invariant ellipsoid's matrix X.
    S = np.diag(1.0 / np.sqrt(np.diag(syn.X)))
    np.testing.assert_allclose(
        S @ syn.X @ S @ np.linalg.inv(S) @ syn.P @ np.linalg.inv(S), np.eye(4), atol=1e-8
    )


def test_ultimate_bound_is_the_ellipsoid_extent(bench_synthesis: tuple[Any, ...]) -> None:
    _, _, c, syn = bench_synthesis
    assert syn.output_bound == pytest.approx(math.sqrt(c @ syn.X @ c), rel=1e-12)
    assert syn.output_bound > 0
    # The bound scales linearly with the disturbance bound (the ellipsoid scales with D).
    m, D, c2 = error_system(BENCH, Mode.POSITION, 300.0, (10000.0, 10000.0))
    syn10 = synth(m, D, c2, REGION)
    assert syn10.output_bound == pytest.approx(10 * syn.output_bound, rel=1e-3)


@pytest.mark.parametrize(
    ("tamper", "check"),
    [
        pytest.param(lambda K, X: (K * np.array([-1, 1, 1, 1]), X), "LMI", id="K0-sign"),
        pytest.param(lambda K, X: (K * 3.0, X), "LMI", id="K-times-3"),
        pytest.param(lambda K, X: (K, X * 0.25), "ellipsoid", id="X-shrunk"),
    ],
)
def test_recheck_refuses_tampered_results(
    bench_synthesis: tuple[Any, ...], tamper: Any, check: str
) -> None:
    m, D, _, syn = bench_synthesis
    K, X = tamper(syn.K.copy(), syn.X.copy())
    X = 0.5 * (X + X.T)
    cert, *_ = recheck(m.Lambda, m.beta, K, X, D, syn.multipliers, REGION)
    assert not cert.passed
    assert any(check in f for f in cert.failures)


def test_region_that_cannot_be_met_is_diagnosed() -> None:
    m, D, c = error_system(BENCH, Mode.POSITION, 300.0, (1000.0, 1000.0))
    with pytest.raises(DesignError) as info:
        synth(m, D, c, DesignRegion(500.0, 0.7, 400.0))
    assert info.value.exit_code == 1
    assert "design.decay_rate" in info.value.diagnosis
    assert "design.max_natural_frequency" in info.value.diagnosis


def test_zero_disturbance_bounds_still_give_a_certified_gain() -> None:
    m, D, c = error_system(BENCH, Mode.POSITION, 300.0, (0.0, 0.0))
    syn = synth(m, D, c, REGION)
    assert syn.certificate.passed and syn.output_bound == 0.0


@pytest.mark.slow
@settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    p=nominal_parameters,
    region=regions(),
    mode=st.sampled_from([Mode.POSITION, Mode.FORCE]),
    g=st.floats(min_value=0.5, max_value=2.0),
    d3=st.tuples(st.floats(1.0, 1e5), st.floats(1.0, 1e5)),
)
def test_random_admissible_joints_synthesise_and_recheck(
    p: NominalParameters, region: DesignRegion, mode: Mode, g: float, d3: tuple[float, float]
) -> None:
    m, D, c = error_system(p, mode, g * region.max_natural_frequency, d3, region)
    syn = synth(m, D, c, region)
    assert syn.certificate.passed
    assert_in_region(np.roots(np.concatenate([[1.0], (syn.K - m.a_c)[::-1]])), region)
    assert math.isfinite(syn.output_bound) and syn.output_bound > 0
    cert, *_ = recheck(m.Lambda, m.beta, syn.K, syn.X, D, syn.multipliers, region)
    assert cert.passed


def test_design_joint_on_bench_spec(bench_dict: dict[str, Any]) -> None:
    jd = design_joint(validate_spec(bench_dict), 0)
    assert jd.synthesis.certificate.passed
    assert jd.output_unit == "rad"
