"""The coupled arm's loop over the whole tolerance box of ``actual.uncertainty``, not one draw:
a worst-case search over the box (``box_model``: 6 parameters per joint) and a Lyapunov bound
around the worst point found.

Objective: the least damping ratio ``zeta(p) = min_loops min_modes -Re(s)/|s|`` of the sampled
loop (``loop``, ``s = ln(z)/T``; negative when a mode is unstable) over the scenario's postures,
payloads and delays (the loops of ``sampled_scan``). The search (a multi-start local search,
as worst-case robustness analysis by optimisation, Apkarian and Noll, IEEE TAC 51(1), 2006;
the box's vertices first, where a monotone objective has its minimum):

1. at the box's centre (the nominal plant) ``SCREEN_LOOPS`` loops spread over the scenario;
   the ``ACTIVE_LOOPS`` least damped of each payload level, at distinct postures, are the
   active set;
2. the corners that move every joint's key together (``2^keys``); at the ``SCREEN_CORNERS``
   worst of them the screened loops again, any below the corners' worst joining the active set
   (a loop's worst corner need not be the nominal worst loop's); and the vertex that the
   objective's first-order model (forward differences at the centre) puts lowest,
   ``p = -sign(grad zeta)``;
3. from the worst of these, coordinate search: each coordinate tried at ``-1, 0, 1``, a move
   kept when it lowers ``zeta``, until a pass changes nothing (``MAX_PASSES``);
4. the worst point found on every loop; a loop that is worse there than the active set's
   worst joins it and the search restarts from there (``MAX_ROUNDS``).

The Lyapunov bound at the worst point ``p*`` on its worst loop ``A* = A_cl(p*)``: ``P`` solves
``(A*/r)^T P (A*/r) - P = -I`` with ``r = (1 + rho(A*))/2``, so ``||A*||_P < r < 1`` in the norm
``||X||_P = ||L X L^-1||_2``, ``P = L^T L`` (Kalman and Bertram, J. Basic Eng. 82, 1960; an
unstructured stability radius, Hinrichsen and Pritchard, *Mathematical Systems Theory I*, 2005);
every point
with ``||A(p) - A*||_P < 1 - ||A*||_P`` is stable. To first order in ``dp``,
``||A(p) - A*||_P <= sum_c ||L dA/dp_c L^-1|| |dp_c|``: ``radius`` is the half-width of the cell
about ``p*`` (in units of the box's half-width) that this covers. It is checked at the cell's
sampled vertices (``RADIUS_CHECKS``), not proved: the second-order term is left out.

What it covers: the parameters of the box (per joint: motor inertia and damping, stiffness,
link damping, link mass and inertia), at the scenario's frozen postures (the law linearised
there, at rest), with the payloads and delays of ``sampled_scan``. Not covered: friction and
hysteresis (not in the linearisation), the motion between postures (``motion``), the sensor
noise and quantisation (inputs, not modes), and points of the box the search does not visit: a
search finds a worst point, it does not bound the box. The bound does not close that gap:
planar3's cell is 2.3e-5 of the half-width (the slow integral mode leaves ``1 - ||A*||_P`` ~
2e-4 per sample), and a common Lyapunov matrix over two vertices of its 64-state loop (cvxpy,
Clarabel) failed after 420 s, over 65 it asked for 67 GB: neither is the verdict.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.box_model import Box, BoxLoops
from seadesign.design.arm.gain_models import spread
from seadesign.design.arm.loop import continuous, spectrum
from seadesign.design.arm.sampled_scan import STABLE_RADIUS_MARGIN

Array = NDArray[np.float64]

#: Loops of the active set per payload level, at distinct postures (step 1), chosen among
#: ``SCREEN_LOOPS`` at postures spread over the scenario (``gain_models.spread``), every delay
#: of each; step 4 runs every loop.
#: One set for all payloads missed planar3's worst corner (stiff springs, no payload: least
#: damping 0.067) while it searched the loaded postures (0.101, soft springs).
ACTIVE_LOOPS = 2
SCREEN_LOOPS = 48
#: Step 2b: the screened loops at this many of the worst together corners.
SCREEN_CORNERS = 4
#: Coordinate-search passes (step 3) and active-set rounds (step 4).
MAX_PASSES = 3
MAX_ROUNDS = 3
#: Forward-difference step of the first-order model (step 2), in units of the half-width.
GRADIENT_STEP = 0.05
#: A move is kept when it lowers the least damping by more than this (eigenvalue round-off
#: on ~60-130-state loops is ~1e-12 in z, 1e-9 in damping at these sample times).
IMPROVEMENT_TOL = 1e-9
#: Points sampled on the boundary of the Lyapunov bound's cell that must contract in ``P``.
RADIUS_CHECKS = 16
RADIUS_SEED = 20261223


@dataclass(frozen=True)
class LoopValue:
    """One loop at one point: least damping, spectral radius, slowest mode (1/s)."""

    damping: float
    radius: float
    slowest: complex


def loop_value(loops: BoxLoops, i: int, p: Array) -> LoopValue:
    """Loop ``i`` at ``p``: ``sampled_scan.sampled_check``'s criteria."""
    T = loops.spec.sample_time
    z, _ = spectrum(loops.matrix(i, p), T, 0)
    if z.size == 0:
        return LoopValue(1.0, 0.0, complex(-np.inf))
    s, damping = continuous(z, T)
    return LoopValue(float(damping.min()), float(np.abs(z).max()), complex(s[0]))


