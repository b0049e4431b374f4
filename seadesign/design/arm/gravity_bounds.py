"""Bounds on gravity's stiffness ``G(q) = dg/dq`` of a chain of revolute joints, at polynomial
cost in the number of joints ``n``: what the energy certificate (``energy.py``) proves
``K_s + G(q) > 0`` with, over a box of postures and masses.

**Kinematics.** Joint j's axis is the world line through ``o_j(q)`` along the unit ``w_j(q)``;
both depend on ``q_0 .. q_{j-1}`` only (the links before the joint place it). A point ``p``
fixed on link i >= j moves with ``q_j`` as ``dp/dq_j = w_j x (p - o_j)``; a point on a link
before j does not move. Hence, for ``i <= j <= k`` (derivatives commute, so sort the indices
first) and a point mass b on link ``i_b >= k``,

    d^2 p_b / dq_i dq_j = w_i x (w_j x (p_b - o_j)),
    d^3 p_b / dq_i dq_j dq_k = w_i x (w_j x (w_k x (p_b - o_k))),

(differentiate ``w_i x (p_b - o_i)`` by ``q_j``: ``w_i``, ``o_i`` do not depend on it; then
``w_i x (w_j x (p_b - o_j))`` by ``q_k``), and both are zero if ``i_b < k``. With ``e`` the
unit vector up (against gravity), ``e . (w_i x Y) = Y . (e x w_i)``, ``|e x w_i| <= 1`` and
``|w_j x r| = r_perp`` (the distance of ``p_b`` from axis j), so

    |e . d^2 p_b / dq_i dq_j| <= t_min(i,j) d_b(max(i, j)),
    |e . d^3 p_b / dq_i dq_j dq_k| <= t_min(i,j,k) d_b(max(i, j, k)),

``t_0 = |e x w_0|`` (the first axis is fixed with the base: 0 for a vertical one, whose
rotation moves no mass up or down), ``t_i = 1`` for ``i > 0``, and ``d_b(j)`` any bound on the
distance of ``p_b`` from axis j: in joint j's frame ``p_b - o_j = s_j + v`` with ``s_j`` the
constant segment to the next joint and ``|v| <= sum_{j<k<i_b} |s_k| + |u_b|`` (rotations keep
lengths; ``u_b`` the mass's point in its link's frame), so with ``P_j = I - a_j a_j^T``

    d_b(j) = |P_j u_b|                                   (j = i_b),
    d_b(j) = |P_j s_j| + sum_{j<k<i_b} |s_k| + |u_b|     (j < i_b),     0 (j > i_b)

(``energy.point_masses``; for the planar chain ``|P_j s_j| = l_j`` and ``d_b(j)`` is the chain
length from joint j to the mass). ``G = g sum_b m_b d^2 (e . p_b) / dq^2`` with ``m_b >= 0``,
so for every posture and every mass up to ``m_b^max``, elementwise,

    |G_ij(q)| <= A_ij = g t_min(i,j) sum_b m_b^max d_b(max(i, j)),
    |dG_ij/dq_k(q)| <= (B_k)_ij = g t_min(i,j,k) sum_b m_b^max d_b(max(i, j, k)).

**Nonnegative majorants.** If ``|X| <= Y`` elementwise and ``Y`` is symmetric, ``||X||_2 <=
rho(Y)``: ``u^T X v <= |u|^T Y |v| <= ||Y||_2`` for unit ``u, v``, and a symmetric matrix's
2-norm is its spectral radius (Horn and Johnson, Matrix Analysis, 2nd ed., 2013, 8.1.18).

**The global bound** (``global_bound``). With ``D = K_s^{-1/2}``, ``K_s + G = D^-1 (I + D G D)
D^-1`` and ``|D G D| <= D A D``, so ``I + D G D >= (1 - rho(D A D)) I`` and

    K_s + G(q) >= (1 - rho(D A D)) K_s > 0   at every q   if rho(D A D) < 1,

``lambda_min(K_s + G) >= (1 - rho) min K_s`` (and also ``>= min K_s - rho(A)``, Weyl).
Cost: ``O(n^2 masses + n^3)``, two symmetric eigenproblems.

**A cell** (``evaluate``) of postures ``|q_k - c_k| <= h_k`` and masses ``|m_b - c_b| <=
Delta_b``: ``G(q, m) - G(c, c_m) = [G(q, m) - G(c, m)] + sum_b (m_b - c_b) G_b(c)`` (``G`` is
linear in the masses, ``G_b`` per unit mass b), the first term ``int_0^1 sum_k (q_k - c_k)
dG/dq_k dt``, so elementwise ``|G(q, m) - G(c, c_m)| <= H = sum_k h_k B_k + sum_b Delta_b
|G_b(c)|`` and

    lambda_min(K_s + G(q, m)) >= lambda_min(K_s + G(c, c_m)) - rho(H),
    lambda_min(I + D G(q, m) D) >= lambda_min(I + D G(c, c_m) D) - rho(D H D) =: s,

the second giving ``lambda_min(K_s + G) >= s min K_s`` (``s >= 0``) or ``s max K_s``: the
cell's lower bound is the larger of the two. A cell is certified when it is positive. Cost per
cell: ``masses`` evaluations of ``G_b`` and five n x n eigenproblems.

**Branch and bound** (``branch_and_bound``) over the box of postures times the box of masses:
a cell that is not certified is halved along the dimension with the largest share of ``H``
(``h_k rho(D B_k D)`` for a posture, ``Delta_b`` times the largest row sum of ``D |G_b(c)| D``
for a mass), lowest lower bound first, until every cell is certified (the certificate holds),
a centre's ``K_s + G`` is not positive definite (a counterexample: at the cell's centre masses
or at the vertex of its masses that the least eigenvector points to, ``m_b`` low where
``u^T G_b u > 0``; both in the declared ranges) or ``ENERGY_MAX_CELLS`` cells were evaluated
(undecided: reported as not certified). The lower bound of the whole box is the least over
the leaves (every cell, evaluated or waiting with its parent's bound, is covered by one).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Cells the branch and bound evaluates at most per box (each: one ``G`` per unit mass and
#: five n x n eigenproblems; ~0.1-0.5 ms on this machine for n <= 7).
ENERGY_MAX_CELLS = 20000

#: Cells evaluated per batch (memory: n^2 masses doubles each).
BATCH = 512

#: ``G`` per unit point mass at postures ``(P, n)``: ``(P, masses, n, n)``.
Basis = Callable[[Array], Array]


def majorants(reach: Array, m_max: Array, gravity: float, tilt: float) -> tuple[Array, Array]:
    """``(A, B)``: ``A_ij = g t_min(i,j) sum_b m_b d_b(max(i, j))`` and ``B[k]_ij = g
    t_min(i,j,k) sum_b m_b d_b(max(i, j, k))`` of the module docstring; ``reach`` (masses, n)
    holds ``d_b(j)``, ``tilt`` is ``t_0``."""
    n = reach.shape[1]
    W = abs(gravity) * (m_max @ reach)  # W_j = g sum_b m_b d_b(j)
    t = np.ones(n)
    t[0] = tilt
    i = np.arange(n)
    hi2, lo2 = np.maximum.outer(i, i), np.minimum.outer(i, i)
    A = W[hi2] * t[lo2]
    hi3 = np.maximum(hi2[None, :, :], i[:, None, None])
    lo3 = np.minimum(lo2[None, :, :], i[:, None, None])
    return A, W[hi3] * t[lo3]


def spectral_radius(Y: Array) -> float:
    """``rho`` of a symmetric nonnegative matrix: its largest eigenvalue."""
    return float(np.linalg.eigvalsh(Y)[-1])


@dataclass(frozen=True)
class GlobalBound:
    """``rho(A)``, ``rho(D A D)`` and the lower bound of ``lambda_min(K_s + G)`` they give
    (positive: the certificate holds at every posture and every mass)."""

    rho: float
    rho_scaled: float
    lower_bound: float


def global_bound(A: Array, Ks: Array) -> GlobalBound:
    """The global bound of the module docstring."""
    D = 1.0 / np.sqrt(Ks)
    rho, rho_s = spectral_radius(A), spectral_radius(D[:, None] * A * D[None, :])
    s = 1.0 - rho_s
    scaled = s * (Ks.min() if s >= 0.0 else Ks.max())
    return GlobalBound(rho, rho_s, float(max(scaled, Ks.min() - rho)))


@dataclass
class Cells:
    """A batch of cells (centres and half-widths of postures and masses) and, once evaluated,
    per cell: ``lam`` the least ``lambda_min(K_s + G)`` met (at the centre masses or the
    eigenvector's vertex; ``masses`` which), ``low`` the cell's lower bound, ``gmin`` the least
    eigenvalue of ``G`` at the centre and ``share`` the split heuristic per dimension."""

    cq: Array
    hq: Array
    cm: Array
    hm: Array
    lam: Array | None = None
    masses: Array | None = None
    low: Array | None = None
    gmin: Array | None = None
    share: Array | None = None


def evaluate(cells: Cells, basis: Basis, Ks: Array, B: Array, rhoB: Array) -> None:
    """Fill in ``cells``' evaluation (module docstring: a cell): five eigenproblems a cell;
    ``rhoB`` holds ``rho(D B_k D)`` per joint k."""
    D = 1.0 / np.sqrt(Ks)
    DD = D[:, None] * D[None, :]
    Gb = basis(cells.cq)  # (P, nb, n, n)
    G = np.einsum("pb,pbij->pij", cells.cm, Gb)
    lam, U = np.linalg.eigh(G + np.diag(Ks))
    mu = np.linalg.eigvalsh(np.eye(len(Ks)) + DD * G)[:, 0]
    u = U[:, :, 0]
    # The vertex the least eigenvector points to: u^T G_b u > 0 -> the mass at its low end.
    slope = np.einsum("pi,pbij,pj->pb", u, Gb, u)
    vertex = cells.cm - np.sign(slope) * cells.hm
    lam_v = np.linalg.eigvalsh(np.einsum("pb,pbij->pij", vertex, Gb) + np.diag(Ks))[:, 0]
    absG = np.abs(Gb)
    H = np.einsum("pk,kij->pij", cells.hq, B) + np.einsum("pb,pbij->pij", cells.hm, absG)
    loss = np.linalg.eigvalsh(H)[:, -1]
    s = mu - np.linalg.eigvalsh(DD * H)[:, -1]
    scaled = s * np.where(s >= 0.0, Ks.min(), Ks.max())
    mass_share = cells.hm * (DD * absG).sum(axis=3).max(axis=2)
    use_v = lam_v < lam[:, 0]
    cells.lam = np.where(use_v, lam_v, lam[:, 0])
    cells.masses = np.where(use_v[:, None], vertex, cells.cm)
    cells.low = np.maximum(lam[:, 0] - loss, scaled)
    cells.gmin = np.linalg.eigvalsh(G)[:, 0]
    cells.share = np.concatenate([cells.hq * rhoB[None, :], mass_share], axis=1)


@dataclass(frozen=True)
class Search:
    """The branch and bound's outcome: ``status`` "certified", "counterexample" or
    "undecided"; ``lower_bound`` over the box; the least ``lambda_min`` met (``margin``) with
    its posture and masses; cells evaluated and eigenproblems solved."""

    status: str
    lower_bound: float
    margin: float
    worst_posture: Array
    worst_masses: Array
    min_gravity_stiffness: float
    cells: int
    eigenproblems: int
    open_cells: int


def branch_and_bound(
    basis: Basis,
    Ks: Array,
    B: Array,
    box: list[tuple[float, float]],
    lo: Array,
    hi: Array,
    budget: int = ENERGY_MAX_CELLS,
) -> Search:
    """The branch and bound of the module docstring over postures ``box`` and masses
    ``[lo, hi]``."""
    edges = np.array(box, dtype=np.float64)
    root = (edges.mean(axis=1), 0.5 * (edges[:, 1] - edges[:, 0]), 0.5 * (lo + hi))
    heap: list[tuple[float, int, Array, Array, Array, Array]] = []
    count = itertools.count()
    heapq.heappush(heap, (-math.inf, next(count), *root, 0.5 * (hi - lo)))
    done, certified_low, open_low = 0, math.inf, math.inf
    margin, worst_q, worst_m, gmin = math.inf, root[0], root[2], math.inf
    status = "undecided"
    D = 1.0 / np.sqrt(Ks)
    rhoB = np.array([spectral_radius(D[:, None] * Bk * D[None, :]) for Bk in B])
    while heap and done < budget:
        batch = [heapq.heappop(heap) for _ in range(min(len(heap), BATCH, budget - done))]
        cells = Cells(*(np.array([c[k] for c in batch]) for k in range(2, 6)))
        evaluate(cells, basis, Ks, B, rhoB)
        assert cells.lam is not None and cells.low is not None and cells.masses is not None
        assert cells.gmin is not None and cells.share is not None
        done += len(batch)
        gmin = min(gmin, float(cells.gmin.min()))
        p = int(np.argmin(cells.lam))
        if cells.lam[p] < margin:
            margin, worst_q, worst_m = float(cells.lam[p]), cells.cq[p], cells.masses[p]
        ok = cells.low > 0.0
        if ok.any():
            certified_low = min(certified_low, float(cells.low[ok].min()))
        if margin <= 0.0:
            status = "counterexample"
            open_low = float(cells.low[~ok].min()) if (~ok).any() else math.inf
            break
        for c in np.flatnonzero(~ok):
            for child in _halves(cells, int(c)):
                heapq.heappush(heap, (float(cells.low[c]), next(count), *child))
    if not heap and status == "undecided":
        status = "certified"
    open_low = min([open_low] + [c[0] for c in heap])
    return Search(
        status=status,
        lower_bound=min(certified_low, open_low),
        margin=margin,
        worst_posture=worst_q,
        worst_masses=worst_m,
        min_gravity_stiffness=gmin,
        cells=done,
        eigenproblems=5 * done + len(B),
        open_cells=len(heap),
    )


def _halves(cells: Cells, c: int) -> list[tuple[Array, Array, Array, Array]]:
    """Cell ``c`` halved along the dimension with the largest share of its loss."""
    assert cells.share is not None
    n = cells.cq.shape[1]
    k = int(np.argmax(cells.share[c]))
    out = []
    for sign in (-1.0, 1.0):
        cq, hq, cm, hm = (x[c].copy() for x in (cells.cq, cells.hq, cells.cm, cells.hm))
        centre, half = (cq, hq) if k < n else (cm, hm)
        j = k if k < n else k - n
        half[j] *= 0.5
        centre[j] += sign * half[j]
        out.append((cq, hq, cm, hm))
    return out


#: The descent of ``descend``: steps, the first step (rad) and its shrink per step, and the
#: finite-difference step (rad; ``G`` is smooth, entries ~1e2 N m/rad: ~1e-8 relative error).
DESCENT_STEPS = 15
DESCENT_FIRST = 0.5
DESCENT_SHRINK = 0.7
DESCENT_DIFFERENCE = 1e-5


def descend(cells: Cells, basis: Basis, Ks: Array, starts: int) -> Cells:
    """From the ``starts`` evaluated cells of least ``lam``, a descent of ``lam`` (the least
    ``lambda_min`` at the centre masses or their eigenvector's vertex) over the posture:
    normalised finite-difference gradient steps that shrink, each kept only where it lowers
    ``lam``. Not part of any proof: it finds the least ``lambda_min`` met that the report
    shows beside the proven bound. Returns the final points, evaluated (``hq`` zero)."""
    assert cells.lam is not None
    n = cells.cq.shape[1]
    zero_B, zero_r = np.zeros((n, n, n)), np.zeros(n)
    pick = np.argsort(cells.lam)[:starts]
    at = Cells(cells.cq[pick], np.zeros((len(pick), n)), cells.cm[pick], cells.hm[pick])
    evaluate(at, basis, Ks, zero_B, zero_r)
    step = DESCENT_FIRST
    for _ in range(DESCENT_STEPS):
        assert at.lam is not None
        P = len(pick)
        shifted = at.cq[:, None, :] + DESCENT_DIFFERENCE * np.eye(n)[None, :, :]
        fd = Cells(
            shifted.reshape(P * n, n),
            np.zeros((P * n, n)),
            np.repeat(at.cm, n, axis=0),
            np.repeat(at.hm, n, axis=0),
        )
        evaluate(fd, basis, Ks, zero_B, zero_r)
        assert fd.lam is not None
        grad = (fd.lam.reshape(P, n) - at.lam[:, None]) / DESCENT_DIFFERENCE
        norm = np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-300)
        trial = Cells(at.cq - step * grad / norm, at.hq, at.cm, at.hm)
        evaluate(trial, basis, Ks, zero_B, zero_r)
        assert trial.lam is not None
        better = trial.lam < at.lam
        for name in ("cq", "lam", "masses", "low", "gmin", "share"):
            old, new = getattr(at, name), getattr(trial, name)
            mask = better.reshape(-1, *([1] * (old.ndim - 1)))
            setattr(at, name, np.where(mask, new, old))
        step *= DESCENT_SHRINK
    return at
