"""The second-order disturbance observer (DOb) of Eqs. (9)-(12), per estimated row of Eq. (7).

For a row ``x_i' = f_i(x, u) - d`` of Eq. (7) (``f_i = (A x + b u)_i``, ``d`` the disturbance in
acceleration units, ``tau / J_n`` or ``tau / m_n``), the auxiliary variables of Eq. (9) are
``z1 = d + L1 x_i``, ``z2 = d' + L2 x_i``, ``z3 = d'' + L3 x_i``. Differentiating gives

    z' = Ao z + Bf f_i + Bv x_i + e3 d''',
    Ao = [[-L1, 1, 0], [-L2, 0, 1], [-L3, 0, 0]],
    Bf = [L1, L2, L3],   Bv = [L1^2 - L2, L1 L2 - L3, L1 L3]                        (11)

and the observer integrates the same equation without ``d'''``; the estimates are
``[d^, d^', d^''] = z^ - [L1, L2, L3] x_i`` (10). The estimation error ``z - z^`` obeys Eq. (12),
whose characteristic polynomial is ``s^3 + L1 s^2 + L2 s + L3``: the gains are the coefficients of
the polynomial with the chosen poles (binomial ``(s + g)^3`` gives ``L = [3g, 3g^2, g^3]``).

Only rows 2 (matched, motor side) and 4 (mismatched, link side) carry disturbances: rows 1 and 3
of ``tau_dis`` are structurally zero, so two such observers, with the same gains, are run.

Error bounds: the errors of ``d, d', d''`` are ``d'''`` filtered by ``N_j(s) / p(s)`` with
``N_0 = 1``, ``N_1 = s + L1``, ``N_2 = s^2 + L1 s + L2``. Their peak is bounded by the L1 norm of
the impulse response times ``sup |d'''|``. With only real poles every impulse response is
non-negative (each is a sum of convolutions of decaying exponentials), so the L1 norm is the DC
gain: ``1 / L3``, ``L1 / L3``, ``L2 / L3`` (binomial: ``1/g^3``, ``3/g^2``, ``3/g``). With complex
poles the L1 norm is integrated numerically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Real parts of poles closer than this (relative to |pole|) to the imaginary axis are complex
#: enough to need the numerical L1 norm; below it a pole counts as real.
REAL_POLE_TOL = 1e-12
#: Samples per time constant of the fastest pole and decay factor of the slowest one used when
#: integrating |h(t)| numerically (complex poles only); measured error of the trapezoid rule
#: ~2e-7 relative (underestimate), so the result is inflated by L1_SAFETY to stay an upper bound.
L1_SAMPLES_PER_TAU = 400
L1_HORIZON_TAUS = 40.0
L1_SAFETY = 1e-5
#: Most samples the integration may take (the spec refuses observer damping below 0.1, which
#: keeps the count near 1e4; this guards the function on its own).
L1_MAX_SAMPLES = 2_000_000


@dataclass(frozen=True)
class ObserverDesign:
    """Gains, continuous matrices and error bounds of the second-order DOb of one joint."""

    poles: tuple[complex, complex, complex]
    L: Array  # [L1, L2, L3]
    Ao: Array  # 3x3, Eq. (11)
    Bf: Array  # 3, multiplies f_i = (A x + b u)_i
    Bv: Array  # 3, multiplies the measured velocity x_i
    error_gains: Array  # [||h0||_1, ||h1||_1, ||h2||_1]: error of d, d', d'' per unit sup|d'''|
    bounds_exact: bool  # True when the gains are exact DC gains (only real poles)

    def error_bounds(self, d3: float) -> Array:
        """Peak bounds of the errors of (d^, d^', d^'') given sup |d'''| <= d3 (same units)."""
        return np.asarray(self.error_gains * d3, dtype=np.float64)


def gains_from_poles(poles: tuple[complex, ...]) -> Array:
    """``[L1, L2, L3]``: coefficients of ``prod (s - p_i) = s^3 + L1 s^2 + L2 s + L3``."""
    coeffs = np.poly(np.asarray(poles, dtype=complex))
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ValueError("observer poles must be real or come in conjugate pairs")
    return np.asarray(coeffs.real[1:], dtype=np.float64)


def binomial_gains(bandwidth: float) -> Array:
    """``[3g, 3g^2, g^3]`` for the error polynomial ``(s + g)^3``."""
    g = bandwidth
    return np.array([3.0 * g, 3.0 * g**2, g**3])


def _l1_norms(Ao: Array, poles: tuple[complex, ...]) -> Array:
    """L1 norms of the impulse responses from d''' to the three errors, integrated numerically."""
    fastest = max(abs(p) for p in poles)
    slowest = min(-p.real for p in poles)
    dt = 1.0 / (fastest * L1_SAMPLES_PER_TAU)
    n = int(np.ceil(L1_HORIZON_TAUS / slowest / dt)) + 1
    if n > L1_MAX_SAMPLES:
        raise ValueError(
            f"observer poles too lightly damped to bound the estimation error ({n} samples)"
        )
    step = scipy.linalg.expm(Ao * dt)
    x = np.array([0.0, 0.0, 1.0])  # impulse enters the third error state, Eq. (12)
    # Error of d^ is e1; of d^' is e2 = (s + L1) e1; of d^'' is e3 (state-space form of Eq. 12).
    h = np.empty((n, 3))
    for i in range(n):
        h[i] = x
        x = step @ x
    a = np.abs(h)
    integral = dt * (a.sum(axis=0) - 0.5 * (a[0] + a[-1]))
    return np.asarray(integral * (1.0 + L1_SAFETY), dtype=np.float64)


def design_observer(poles: tuple[complex, complex, complex]) -> ObserverDesign:
    """Observer gains and matrices for the given error-polynomial poles (all Re < 0)."""
    if any(p.real >= 0 for p in poles):
        raise ValueError("observer poles must have negative real parts")
    L = gains_from_poles(poles)
    L1, L2, L3 = L
    Ao = np.array([[-L1, 1.0, 0.0], [-L2, 0.0, 1.0], [-L3, 0.0, 0.0]])
    Bf = L.copy()
    Bv = np.array([L1**2 - L2, L1 * L2 - L3, L1 * L3])
    real = all(abs(p.imag) <= REAL_POLE_TOL * abs(p) for p in poles)
    error_gains = np.array([1.0 / L3, L1 / L3, L2 / L3]) if real else _l1_norms(Ao, poles)
    return ObserverDesign(
        poles=poles, L=L, Ao=Ao, Bf=Bf, Bv=Bv, error_gains=error_gains, bounds_exact=real
    )


@dataclass(frozen=True)
class StackedObserver:
    """Both channels (matched: row 2 of Eq. 7, mismatched: row 4) as one 6-state system.

    ``z' = Az z + Bzx x + Bzu u`` and ``dhat = z - Lx x`` with ``z = [z_m(3), z_mm(3)]`` and
    ``dhat = [d_m, d_m', d_m'', d_mm, d_mm', d_mm'']`` (acceleration units).
    """

    Az: Array
    Bzx: Array
    Bzu: Array
    Lx: Array


#: Rows of Eq. (7) that carry a disturbance: motor velocity (matched), link velocity (mismatched).
DISTURBED_ROWS = (1, 3)


def stacked(design: ObserverDesign, A: Array, b: Array) -> StackedObserver:
    """Continuous observer matrices for the plant (A, b) of Eq. (7), both channels."""
    Az = np.zeros((6, 6))
    Bzx = np.zeros((6, 4))
    Bzu = np.zeros(6)
    Lx = np.zeros((6, 4))
    for c, row in enumerate(DISTURBED_ROWS):
        sl = slice(3 * c, 3 * c + 3)
        Az[sl, sl] = design.Ao
        Bzx[sl] = np.outer(design.Bf, A[row]) + np.outer(design.Bv, np.eye(4)[row])
        Bzu[sl] = design.Bf * b[row]
        Lx[sl] = np.outer(design.L, np.eye(4)[row])
    return StackedObserver(Az=Az, Bzx=Bzx, Bzu=Bzu, Lx=Lx)