@dataclass(frozen=True)
class BoxResult:
    """The search's worst point and the Lyapunov bound there."""

    box: str  # the spreads, as the spec declares them
    coordinates: tuple[str, ...]  # joint.key of each coordinate
    worst_point: tuple[float, ...]  # p* in [-1, 1]^d
    worst_damping: float  # least damping over every loop at p*
    worst_radius: float  # largest spectral radius over every loop at p*
    worst_slowest: tuple[float, float]  # the slowest mode at p* (1/s)
    worst_loop: str  # where: posture, payload, delay
    worst_index: int  # that loop's index in ``BoxLoops.loops``
    nominal_damping: float  # at the box's centre, the screened loops
    corner_damping: float  # the worst of the corners moving each key together (active set)
    lyapunov_contraction: float  # ||A*||_P of the worst loop
    radius: float  # the cell half-width about p* the first-order bound covers
    radius_checked: bool  # every sampled vertex of that cell contracts in P
    loops: int
    evaluations: int
    seconds: float

    @property
    def stable(self) -> bool:
        return self.worst_radius < 1.0 - STABLE_RADIUS_MARGIN

    def damped(self, required: float) -> bool:
        """At the worst point found every loop damped at least ``required``."""
        return self.worst_damping >= required

    def point_text(self) -> str:
        moved = [
            f"{n} {'+' if x > 0 else '-'}{abs(x):.2g}"
            for n, x in zip(self.coordinates, self.worst_point, strict=True)
            if x != 0.0
        ]
        return ", ".join(moved) or "the nominal plant"

    def summary(self) -> str:
        s = self.worst_slowest
        return (
            f"box {self.box} ({len(self.coordinates)} coordinates): least damping "
            f"{self.nominal_damping:.3g} nominal, {self.corner_damping:.3g} at the together "
            f"corners, {self.worst_damping:.3g} at the worst point found ({self.worst_loop}; "
            f"slowest mode {s[0]:.4g}{s[1]:+.4g}j 1/s, spectral radius {self.worst_radius:.9f}); "
            f"Lyapunov bound there: ||A||_P {self.lyapunov_contraction:.9f}, covers a cell of "
            f"{self.radius:.2e} of the half-width about it"
            f"{'' if self.radius_checked else ' (NOT confirmed at its vertices)'}; "
            f"{self.loops} loops, {self.evaluations} loop evaluations; "
            f"worst point: {self.point_text()}"
        )

    def document(self) -> dict[str, Any]:
        import dataclasses

        out = dataclasses.asdict(self)
        del out["seconds"]  # design.json is byte-identical for the same spec
        out["stable"] = self.stable
        out["summary"] = self.summary()
        return out


