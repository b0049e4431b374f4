"""The second-order DOb: gains, matrices of Eq. (11), error dynamics of Eq. (12), error bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from seadesign.design.observer import binomial_gains, design_observer, gains_from_poles, stacked

#: Exact algebra on gains of size up to g^3 ~ 1e9: float64 round-off only.
GAIN_RTOL = 1e-12
#: Numerical L1 norms (trapezoid on 400 samples per time constant) against an independent
#: high-resolution integration: agree to 1e-4.
L1_RTOL = 1e-4


def test_binomial_gains() -> None:
    np.testing.assert_allclose(binomial_gains(300.0), [900.0, 270000.0, 2.7e7], rtol=GAIN_RTOL)
    np.testing.assert_allclose(
        gains_from_poles((-300.0,) * 3), binomial_gains(300.0), rtol=GAIN_RTOL
    )


@pytest.mark.parametrize(
    "poles",
    [
        pytest.param((-300 + 0j,) * 3, id="binomial"),
        pytest.param((-100 + 0j, -300 + 0j, -700 + 0j), id="distinct-real"),
        pytest.param((-400 + 0j, -300 + 200j, -300 - 200j), id="complex-pair"),
    ],
)
def test_error_dynamics_have_the_chosen_poles(poles: tuple[complex, ...]) -> None:
    obs = design_observer(poles)  # type: ignore[arg-type]
    # Compare characteristic polynomials: a triple root's eigenvalues are only accurate to
    # ~eps^(1/3) relative, the coefficients to eps.
    np.testing.assert_allclose(np.poly(obs.Ao), np.poly(np.array(poles)).real, rtol=GAIN_RTOL)


def test_binomial_error_bounds_are_the_closed_forms() -> None:
    g = 300.0
    obs = design_observer((complex(-g),) * 3)
    assert obs.bounds_exact
    np.testing.assert_allclose(obs.error_gains, [1 / g**3, 3 / g**2, 3 / g], rtol=GAIN_RTOL)
    np.testing.assert_allclose(obs.error_bounds(1000.0), 1000.0 * obs.error_gains)


def _l1_reference(num: list[float], den: np.ndarray, t_end: float) -> float:
    t = np.linspace(0.0, t_end, 100_001)
    _, h = signal.impulse((num, den), T=t)
    return float(np.trapezoid(np.abs(h), t))


@pytest.mark.parametrize(
    "poles",
    [
        pytest.param((-100 + 0j, -300 + 0j, -700 + 0j), id="distinct-real"),
        pytest.param((-400 + 0j, -300 + 200j, -300 - 200j), id="complex-pair"),
        pytest.param((-50 + 0j, -60 + 300j, -60 - 300j), id="lightly-damped-pair"),
    ],
)
def test_error_gains_are_l1_norms_of_the_error_transfer_functions(
    poles: tuple[complex, ...],
) -> None:
    obs = design_observer(poles)  # type: ignore[arg-type]
    L1, L2, L3 = obs.L
    den = np.array([1.0, L1, L2, L3])
    t_end = 40.0 / min(-p.real for p in poles)
    refs = [
        _l1_reference([1.0], den, t_end),
        _l1_reference([1.0, L1], den, t_end),
        _l1_reference([1.0, L1, L2], den, t_end),
    ]
    np.testing.assert_allclose(obs.error_gains, refs, rtol=L1_RTOL)
    if not obs.bounds_exact:  # the numerical norm is inflated to stay an upper bound
        assert np.all(obs.error_gains >= np.array(refs) * (1 - 1e-6))
    # The peak gain is never below the DC gain.
    assert np.all(obs.error_gains >= np.array([1, L1, L2]) / L3 * (1 - L1_RTOL))


def test_positive_pole_is_rejected() -> None:
    with pytest.raises(ValueError, match="negative real parts"):
        design_observer((complex(1.0), complex(-1.0), complex(-2.0)))


def test_stacked_observer_estimates_a_disturbance_and_its_derivatives() -> None:
    """Open-loop plant row with a known disturbance: estimates converge to d, d', d''."""
    from scipy.integrate import solve_ivp

    A = np.array([[0, 1, 0, 0], [-1800.0, -5.4, 1800.0, 0], [0, 0, 0, 1], [7e4, 0, -7e4, -0.07]])
    b = np.array([0.0, 0.36, 0.0, 0.0])
    obs = design_observer((complex(-300.0),) * 3)
    so = stacked(obs, A, b)
    w = 2 * math.pi * 2

    def d(t: float) -> np.ndarray:  # both channels, value and two derivatives
        return np.array([math.sin(w * t), w * math.cos(w * t), -(w**2) * math.sin(w * t)])

    def f(t: float, y: np.ndarray) -> np.ndarray:
        x, z = y[:4], y[4:]
        u = 3.0 * math.sin(5 * t)
        dis = np.array([0.0, 2 * d(t)[0], 0.0, -d(t)[0]])
        return np.concatenate([A @ x + b * u - dis, so.Az @ z + so.Bzx @ x + so.Bzu * u])

    sol = solve_ivp(f, (0.0, 0.5), np.zeros(10), rtol=1e-10, atol=1e-12, dense_output=True)
    t = 0.5
    y = sol.sol(t)
    dhat = y[4:] - so.Lx @ y[:4]
    truth = np.concatenate([2 * d(t), -d(t)])
    d3 = w**3  # sup |d'''| of sin(w t)
    bounds = np.concatenate([2 * obs.error_bounds(d3), obs.error_bounds(d3)])
    assert np.all(np.abs(dhat - truth) <= bounds), (dhat - truth, bounds)
