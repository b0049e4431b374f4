"""The arm-level law's tip-payload estimate (``law``'s module docstring: ``m' = gamma phi^T
rho_f / phi^T phi``), normalised with a floor where gravity hardly sees the payload."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from seadesign.plants.nominal import nominal_arm
from seadesign.spec.spec import Spec

#: The payload estimate's normalisation floor, as a share of the most torque a unit tip mass
#: can put on a joint (gravity times the chain's length): below 5 % of it the estimate slows
#: instead of speeding up. planar3's postures stay above it (its estimate is unchanged).
PAYLOAD_OBSERVABILITY = 0.05


def phi_floor(spec: Spec) -> float:
    """``PAYLOAD_OBSERVABILITY`` times the most torque a unit tip mass can put on a joint
    (gravity times the chain's length), N m/kg."""
    arm = nominal_arm(spec)
    return PAYLOAD_OBSERVABILITY * arm.gravity * sum(arm.link_lengths)


def payload_estimate(
    model: ca.Function,
    s: ca.SX,
    sl: dict[str, slice],
    q: ca.SX,
    m: ca.SX,
    residual_terms: tuple[ca.SX, ca.SX, ca.SX],
    g: Any,
    T: float,
    phi_floor: float,
) -> tuple[ca.SX, ca.SX]:
    """``(m+, rho_f+)``: ``rho = tau_s - (tau_d - g0(q_d) + g0(q))`` (``residual_terms`` are
    ``tau_s, tau_d, g0(q_d)``), ``rho_f+ = a rho_f + (1 - a) rho``, ``a = exp(-w_f T)``, and
    ``m+ = m + T gamma phi^T rho_f+ / max(phi^T phi, phi_floor^2)``, ``phi = dg0/dm (q)``.
    The floor slows the estimate where gravity hardly sees the payload (an arm standing up:
    ``phi -> 0``): normalised by ``phi^T phi`` alone its gain grows as ``1 / |phi|``, and the
    residual's inertial errors during a motion then drive it away (a 2-joint chain upright
    diverged on a 0.2 rad step; ``PAYLOAD_OBSERVABILITY``)."""
    n = q.shape[0]
    tau_s, tau, g_d = residual_terms
    jet_q = ca.SX.zeros(5 * n)
    jet_q[0::5] = q
    _, _, _, g_q, phi = model(jet_q, m)
    rho = tau_s - (tau - g_d + g_q)
    a_f = (
        ca.exp(-g.payload_filter * T)
        if isinstance(g.payload_filter, ca.SX)
        else math.exp(-g.payload_filter * T)
    )
    rf_next = a_f * s[sl["rf"]] + (1.0 - a_f) * rho
    scale = ca.fmax(ca.dot(phi, phi), phi_floor**2)
    m_next = m + T * g.payload_gain * ca.dot(phi, rf_next) / scale
    return m_next, rf_next