class Search:
    """The search of the module docstring on ``loops``."""

    def __init__(self, loops: BoxLoops) -> None:
        self.loops = loops
        self.box: Box = loops.basis.box
        self.active: list[int] = []

    def _key(self, i: int) -> tuple[bytes, float]:
        return (self.loops.loops[i].posture.q.tobytes(), self._payload(i))

    def _payload(self, i: int) -> float:
        return float(np.sum(self.loops.loops[i].posture.payload))

    def value(self, p: Array) -> float:
        """The least damping over the active set at ``p``."""
        return min(loop_value(self.loops, i, p).damping for i in self.active)

    def scan(self, p: Array) -> list[LoopValue]:
        return [loop_value(self.loops, i, p) for i in range(len(self.loops.loops))]

    def add_active(self, values: list[LoopValue], count: int, index: list[int] | None) -> None:
        """The ``count`` least damped loops not yet active, at postures (angles and payload)
        not yet active (``values[j]`` of loop ``index[j]``, every loop in order when None)."""
        seen = {self._key(i) for i in self.active}
        for j in np.argsort([v.damping for v in values], kind="stable"):
            i = int(j) if index is None else index[int(j)]
            q = self._key(i)
            if count == 0:
                break
            if q not in seen and i not in self.active:
                self.active.append(i)
                seen.add(q)
                count -= 1

    def screen(self) -> list[int]:
        """Every delay at postures spread over the scenario, ``SCREEN_LOOPS`` loops in all (the
        worst loop can be at any delay: planar3's unloaded worst is at the largest)."""
        groups: dict[tuple[bytes, float], list[int]] = {}
        for i in range(len(self.loops.loops)):
            groups.setdefault(self._key(i), []).append(i)
        per = max(len(g) for g in groups.values())
        chosen = spread(list(groups.values()), max(1, SCREEN_LOOPS // per))
        return [i for g in chosen for i in g]

    def corners(self) -> list[Array]:
        """The corners that move every joint's key together (``2^keys``)."""
        keys = list(dict.fromkeys(self.box.keys))
        return [
            self.box.corner(dict(zip(keys, signs, strict=True)))
            for signs in itertools.product((-1.0, 1.0), repeat=len(keys))
        ]

    def vertex(self) -> Array:
        """The vertex the first-order model of the active set's value puts lowest."""
        f0 = self.value(np.zeros(self.box.dim))
        grad = np.zeros(self.box.dim)
        for c in range(self.box.dim):
            e = np.zeros(self.box.dim)
            e[c] = GRADIENT_STEP
            grad[c] = (self.value(e) - f0) / GRADIENT_STEP
        vertex = -np.sign(grad)
        vertex[grad == 0.0] = 0.0
        return vertex

    def widen(self, screen: list[int], corners: list[Array], values: list[float]) -> list[float]:
        """Step 2b: the screened loops at the ``SCREEN_CORNERS`` worst corners; one below the
        corners' worst joins the active set (a loop whose worst corner is another), and the
        corners' values take it in."""
        before = len(self.active)
        worst = min(values)
        for j in np.argsort(values, kind="stable")[:SCREEN_CORNERS]:
            there = [loop_value(self.loops, i, corners[int(j)]) for i in screen]
            below = [k for k, v in enumerate(there) if v.damping < worst - IMPROVEMENT_TOL]
            self.add_active([there[k] for k in below], ACTIVE_LOOPS, [screen[k] for k in below])
        new = self.active[before:]
        return [
            min([f, *(loop_value(self.loops, i, c).damping for i in new)])
            for c, f in zip(corners, values, strict=True)
        ]

    def descend(self, p: Array, f: float) -> tuple[Array, float]:
        """Step 3 from ``p`` (value ``f``)."""
        p = p.copy()
        for _ in range(MAX_PASSES):
            moved = False
            for c in range(self.box.dim):
                for x in (-1.0, 0.0, 1.0):
                    if x == p[c]:
                        continue
                    trial = p.copy()
                    trial[c] = x
                    ft = self.value(trial)
                    if ft < f - IMPROVEMENT_TOL:
                        p, f, moved = trial, ft, True
            if not moved:
                break
        return p, f

    def run(self) -> tuple[Array, list[LoopValue], float, float]:
        """Steps 1-4: the worst point, every loop there, the centre's and the corners' worst."""
        screen = self.screen()
        centre = [loop_value(self.loops, i, np.zeros(self.box.dim)) for i in screen]
        nominal = min(v.damping for v in centre)
        for w in sorted({self._payload(i) for i in screen}):  # each payload level its own
            group = [j for j, i in enumerate(screen) if self._payload(i) == w]
            self.add_active([centre[j] for j in group], ACTIVE_LOOPS, [screen[j] for j in group])
        corners = self.corners()
        values = self.widen(screen, corners, [self.value(c) for c in corners])
        corner = float(min(values))
        vertex = self.vertex()
        starts, values = [*corners, vertex], [*values, self.value(vertex)]
        best = int(np.argmin(values))
        p, f = starts[best], values[best]
        for _ in range(MAX_ROUNDS):
            p, f = self.descend(p, f)
            there = self.scan(p)
            if min(v.damping for v in there) >= f - IMPROVEMENT_TOL:
                break
            self.add_active(there, 1, None)  # a loop off the active set is worse at p
            f = self.value(p)
        return p, there, nominal, corner


def box_certificate(loops: BoxLoops) -> BoxResult:
    """The search and the Lyapunov bound (module docstring) on ``loops``."""
    t0 = time.perf_counter()
    search = Search(loops)
    p, there, nominal, corner = search.run()
    worst = int(np.argmin([v.damping for v in there]))
    rho = max(v.radius for v in there)
    contraction, radius, checked = lyapunov_cell(loops, worst, p)
    w = there[worst]
    return BoxResult(
        box=search.box.describe(),
        coordinates=tuple(search.box.names()),
        worst_point=tuple(float(x) for x in p),
        worst_damping=w.damping,
        worst_radius=rho,
        worst_slowest=(w.slowest.real, w.slowest.imag),
        worst_loop=_where(loops, worst),
        worst_index=worst,
        nominal_damping=nominal,
        corner_damping=corner,
        lyapunov_contraction=contraction,
        radius=radius,
        radius_checked=checked,
        loops=len(loops.loops),
        evaluations=loops.evaluations,
        seconds=time.perf_counter() - t0,
    )


def _where(loops: BoxLoops, i: int) -> str:
    lp = loops.loops[i]
    q = ", ".join(f"{x:.3g}" for x in lp.posture.q)
    return (
        f"t = {lp.posture.time:.3g} s, q = ({q}), payload "
        f"{float(np.sum(lp.posture.payload)):.3g} kg, delay {1e3 * lp.delay:.3g} ms"
    )


def p_norm(L: Array, X: Array) -> float:
    """``||L X L^-1||_2``."""
    return float(np.linalg.norm(L @ np.linalg.solve(L.T, X.T).T, 2))


def lyapunov_cell(loops: BoxLoops, i: int, p: Array) -> tuple[float, float, bool]:
    """The Lyapunov bound of the module docstring on loop ``i`` about ``p``: ``(||A*||_P,
    radius, every sampled vertex of the cell contracts)``; radius 0 when ``A*`` is not stable.
    The solution ``P`` is re-checked: the residual of the Lyapunov equation and ``P > 0``."""
    import scipy.linalg

    A = loops.matrix(i, p)
    rho = float(np.abs(np.linalg.eigvals(A)).max())
    if rho >= 1.0:
        return float("inf"), 0.0, False
    r = 0.5 * (1.0 + rho)
    P = scipy.linalg.solve_discrete_lyapunov((A / r).T, np.eye(A.shape[0]))
    P = 0.5 * (P + P.T)
    residual = (A / r).T @ P @ (A / r) - P + np.eye(A.shape[0])
    if not np.abs(residual).max() <= LYAPUNOV_RTOL * np.abs(P).max():
        return float("inf"), 0.0, False  # the solver's P does not solve it: no bound
    try:
        L = np.linalg.cholesky(P).T  # P = L^T L
    except np.linalg.LinAlgError:
        return float("inf"), 0.0, False
    contraction = p_norm(L, A)
    dim = loops.basis.box.dim
    slope = 0.0
    for c in range(dim):
        step = np.zeros(dim)
        step[c] = GRADIENT_STEP if p[c] <= 0.0 else -GRADIENT_STEP  # stay inside the box
        slope += p_norm(L, (loops.matrix(i, p + step) - A) / GRADIENT_STEP)
    radius = (1.0 - contraction) / slope if slope > 0.0 and contraction < 1.0 else 0.0
    rng = np.random.default_rng(RADIUS_SEED)
    checked = contraction < 1.0
    for _ in range(RADIUS_CHECKS if radius > 0.0 else 0):
        q = np.clip(p + radius * rng.choice((-1.0, 1.0), dim), -1.0, 1.0)
        checked = checked and p_norm(L, loops.matrix(i, q)) < 1.0
    return contraction, radius, checked


#: The Lyapunov equation's residual relative to ``P`` (scipy's Bartels-Stewart solve on ~60-130
#: states: ~1e-13 where ``P`` is well conditioned; a lightly damped loop's ``P`` is not).
LYAPUNOV_RTOL = 1e-6


#: The worst loop's least damping from the box model (Eq. 1 of ``box_model``) against the same
#: loop on an ``Arm`` built at the worst point through ``sampled_scan.sampled_check`` (its own
#: rest state, mass matrix and gravity stiffness; measured ~1e-12 apart on planar3).
RECHECK_TOL = 1e-6


def recheck_worst(loops: BoxLoops, result: BoxResult, controller: Any, slots: Any) -> float:
    """The worst point's worst loop again, independently of the box model: the arm built at
    ``p*`` (``box_model.box_arm_parameters``), linearised by ``sampled_scan``; the difference of
    least damping (raises nothing: the caller compares with ``RECHECK_TOL``)."""
    from seadesign.design.arm.box_model import box_arm_parameters
    from seadesign.design.arm.sampled_scan import arm_linear_map, sampled_check
    from seadesign.plants import Arm

    spec = loops.spec
    p = np.array(result.worst_point)
    arm = Arm(box_arm_parameters(spec, slots, p), spec.sample_time)
    lp = loops.loops[result.worst_index]
    chk = sampled_check(
        spec, arm_linear_map(controller, arm, lp.posture), arm, lp.posture, lp.delay
    )
    return abs(chk.damping - result.worst_damping)
