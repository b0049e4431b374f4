"""The certified ultimate bound against the continuous nominal loop it is certified for.

The nominal plant of Eq. (7) with smooth matched and mismatched disturbances, the continuous
two-channel DOb and the law of Eqs. (15)-(16) are integrated together with the predicted error
system ``e' = (Lambda - beta K) e + M G`` driven by the actual zeroth-order estimation errors
``G``. This is the setting in which the bound's assumptions hold (continuous time, exact
measurements, no saturation, disturbances with bounded third derivatives), so after the
transients the controlled error must stay inside it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from seadesign.design.pipeline import JointDesign
from seadesign.spec.spec import Mode

#: solve_ivp tolerances: tight enough that integration error is far below the agreement asked.
RTOL, ATOL = 1e-11, 1e-14
#: Agreement between simulated and predicted Brunovsky error, relative to the error's peak.
PREDICTION_TOL = 1e-5
#: Frequencies of the test disturbances (Hz): matched 3, mismatched 2; their amplitudes are
#: chosen so that the sup of each third derivative equals the spec's disturbance bound.
MATCHED_HZ, MISMATCHED_HZ = 3.0, 2.0
#: Transients are over after this many time constants of the slowest designed pole.
SETTLE_TAUS = 10.0


def _signals(t: float, amp: float, w: float) -> np.ndarray:
    """amp * sin(w t) and its derivatives 0..4."""
    s, c = math.sin(w * t), math.cos(w * t)
    return amp * np.array([s, w * c, -(w**2) * s, -(w**3) * c, w**4 * s], dtype=np.float64)


def simulate(
    jd: JointDesign, dist: tuple[float, float, float, float], duration: float = 1.2
) -> dict[str, Any]:
    """Integrate plant + DOb + generator + law + predicted error system."""
    m, law, om = jd.model, jd.law, jd.observer_matrices
    J, k, mn = m.parameters.motor_inertia, m.parameters.stiffness, m.parameters.link_inertia
    am, wm, amm, wmm = dist
    ng = law.n_generator
    M = jd.error_map @ np.diag(
        1.0 / np.array([jd.estimation_bounds.matched[0], jd.estimation_bounds.mismatched[0]])
    )  # D = M' diag(bounds): M' maps torque errors to w
    Acl = m.Lambda - np.outer(m.beta, jd.synthesis.K)

    def ref(t: float) -> np.ndarray:
        if jd.spec.mode is Mode.POSITION:
            return _signals(t, 0.3, 2 * math.pi)
        r = _signals(t, 5.0, 2 * math.pi * 2)
        r[3:] = 0.0
        return r

    def parts(t: float, y: np.ndarray) -> tuple[Any, ...]:
        x, z, g, ep = y[:4], y[4:10], y[10 : 10 + ng], y[10 + ng :]
        r = ref(t)
        dhat = z - om.Lx @ x
        u = law.Fx @ x + law.Fr @ r + law.Fg @ g + law.Fd @ dhat
        tm, tmm = _signals(t, am, wm)[0], _signals(t, amm, wmm)[0]
        return x, z, g, ep, r, dhat, u, tm, tmm

    def f(t: float, y: np.ndarray) -> np.ndarray:
        x, z, g, ep, r, dhat, u, tm, tmm = parts(t, y)
        tau_dis = np.array([0.0, tm / J, 0.0, tmm / mn])
        dx = m.A @ x + m.b * u - tau_dis
        dz = om.Az @ z + om.Bzx @ x + om.Bzu * u
        dg = law.Ag @ g + law.Bgr @ r + law.Bgd @ dhat if ng else np.zeros(0)
        err = np.array([tm - J * dhat[0], tmm - mn * dhat[3]])
        dep = Acl @ ep + M @ err
        return np.concatenate([dx, dz, dg, dep])

    x0 = np.zeros(4)
    z0 = om.Lx @ x0
    g0 = np.zeros(ng)
    r0 = ref(0.0)
    e0 = law.Xr @ r0 + law.Xg @ g0 - m.T @ x0  # dhat(0) = 0
    y0 = np.concatenate([x0, z0, g0, e0])
    ts = np.linspace(0.0, duration, int(2000 * duration) + 1)
    sol = solve_ivp(f, (0.0, duration), y0, method="LSODA", t_eval=ts, rtol=RTOL, atol=ATOL)
    if not sol.success:
        raise RuntimeError(f"integration failed: {sol.message}")
    e_sim, e_pred, out = [], [], []
    for t, y in zip(sol.t, sol.y.T, strict=True):
        x, _, g, ep, r, dhat, *_ = parts(t, y)
        xi_ref = law.Xr @ r + law.Xg @ g + law.Xd @ dhat
        e_sim.append(xi_ref - m.T @ x)
        e_pred.append(ep)
        if jd.spec.mode is Mode.POSITION:
            out.append(x[2] - r[0])
        else:  # the generator's reference: s^T xi_ref (tau_ref less the regulariser's pull)
            s = m.spring_torque_row()
            out.append(k * (x[0] - x[2]) - float(s @ xi_ref))
    return {"t": sol.t, "e": np.array(e_sim), "ep": np.array(e_pred), "out": np.array(out)}


def bound_holds(jd: JointDesign) -> tuple[bool, float, float]:
    """(holds, worst observed |error| after settling, certified bound) with disturbances at the
    spec's third-derivative bounds."""
    b = jd.spec.disturbance_bounds
    wm, wmm = 2 * math.pi * MATCHED_HZ, 2 * math.pi * MISMATCHED_HZ
    dist = (b.matched / wm**3, wm, b.mismatched / wmm**3, wmm)
    settle = SETTLE_TAUS / jd.spec.design.decay_rate
    res = simulate(jd, dist, duration=settle + 1.0 / MISMATCHED_HZ)
    after = res["t"] >= settle
    worst = float(np.max(np.abs(res["out"][after])))
    bound = jd.synthesis.output_bound
    return worst <= bound, worst, bound
