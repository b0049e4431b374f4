"""Torque limits in the certificate: where the feedback torque ``K e`` stays within the limit.

In the error coordinates of Eq. (18), ``e' = (Lambda - beta K) e + M G`` with the feedback
torque ``u_fb = K e`` (``beta = e4``: the law adds ``K (xi_ref - T x)`` to the feedforward
terms). Two sets matter (Boyd, El Ghaoui, Feron & Balakrishnan, *Linear Matrix Inequalities in
System and Control Theory*, SIAM 1994, sec. 7.2.3, the input bound ``[[X, Y^T], [Y, u^2]] >= 0``
with ``Y = K X``):

* the invariant ellipsoid of the ultimate bound, ``{e : e^T X^-1 e <= 1}``: inside it the
  feedback torque is at most ``sqrt(K X K^T)`` (``Synthesis.feedback_bound``). The torque
  limit is *covered* by the certificate when that is at most the limit: once the error is in
  the ellipsoid, the drive never has to saturate to keep it there;
* the largest level set of the Lyapunov function of Eq. (18) on which ``|K e|`` stays below
  the limit, ``{e : e^T P e <= c}`` with ``c = u_max^2 / (K P^-1 K^T)``. Level sets of ``P``
  are invariant for the nominal error dynamics without disturbance (``V' = -e^T Q e < 0``), so
  an initial tracking error inside it is absorbed without saturating. Along one coordinate the
  largest such error is ``sqrt(c / P_ii)``: for ``e = xi_ref - T x`` the first two Brunovsky
  coordinates are the flat output and its rate, ``(J_n m_n / k_n)`` times the link angle
  (position joints) and its velocity, so the largest initial link-angle error (velocities
  matched) is ``sqrt(c / P_11) / (J_n m_n / k_n)`` and the largest initial velocity error
  (angles matched) ``sqrt(c / P_22) / (J_n m_n / k_n)``.

The feedforward part of the torque (reference acceleration, disturbance compensation) comes on
top: the figures are for the feedback share alone, and say so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TorqueLimitCertificate:
    torque_limit: float  # N m (inf: none)
    invariant_set_torque: float  # sup |K e| on the ultimate-bound ellipsoid, N m
    level: float  # c of the largest level set of P within the limit (inf without a limit)
    max_angle_error: float  # rad: initial link-angle error, velocities matched
    max_velocity_error: float  # rad/s: initial link-velocity error, angles matched
    max_output_error: float  # output units (rad or N m), least-energy direction

    @property
    def covers(self) -> bool:
        """The ultimate-bound ellipsoid lies where the feedback torque is within the limit."""
        return self.invariant_set_torque <= self.torque_limit


def torque_limit_certificate(
    K: Array, P: Array, X: Array, flat_gain: float, output: Array, torque_limit: float
) -> TorqueLimitCertificate:
    """The figures of the module docstring for one joint (``flat_gain = J_n m_n / k_n``,
    ``output`` the row of the controlled output's error, as for the ultimate bound). The
    output error is the largest ``|c e0|`` absorbed when ``e0`` points where the Lyapunov
    function is least for it (``e0 ~ P^-1 c^T``): ``sqrt(level * c P^-1 c^T)``."""
    K = np.asarray(K, dtype=np.float64)
    fb = math.sqrt(max(float(K @ X @ K), 0.0))
    if not math.isfinite(torque_limit):
        return TorqueLimitCertificate(torque_limit, fb, math.inf, math.inf, math.inf, math.inf)
    w = np.linalg.solve(P, K)  # P^-1 K^T
    c = torque_limit**2 / float(K @ w)
    out = np.asarray(output, dtype=np.float64)
    return TorqueLimitCertificate(
        torque_limit=torque_limit,
        invariant_set_torque=fb,
        level=c,
        max_angle_error=math.sqrt(c / P[0, 0]) / abs(flat_gain),
        max_velocity_error=math.sqrt(c / P[1, 1]) / abs(flat_gain),
        max_output_error=math.sqrt(c * float(out @ np.linalg.solve(P, out))),
    )


def worst_direction(K: Array, P: Array, level: float) -> Array:
    """The error on the level set ``e^T P e = level`` with the largest feedback torque
    (``e = sqrt(level / (K P^-1 K^T)) P^-1 K^T``), where ``|K e|`` equals the limit."""
    w = np.linalg.solve(P, np.asarray(K, dtype=np.float64))
    return np.asarray(math.sqrt(level / float(K @ w)) * w, dtype=np.float64)
