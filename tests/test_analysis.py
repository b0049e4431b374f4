"""The continuous nominal loop: poles, margins and bandwidth checked independently."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from seadesign.design.pipeline import JointDesign
from seadesign.spec.spec import Mode

#: A k-fold repeated eigenvalue is only accurate to ~eps^(1/k) relative (the observer poles
#: appear twice, each channel a triple root): 6-fold -> ~2e-3 relative.
REPEATED_POLE_RTOL = 5e-3
#: Margins from a dense independent frequency sweep vs python-control's crossings.
MARGIN_RTOL = 2e-3


def _expected_poles(jd: JointDesign) -> list[complex]:
    poles = list(jd.synthesis.closed_loop_poles) + list(jd.observer.poles) * 2
    if jd.spec.mode is Mode.FORCE:
        # The generator's link m_n s^2 + (b_mn + Bv) s + Kv, and its constant anchor.
        p = jd.model.parameters
        kv, bv = jd.spec.force_regulariser
        poles += [*np.roots([p.link_inertia, p.link_damping + bv, kv]), 0.0]
    return poles


def _check_separation(jd: JointDesign) -> None:
    got = np.array(jd.loops.closed_poles)
    expected = _expected_poles(jd)
    assert len(got) == len(expected)
    for p in expected:
        assert np.min(np.abs(got - p)) <= REPEATED_POLE_RTOL * max(abs(p), 1.0), p


def test_nominal_loop_poles_are_error_observer_and_generator_poles(
    bench_design: Any, mixed_design: Any
) -> None:
    """Separation: plant + DOb + law has exactly the designed poles (nominal model)."""
    for jd in (*bench_design.joints, *mixed_design.joints):
        _check_separation(jd)


def _freq(ssd: Any, w: np.ndarray) -> np.ndarray:
    n = ssd.A.shape[0]
    return np.array(
        [(ssd.C @ np.linalg.solve(1j * x * np.eye(n) - ssd.A, ssd.B) + ssd.D)[0, 0] for x in w]
    )


def test_margins_agree_with_an_independent_sweep(bench_design: Any, mixed_design: Any) -> None:
    for jd in (*bench_design.joints, *mixed_design.joints):
        mg = jd.margins
        w = np.geomspace(mg.gain_crossover / 1.2, mg.gain_crossover * 1.2, 4001)
        L = _freq(jd.loops.loop, w)
        k = int(np.argmin(np.abs(np.abs(L) - 1.0)))
        assert w[k] == _approx(mg.gain_crossover)
        pm = math.degrees(np.angle(L[k])) + 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        assert abs(pm - mg.phase_margin_deg) < 0.2
        assert mg.delay_margin == _approx(math.radians(mg.phase_margin_deg) / mg.gain_crossover)
        assert 0 < mg.delay_margin < math.inf


def _approx(x: float) -> Any:
    return pytest.approx(x, rel=MARGIN_RTOL)


def test_position_feedback_bandwidth_is_that_of_the_error_polynomial(bench_design: Any) -> None:
    """Nominal, no disturbance, derivatives not fed forward: T(s) = K1 / det(sI - Acl)."""
    jd = bench_design.joints[0]
    coeffs = np.concatenate([[1.0], (jd.synthesis.K - jd.model.a_c)[::-1]])
    w = np.geomspace(1.0, 1e4, 200_001)
    T = np.abs(coeffs[-1] / np.polyval(coeffs, 1j * w))
    bw = w[np.argmax(1 / math.sqrt(2) > T)]
    assert jd.margins.bandwidth == _approx(bw)


def _bits(x: Any) -> bytes:
    a = np.asarray(x)
    return bytes(str(a.dtype), "ascii") + bytes(str(a.shape), "ascii") + a.tobytes()


def _same_as_python_control(ssd: Any, w: np.ndarray) -> None:
    """The numpy analysis gives python-control's bits: margins' crossings and responses."""
    import control

    from seadesign.design.analysis import _crossings, _response

    gm, pm, _, wpc, wgc, _ = control.stability_margins(ssd.system(), returnall=True)
    for got, ref in zip(_crossings(ssd), (gm, pm, wpc, wgc), strict=True):
        assert _bits(got) == _bits(np.atleast_1d(ref))
    ref_w = np.asarray(control.frequency_response(ssd.system(), w).complex).reshape(-1)
    assert _bits(_response(ssd, w)) == _bits(ref_w)


def test_numpy_analysis_is_python_control_bit_for_bit(bench_design: Any, mixed_design: Any) -> None:
    import control

    from seadesign.design.analysis import StateSpaceData, _negated_series, frequency_grid
    from seadesign.design.law import continuous_controller

    for jd in (*bench_design.joints, *mixed_design.joints):
        obs, law, m = jd.observer_matrices, jd.law, jd.model
        cc = continuous_controller(law, obs.Az, obs.Bzx, obs.Bzu, obs.Lx)
        P = control.ss(m.A, m.b[:, None], np.eye(4), np.zeros((4, 1)))
        L = -control.series(P, control.ss(cc.Ac, cc.Bc, cc.Cq, cc.Dx))
        got = _negated_series(
            StateSpaceData(m.A, m.b[:, None], np.eye(4), np.zeros((4, 1))),
            StateSpaceData(cc.Ac, cc.Bc, cc.Cq, cc.Dx),
        )
        for a, b in zip((got.A, got.B, got.C, got.D), (L.A, L.B, L.C, L.D), strict=True):
            assert _bits(a) == _bits(b)
        assert _bits(jd.loops.loop.A) == _bits(L.A)
        w = frequency_grid(*jd.analysis_range)
        _same_as_python_control(jd.loops.loop, w)
        _same_as_python_control(jd.loops.closed, w)


def test_numpy_analysis_matches_python_control_on_other_systems() -> None:
    """Random SISO loops (with feedthrough, unstable ones too), as the baselines analyse."""
    from seadesign.design.analysis import StateSpaceData

    rng = np.random.default_rng(7)
    w = np.geomspace(1e-2, 1e3, 300)
    for n in (2, 3, 5, 8, 11):
        for shift in (-0.5, 0.5, 2.0):
            A = rng.normal(size=(n, n)) - shift * np.eye(n)
            B, C, D = rng.normal(size=(n, 1)), rng.normal(size=(1, n)), rng.normal(size=(1, 1))
            _same_as_python_control(StateSpaceData(A, 10 * B, C, D), w)
            _same_as_python_control(StateSpaceData(A, B, C, np.zeros((1, 1))), w)
