"""The torque the angle measurements' errors alone command through the arm-level law, on the
coupled sampled loop (``loop.coupled_loop``): the arm's counterpart of the joint's
``design.loop_performance.torque_noise``.

With white errors ``n_k`` of covariance ``S`` (``loop_performance.measurement_variance``: the
encoder quantum ``q^2 / 12`` plus the stated angle noise, per joint motor and link) and the loop
``z_{k+1} = A z_k + Bn n_k``, ``u_k = U z_k + Un n_k``, the stationary torque covariance is

    E[u u^T] = Un S Un^T + U P U^T,      P = sum_{k >= 0} A^k Bn S Bn^T (A^k)^T,

summed by doubling (Smith's method: ``P_{j+1} = P_j + A_j P_j A_j^T``, ``A_{j+1} = A_j^2``,
2^j terms after j steps) rather than by a discrete Lyapunov solve: every term is positive
semi-definite, so the sum stays so however the loop's states are scaled (a Lyapunov solve
returned a negative variance on a badly scaled single-joint loop: ``torque_noise``'s note).
An unstable loop's noise torque is infinite.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.loop import CoupledLoop
from seadesign.design.loop_performance import measurement_variance
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: Doubling steps at most (2^60 samples: any loop with a spectral radius below 1 - 1e-15) and
#: the relative size of the last added term at which the sum is complete.
DOUBLING_STEPS = 60
DOUBLING_RTOL = 1e-14


def error_covariance(spec: Spec) -> Array:
    """``S``: the errors' variances, joint-major ``[motor_i, link_i]`` (rad^2)."""
    return np.concatenate([measurement_variance(j.implementation) for j in spec.joints])


def torque_noise(loop: CoupledLoop, covariance: Array) -> Array:
    """Each joint's rms noise torque (N m) of the module docstring; inf for every joint when
    the loop is not stable."""
    A = loop.A
    n = loop.torque.stop - loop.torque.start
    if A.size and float(np.abs(np.linalg.eigvals(A)).max()) >= 1.0:
        return np.full(n, math.inf)
    Q = (loop.noise * covariance[None, :]) @ loop.noise.T
    P, Ak = Q.copy(), A.copy()
    for _ in range(DOUBLING_STEPS):
        term = Ak @ P @ Ak.T
        P = P + term
        Ak = Ak @ Ak
        if np.abs(term).max() <= DOUBLING_RTOL * max(np.abs(P).max(), 1e-300):
            break
    U, Un = A[loop.torque], loop.noise[loop.torque]
    var = np.einsum("ij,jk,ik->i", Un, np.diag(covariance), Un) + np.einsum("ij,jk,ik->i", U, P, U)
    return np.asarray(np.sqrt(np.maximum(var, 0.0)), dtype=np.float64)
