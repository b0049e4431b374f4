"""The arm-level law's tip-payload estimate (``law``'s module docstring: ``m' = gamma phi^T
rho_f / phi^T phi``), normalised with a floor where gravity hardly sees the payload, and
projected onto the masses that leave the law's model an arm (``payload_mass_floor``)."""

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


#: The least share of the nominal arm's inertia a negative payload estimate may leave, in any
#: direction of joint space: ``M0(q; m) >= (1 - PAYLOAD_INERTIA_SHARE) M0(q; 0)``.
PAYLOAD_INERTIA_SHARE = 0.5
#: Postures sampled for that bound (scrambled Sobol over every joint's full turn, seeded).
PAYLOAD_FLOOR_POSTURES, PAYLOAD_FLOOR_SEED = 512, 0


def payload_mass_floor(spec: Spec) -> float:
    """The least payload estimate the law accepts (kg, negative): a lighter arm than nominal
    shows as a negative tip mass, and that is what the estimate is for, but a point mass of
    ``m`` adds ``m D(q)`` to the mass matrix (``D = M0(q; 1) - M0(q; 0) = J_tip^T J_tip``), so a
    negative one beyond ``-1 / max eig(M0(q; 0)^-1 D(q))`` makes the model's ``M0`` singular,
    and with it the Rayleigh term's ``M0^-1`` (a drawn planar3 whose links were lighter drove the
    estimate to -0.296 kg, the wrist's singular point -0.298, and the arm fell). The floor keeps
    ``PAYLOAD_INERTIA_SHARE`` of it, at the worst of ``PAYLOAD_FLOOR_POSTURES`` postures."""
    import numpy as np
    import scipy.linalg
    from scipy.stats import qmc

    from seadesign.design.arm.jets import mass_matrix

    arm = nominal_arm(spec)
    n = len(spec.joints)
    q, w = ca.SX.sym("q", n), ca.SX.sym("w")
    M = ca.Function("M", [q, w], [mass_matrix(arm, q, w)])
    postures = qmc.Sobol(n, seed=PAYLOAD_FLOOR_SEED).random(PAYLOAD_FLOOR_POSTURES)
    worst = 0.0
    for qi in np.vstack([np.zeros(n), (2.0 * postures - 1.0) * math.pi]):
        M0 = np.array(M(qi, 0.0))
        D = np.array(M(qi, 1.0)) - M0
        worst = max(worst, float(scipy.linalg.eigh(D, M0, eigvals_only=True).max()))
    return -PAYLOAD_INERTIA_SHARE / worst if worst > 0.0 else -math.inf


#: ``floors`` by the spec's SHA-256 (its eigenproblems once per spec and process).
_FLOORS: dict[str, tuple[float, float]] = {}


def floors(spec: Spec) -> tuple[float, float]:
    """``(phi_floor, payload_mass_floor)`` of the spec."""
    key = spec.sha256
    if key not in _FLOORS:
        _FLOORS[key] = (phi_floor(spec), payload_mass_floor(spec))
    return _FLOORS[key]


def payload_estimate(
    model: ca.Function,
    s: ca.SX,
    sl: dict[str, slice],
    q: ca.SX,
    m: ca.SX,
    residual_terms: tuple[ca.SX, ca.SX, ca.SX],
    g: Any,
    T: float,
    floors: tuple[float, float],
) -> tuple[ca.SX, ca.SX]:
    """``(m+, rho_f+)``: ``rho = tau_s - (tau_d - g0(q_d) + g0(q))`` (``residual_terms`` are
    ``tau_s, tau_d, g0(q_d)``), ``rho_f+ = a rho_f + (1 - a) rho``, ``a = exp(-w_f T)``, and
    ``m+ = max(m + T gamma phi^T rho_f+ / max(phi^T phi, phi_floor^2), m_floor)``, ``phi =
    dg0/dm (q)``; ``floors = (phi_floor, m_floor)`` (``payload_mass_floor``).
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
    phi_floor, m_floor = floors
    scale = ca.fmax(ca.dot(phi, phi), phi_floor**2)
    m_next = m + T * g.payload_gain * ca.dot(phi, rf_next) / scale
    if math.isfinite(m_floor):
        m_next = ca.fmax(m_next, m_floor)
    return m_next, rf_next
