"""Exact discretisation with a first-order hold: a continuous system whose input is linear
between samples (a measured state) and held (the torque the drive applies), with the
structure of its matrices kept exactly so that the generated code can exploit it (Franklin,
Powell & Workman, *Digital Control of Dynamic Systems*, sec. 6.3.2: the FOH equivalent). The
observers of the proposed law (``controller``), of the arm-level law and of the DOb baseline
are discretised by it."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

Array = NDArray[np.float64]


def structural_reach(M: Array) -> NDArray[np.bool_]:
    """Pattern of ``exp(M t)``: ``[i, j]`` is True iff state ``i`` is reachable from ``j`` in the
    graph of ``M`` (``M[i, j] != 0`` an edge ``j -> i``), itself included - the transitive
    closure of ``I + (M != 0)``, by repeated boolean squaring."""
    R: NDArray[np.bool_] = (M != 0.0) | np.eye(M.shape[0], dtype=bool)
    while True:
        R2: NDArray[np.bool_] = (R.astype(np.int64) @ R.astype(np.int64)) > 0
        if np.array_equal(R2, R):
            return R
        R = R2


def foh_discretise(A: Array, B: Array, T: float, Bz: Array | None = None) -> tuple[Array, ...]:
    """Exact discretisation of ``z' = A z + B w + Bz v``, w linear between samples, v held.

    Returns ``(Phi, G0, G1, Gv)`` with ``z_k = Phi z_{k-1} + G0 w_{k-1} + G1 w_k + Gv v_{k-1}``,
    from the exponential of the augmented generator ``[[A, B, 0, Bz], [0, 0, I/T, 0], 0, 0]``.

    Structure is kept exactly, so that the generated code can exploit it:

    - a column of ``B`` that is the exact negation of an earlier one (the spring deflection
      ``qJ - qm`` drives the observer) gives exactly negated columns of ``G0`` and ``G1``: only
      the distinct columns are discretised and the rest are copied with their sign;
    - entries of ``exp(M T)`` that vanish for every value of the non-zero entries of ``M`` (no
      path between the two states in its graph, ``structural_reach``) are exactly zero; expm
      leaves rounding residue there (1e-17 relative), which would cost a multiply-add each and
      couple channels that are decoupled (the observer's matched and mismatched channels).
    """
    sign, source = np.ones(B.shape[1]), np.arange(B.shape[1])
    for c in range(B.shape[1]):
        for e in range(c):
            if source[e] == e and B[:, c].any() and np.array_equal(B[:, c], -B[:, e]):
                sign[c], source[c] = -1.0, e
                break
    keep = np.flatnonzero(source == np.arange(B.shape[1]))
    Bk = B[:, keep]
    n, m = A.shape[0], Bk.shape[1]
    p = 0 if Bz is None else Bz.shape[1]
    size = n + 2 * m + p
    M = np.zeros((size, size))
    M[:n, :n] = A
    M[:n, n : n + m] = Bk
    M[n : n + m, n + m : n + 2 * m] = np.eye(m)
    if Bz is not None:
        M[:n, n + 2 * m :] = Bz
    E = np.where(structural_reach(M), scipy.linalg.expm(M * T), 0.0)
    Phi = E[:n, :n]
    Ga = E[:n, n : n + m]
    Gb = E[:n, n + m : n + 2 * m] / T  # integral of the ramp part, per unit of (w1 - w0)
    Gv = E[:n, n + 2 * m :]
    col = np.searchsorted(keep, source)  # column of the reduced problem for each input
    return Phi, (Ga - Gb)[:, col] * sign, Gb[:, col] * sign, Gv
