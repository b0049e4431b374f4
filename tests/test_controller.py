"""The discrete controller on the exactly discretised nominal plant of Eq. (7)."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
import scipy.linalg

from seadesign.design.controller import (
    FLAG_NONFINITE,
    FLAG_SATURATED,
    ProposedController,
)
from seadesign.design.discretisation import foh_discretise
from seadesign.design.pipeline import design_joint, discretise
from seadesign.spec.spec import validate_spec

#: On the nominal plant with no disturbance the only estimation error is the curvature of x
#: between samples that the first-order hold misses: O(T^2) of the plant's third derivative.
#: Measured 1.4e-3 N m (matched) at T = 0.5 ms for a 0.5 rad, 0.5 Hz sine; 1e-2 N m is the
#: "near zero" asked for (the bench joint holds ~60 N m at the sine's peak acceleration).
NOMINAL_ESTIMATE_TOL = 1e-2
#: Tracking error of the same run: measured 4e-8 rad at 0.5 ms.
NOMINAL_TRACKING_TOL = 1e-6


def _plant(jd: Any, T: float) -> tuple[np.ndarray, np.ndarray]:
    m = jd.model
    E = scipy.linalg.expm(np.block([[m.A, m.b[:, None]], [np.zeros((1, 5))]]) * T)
    return E[:4, :4], E[:4, 4]


def _design(bench_dict: dict[str, Any], T: float, mode: str = "position") -> Any:
    bench_dict["sample_time"] = T
    bench_dict["joints"][0]["mode"] = mode
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_joint(validate_spec(bench_dict), 0)


def _run(jd: Any, T: float, mode: str = "position", duration: float = 4.0) -> dict[str, Any]:
    ctrl = ProposedController([discretise(jd, T, math.inf)])
    Ad, Bd = _plant(jd, T)
    w, amp = 2 * math.pi * 0.5, (0.5 if mode == "position" else 10.0)
    x = np.zeros(4)
    ctrl.reset(x)
    err, est = [], []
    n = round(duration / T)
    for k in range(n):
        t = k * T
        s, c = math.sin(w * t), math.cos(w * t)
        r = amp * np.array([s, w * c, -(w**2) * s, -(w**3) * c, w**4 * s])
        if mode == "force":
            r[3:] = 0.0
        u = ctrl.step(x, r)
        k_n = jd.model.parameters.stiffness
        out = x[2] if mode == "position" else k_n * (x[0] - x[2])
        err.append(out - r[0])
        est.append(ctrl.estimates())
        x = Ad @ x + Bd * u[0]
    skip = n // 4
    return {
        "err": float(np.max(np.abs(err[skip:]))),
        "est": np.max(np.abs(np.array(est[skip:])), axis=0),
    }


def test_foh_discretisation_is_exact_for_ramps() -> None:
    rng = np.random.default_rng(3)
    A = np.array([[-2.0, 1.0], [-3.0, -1.0]])
    B = rng.normal(size=(2, 1))
    T = 0.1
    Phi, G0, G1, _ = foh_discretise(A, B, T)
    w0, w1 = 0.3, -0.7
    z = Phi @ np.array([1.0, 0.5]) + G0[:, 0] * w0 + G1[:, 0] * w1
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        lambda t, z: A @ z + B[:, 0] * (w0 + (w1 - w0) * t / T),
        (0, T),
        [1.0, 0.5],
        rtol=1e-12,
        atol=1e-14,
    )
    np.testing.assert_allclose(z, sol.y[:, -1], rtol=1e-9)


def test_nominal_plant_estimates_stay_near_zero_and_tracking_is_tight(
    bench_dict: dict[str, Any],
) -> None:
    T = 0.0005
    res = _run(_design(bench_dict, T), T)
    assert np.all(res["est"][[0, 3]] < NOMINAL_ESTIMATE_TOL), res["est"]
    assert res["err"] < NOMINAL_TRACKING_TOL


@pytest.mark.parametrize("mode", ["position", "force"])
def test_tracking_error_shrinks_with_the_sample_time(bench_data: dict[str, Any], mode: str) -> None:
    import copy

    errs = []
    for T in (0.001, 0.0005, 0.00025):
        jd = _design(copy.deepcopy(bench_data), T, mode)
        errs.append(_run(jd, T, mode, duration=2.0)["err"])
    assert errs[0] > errs[1] > errs[2], errs


def test_non_finite_input_holds_output_and_state(bench_dict: dict[str, Any]) -> None:
    T = 0.0005
    ctrl = ProposedController([discretise(_design(bench_dict, T), T, math.inf)])
    x = np.array([0.01, 0.0, 0.0, 0.0])
    r = np.zeros(5)
    ctrl.reset(x)
    u0 = ctrl.step(x, r)
    est = ctrl.estimates()
    u1 = ctrl.step(np.array([np.nan, 0, 0, 0]), r)
    assert u1[0] == u0[0] and ctrl.flags[0] & FLAG_NONFINITE
    np.testing.assert_array_equal(ctrl.estimates(), est)
    u2 = ctrl.step(x, np.array([np.inf, 0, 0, 0, 0]))
    assert u2[0] == u0[0] and ctrl.flags[0] & FLAG_NONFINITE
    # A clean sample afterwards continues as if the bad ones never happened.
    ref = ProposedController([discretise(_design(bench_dict, T), T, math.inf)])
    ref.reset(x)
    ref.step(x, r)
    assert ctrl.step(x, r)[0] == ref.step(x, r)[0]
    assert ctrl.flags[0] == 0


def test_saturation_clips_and_flags(bench_dict: dict[str, Any]) -> None:
    T = 0.0005
    ctrl = ProposedController([discretise(_design(bench_dict, T), T, 5.0)])
    ctrl.reset(np.zeros(4))
    u = ctrl.step(np.zeros(4), np.array([1.0, 0, 0, 0, 0]))
    assert u[0] == 5.0 and ctrl.flags[0] & FLAG_SATURATED


def test_reset_at_rest_holds_a_static_load(bench_dict: dict[str, Any]) -> None:
    """Holding 20 N m in the spring at rest: the estimate starts at that load, no jump in u."""
    T = 0.0005
    jd = _design(bench_dict, T)
    ctrl = ProposedController([discretise(jd, T, math.inf)])
    k = jd.model.parameters.stiffness
    x = np.array([20.0 / k, 0.0, 0.0, 0.0])
    ctrl.reset(x)
    u = ctrl.step(x, np.zeros(5))
    assert ctrl.estimates()[3] == pytest.approx(20.0)
    assert u[0] == pytest.approx(20.0, rel=1e-6)


def _foh_unreduced(A: Any, B: Any, T: float, Bz: Any) -> tuple[Any, ...]:
    """The FOH discretisation straight from expm of the augmented generator: no structure."""
    n, m, p = A.shape[0], B.shape[1], Bz.shape[1]
    M = np.zeros((n + 2 * m + p, n + 2 * m + p))
    M[:n, :n], M[:n, n : n + m], M[:n, n + 2 * m :] = A, B, Bz
    M[n : n + m, n + m : n + 2 * m] = np.eye(m)
    E = scipy.linalg.expm(M * T)
    Gb = E[:n, n + m : n + 2 * m] / T
    return E[:n, :n], E[:n, n : n + m] - Gb, Gb, E[:n, n + 2 * m :]


def test_foh_keeps_structure_and_agrees_with_plain_expm() -> None:
    """Negated, duplicated, zero and unrelated input columns, block-decoupled states: the
    structured discretisation equals the plain one to round-off, has exact zeros where no path
    exists, and exactly negated columns where B has them."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        n1, n2 = 2, 3
        A = np.zeros((n1 + n2, n1 + n2))
        A[:n1, :n1] = rng.normal(size=(n1, n1)) - 2 * np.eye(n1)
        A[n1:, n1:] = rng.normal(size=(n2, n2)) - 2 * np.eye(n2)
        b0, b1 = rng.normal(size=n1 + n2), rng.normal(size=n1 + n2)
        b1[:n1] = 0.0  # drives the second block only
        B = np.column_stack([b0, b1, -b0, np.zeros(n1 + n2), b1])
        Bz = np.zeros((n1 + n2, 1))
        Bz[:n1, 0] = rng.normal(size=n1)  # the first block only
        T = 10 ** rng.uniform(-3, -1)
        got = foh_discretise(A, B, T, Bz)
        want = _foh_unreduced(A, B, T, Bz)
        for g, w in zip(got, want, strict=True):
            assert np.allclose(g, w, rtol=1e-12, atol=1e-14 * np.abs(w).max())
        Phi, G0, G1, Gv = got
        assert not Phi[:n1, n1:].any() and not Phi[n1:, :n1].any()  # decoupled blocks
        assert not G0[:n1, 1].any() and not G1[:n1, 4].any()  # b1 never reaches block 1
        assert not Gv[n1:].any()
        assert np.array_equal(G0[:, 2], -G0[:, 0]) and np.array_equal(G1[:, 2], -G1[:, 0])
        assert not G0[:, 3].any() and not G1[:, 3].any()
