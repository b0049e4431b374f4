"""The independent re-check of a synthesis certificate, with numpy alone (no solver).

``recheck`` rebuilds the pole-region and invariant-ellipsoid LMIs of ``synthesis.py`` from a
gain K, an ellipsoid X and the S-procedure multipliers mu and computes their eigenvalues, so that
nothing the solver reported is trusted; ``region_lmis`` builds the region LMIs for both (numpy
arrays here, cvxpy expressions in the synthesis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from seadesign.spec.spec import DesignRegion

Array = NDArray[np.float64]

#: A re-checked LMI passes when its largest eigenvalue is below -RECHECK_TOL * ||X'|| in the
#: re-check's coordinates (X' has a unit diagonal): negative by far more than the round-off of
#: forming the blocks in float64 (~1e-15 relative), so a pass cannot be an artefact of rounding.
RECHECK_TOL = 1e-9
#: Closed-loop poles computed in original and scaled coordinates must agree to this, relative
#: to the disk radius (a companion matrix's eigenvalues can lose digits in raw coordinates).
POLE_AGREEMENT_TOL = 1e-6
#: Tolerance on the closed-loop eigenvalue checks, relative to the largest allowed frequency
#: (eigenvalues of a 4x4 companion matrix in scaled coordinates are accurate to ~1e-13).
EIG_TOL = 1e-9


@dataclass(frozen=True)
class Certificate:
    """Residuals of the independent re-check; every ``*_max_eig`` must be < 0."""

    P_min_eig: float  # scaled P~ = X~^-1; > 0
    Q_min_eig: float  # scaled Q~ of Eq. (18); > 0
    decay_max_eig: float
    disk_max_eig: float
    sector_max_eig: float
    ellipsoid_max_eig: float
    pole_decay_margin: float  # min(-Re s) - alpha, rad/s; >= 0
    pole_frequency_margin: float  # r - max |s|, rad/s; >= 0
    pole_damping_margin: float  # min damping - zeta_min; >= 0
    poles_agree: float  # max |eig(original) - eig(scaled)| / r
    threshold: float  # an LMI passes when its max eigenvalue is below -threshold
    passed: bool
    failures: tuple[str, ...] = ()


def region_lmis(W: Any, X: Any, alpha: float, theta: float, bmat: Any) -> dict[str, Any]:
    """The three region LMIs (time scaled so that the disk has radius 1) for ``W = Acl X``.

    Works on numpy arrays (``bmat = np.block``) and cvxpy expressions (``bmat = cp.bmat``).
    """
    s, c = math.sin(theta), math.cos(theta)
    Wt = W.T
    return {
        "decay": W + Wt + 2.0 * alpha * X,
        "disk": bmat([[-X, W], [Wt, -X]]),
        "sector": bmat([[s * (W + Wt), c * (W - Wt)], [c * (Wt - W), s * (W + Wt)]]),
    }


def _max_eig(M: Array) -> float:
    return float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T))))


class Recheck(NamedTuple):
    """What ``recheck`` returns: the certificate, P and Q (original coordinates) and the
    closed-loop poles."""

    certificate: Certificate
    P: Array
    Q: Array
    poles: tuple[complex, ...]


def _ellipsoid_max_eig(Ws: Array, Xn: Array, D: Array, s: Array, mu: Array, w: float) -> float:
    """Largest eigenvalue of the invariant-ellipsoid LMI ``[[W + W^T + a X, D], [D^T, -diag(mu)]]``
    in the re-check's coordinates (a negative multiplier counts as its own violation; no
    disturbance: -inf, nothing to bound)."""
    if float(np.linalg.norm(D)) > 0:
        Ds = D / s[:, None] / w
        block = np.block([[Ws + Ws.T + float(np.sum(mu)) / w * Xn, Ds], [Ds.T, -np.diag(mu / w)]])
        ellipsoid = _max_eig(block)
        if np.any(mu < 0):
            ellipsoid = max(ellipsoid, float(-np.min(mu)))
    else:
        ellipsoid = -math.inf
    return ellipsoid


def _failures(c: Certificate, P: Array, tol: float) -> tuple[str, ...]:
    """The checks the residuals of ``c`` fail (its ``passed`` and ``failures`` are not read):
    LMIs below ``-threshold``, P and Q positive definite, the poles inside the region to ``tol``
    (rad/s) and agreeing between coordinates, P Cholesky-factorisable."""
    threshold = c.threshold
    failures = []
    for name, v in (
        ("decay LMI", c.decay_max_eig),
        ("disk LMI", c.disk_max_eig),
        ("sector LMI", c.sector_max_eig),
        ("invariant-ellipsoid LMI", c.ellipsoid_max_eig),
    ):
        if not v < -threshold:
            failures.append(f"{name}: max eigenvalue {v:.3g} not below {-threshold:.3g}")
    if not c.P_min_eig > 0:
        failures.append(f"P not positive definite (min eigenvalue {c.P_min_eig:.3g})")
    if not c.Q_min_eig > 0:
        failures.append(f"Q of Eq. (18) not positive definite (min eigenvalue {c.Q_min_eig:.3g})")
    if c.pole_decay_margin < -tol:
        failures.append(
            f"a closed-loop pole is slower than the decay rate by {-c.pole_decay_margin:.3g}"
        )
    if c.pole_frequency_margin < -tol:
        failures.append(
            f"a closed-loop pole is faster than allowed by {-c.pole_frequency_margin:.3g} rad/s"
        )
    if c.pole_damping_margin < -EIG_TOL:
        failures.append(f"a closed-loop pole is under-damped by {-c.pole_damping_margin:.3g}")
    if c.poles_agree > POLE_AGREEMENT_TOL:
        failures.append(f"closed-loop poles disagree between coordinates by {c.poles_agree:.3g}")
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        failures.append("P fails a Cholesky factorisation in original coordinates")
    return tuple(failures)


def recheck(
    Lambda: Array, beta: Array, K: Array, X: Array, D: Array, mu: Array, region: DesignRegion
) -> Recheck:
    """Re-check every certificate of a gain K, ellipsoid X and multipliers mu with numpy alone.

    All quantities are physical: ``D`` the disturbance map, ``mu`` the S-procedure multipliers
    (1/s, their sum is ``a``). Nothing the solver reported is trusted: the LMIs are rebuilt from
    K, X and mu and their eigenvalues computed, in coordinates of X's own Jacobi scaling
    (``xi = diag(sqrt(X_ii)) xi'``, time scaled by the disk radius): a congruence and a time
    scaling, which preserve definiteness. Returns the certificate, P and Q (original coordinates)
    and the closed-loop poles.
    """
    w = region.max_natural_frequency
    Acl = Lambda - np.outer(beta, K)
    s = np.sqrt(np.maximum(np.diag(X), 1e-300))
    Xn = X / s[:, None] / s[None, :]
    As = (Acl * s[None, :] / s[:, None]) / w
    Ws = As @ Xn
    lmis = region_lmis(Ws, Xn, region.decay_rate / w, math.acos(region.min_damping), np.block)
    decay, disk, sector = (_max_eig(lmis[k]) for k in ("decay", "disk", "sector"))
    ellipsoid = _ellipsoid_max_eig(Ws, Xn, D, s, mu, w)
    Ps = np.linalg.inv(Xn)
    Qs = -(As.T @ Ps + Ps @ As)
    P_min = float(np.min(np.linalg.eigvalsh(0.5 * (Ps + Ps.T))))
    Q_min = float(np.min(np.linalg.eigvalsh(0.5 * (Qs + Qs.T))))
    # Original coordinates: P = X^-1 and Q from Eq. (18).
    P = np.linalg.inv(X)
    P = 0.5 * (P + P.T)
    Q = -(Acl.T @ P + P @ Acl)
    Q = 0.5 * (Q + Q.T)
    poles_s = np.linalg.eigvals(As) * w
    poles_o = np.linalg.eigvals(Acl)
    agree = float(np.max(np.abs(np.sort_complex(poles_s) - np.sort_complex(poles_o))) / w)
    damping = -poles_s.real / np.abs(poles_s)
    measured = Certificate(
        P_min_eig=P_min,
        Q_min_eig=Q_min,
        decay_max_eig=decay,
        disk_max_eig=disk,
        sector_max_eig=sector,
        ellipsoid_max_eig=ellipsoid,
        pole_decay_margin=float(np.min(-poles_s.real) - region.decay_rate),
        pole_frequency_margin=float(w - np.max(np.abs(poles_s))),
        pole_damping_margin=float(np.min(damping) - region.min_damping),
        poles_agree=agree,
        threshold=RECHECK_TOL * float(np.linalg.norm(Xn, 2)),
        passed=False,  # until judged, from these residuals:
    )
    failures = _failures(measured, P, EIG_TOL * w)
    cert = replace(measured, passed=not failures, failures=failures)
    poles = tuple(complex(p) for p in sorted(poles_s, key=lambda z: (z.real, z.imag)))
    return Recheck(cert, P, Q, poles)
