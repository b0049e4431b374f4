"""The design's second stage: among the gains that keep the damping the first stage reached
(``gain_search``), the ones with the smallest payload-step error (``gain_performance``) whose
noise torque stays within the torque limits (``gain_noise``).

The first stage maximises the least damping up to the goal and then stays near the defaults;
which gains of the damped set it lands on says nothing about the error or the noise. This
stage solves, from its result ``u1``,

    minimise   p(u) + NOISE_PENALTY sum_i s_i         (p: the weighted peak link error)
    s.t.       zeta_nominal(u) >= min(goal, zeta_nominal(u1))
               zeta_corners(u) >= min(goal, zeta_corners(u1))
               r_i(u) <= 1 + s_i,  s_i >= 0           (r_i: joint i's noise torque / limit)

by the same sequential LP (first-order models of ``p``'s terms, of the active loops' modes and,
once a joint's ``r_i`` passes ``NOISE_ACTIVE``, of ``r``; a trust region; a step is taken when
the merit ``p + NOISE_PENALTY sum_i max(r_i - 1, 0)`` falls and the active loops keep their
floors to ``FEASIBILITY_TOL``), then checks a watch list of the bank's least damped loops;
loops that fell below their floor join the active set and the next round goes on from the last
accepted point they hold at (the first point, which the bank holds, at worst), at most
``REFINE_ROUNDS`` rounds. A result the whole bank does not confirm is dropped for ``u1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import Model, least_damping
from seadesign.design.arm.gain_noise import NoiseLoops, NoiseRatios, noise_ratios
from seadesign.design.arm.gain_performance import PayloadStep, Peaks, step_peaks
from seadesign.design.arm.gain_search import (
    DIFFERENCE_STEP,
    MIN_RADIUS,
    START_RADIUS,
    Modes,
    Search,
    loop_modes,
)

Array = NDArray[np.float64]

#: Damping ratio a step may lose below a floor and still count as keeping it: the LP's
#: first-order model is exact to O(rho^2), and verify's checks have 0.01 of margin
#: (``gain_search.DAMPING_MARGIN``) on top of the requirement.
FEASIBILITY_TOL = 1e-3
#: LP iterations per round and rounds (bank checks) at most.
REFINE_ITERATIONS = 15
REFINE_ROUNDS = 3
#: Loops near their floor (within ``NEAR_FLOOR`` of damping ratio) added to the active set at
#: the start, at most ``NEAR_LOOPS`` of the nominal arm's and of the corners' each.
NEAR_FLOOR = 0.005
NEAR_LOOPS = 4
#: The loops each round's end is checked on, the least damped against their floor at the
#: start (a full bank check costs an eigenvalue problem per loop: UR5's 410 loops ~40 % of the
#: stage when it ran every round); the whole bank is checked once, on the result.
WATCH_LOOPS = 48
#: The noise torque enters the LP once a joint's 3 sigma reaches this share of its limit (its
#: gradient costs a loop sum per free gain), and an excess over the limit costs this much
#: error per unit (the limit comes first: 10 is more than the error of any design that holds).
NOISE_ACTIVE = 0.5
NOISE_PENALTY = 10.0


@dataclass(frozen=True)
class Refined:
    """The refined gains; the weighted peak error and the worst noise share before and after;
    the floors kept."""

    u: Array
    before: float
    after: float
    noise: tuple[float, float]
    floors: tuple[float, float]


@dataclass(frozen=True)
class Point:
    """A candidate: its error terms, the active loops' modes and the noise shares."""

    u: Array
    peaks: Peaks
    modes: list[Modes]
    noise: NoiseRatios | None

    @property
    def excess(self) -> float:
        """The noise shares' excess over the limits, summed over the joints."""
        if self.noise is None:
            return 0.0
        return float(np.sum(np.maximum(self.noise.value - 1.0, 0.0)))

    @property
    def merit(self) -> float:
        return self.peaks.worst + NOISE_PENALTY * self.excess


class Refinement:
    """The second stage of the module docstring over ``search``'s bank."""

    def __init__(self, search: Search, steps: list[PayloadStep], noise: NoiseLoops | None) -> None:
        self.search, self.steps, self.noise_loops = search, steps, noise
        self.active: list[Model] = []

    def point(self, u: Array) -> Point:
        s = self.search
        s.evaluations += 1
        theta = s.space.theta
        peaks = step_peaks(s.spec, s.law, self.steps, theta, u, DIFFERENCE_STEP)
        modes = [loop_modes(s.spec, s.law, m, theta, u) for m in self.active]
        return Point(u, peaks, modes, self.noise(u))

    def noise(self, u: Array) -> NoiseRatios | None:
        s, loops = self.search, self.noise_loops
        if loops is None:
            return None
        r = noise_ratios(s.spec, s.law, loops, s.space.theta, u, None)
        if r.worst < NOISE_ACTIVE:
            return r
        return noise_ratios(s.spec, s.law, loops, s.space.theta, u, DIFFERENCE_STEP)

    def run(self, u1: Array) -> Refined:
        s = self.search
        values = s.bank_values(u1)
        floors = self._floors(values)
        self.active += self._near(values, floors)
        self.watch = self._watch(values, floors)
        first = here = self.point(u1)
        for _ in range(REFINE_ROUNDS):
            path = self._slp(here, floors)
            short = self._below(path[-1].u, floors)
            if not short:
                if path[-1].merit < first.merit and not self._below(path[-1].u, floors, True):
                    return self._result(first, path[-1], floors)
                break
            self.active += short
            here = self.point(self._last_feasible([p.u for p in path], short, floors))
        return self._result(first, first, floors)

    def _watch(self, values: Array, floors: tuple[float, float]) -> list[Model]:
        """The loops a round's end is checked on: the ``WATCH_LOOPS`` least damped relative to
        their floor (the whole bank is checked once, at the end)."""
        margin = [
            z - (floors[0] if m.nominal else floors[1])
            for m, z in zip(self.search.bank, values, strict=True)
        ]
        order = np.argsort(margin, kind="stable")[:WATCH_LOOPS]
        return [self.search.bank[int(i)] for i in order]

    @staticmethod
    def _result(first: Point, last: Point, floors: tuple[float, float]) -> Refined:
        def worst(p: Point) -> float:
            return p.noise.worst if p.noise is not None else 0.0

        return Refined(
            last.u, first.peaks.worst, last.peaks.worst, (worst(first), worst(last)), floors
        )

    def _last_feasible(
        self, path: list[Array], loops: list[Model], floors: tuple[float, float]
    ) -> Array:
        """The last point of ``path`` (the previous round's accepted steps, from its start,
        which the whole bank holds) at which ``loops`` keep their floors: the next round goes
        on from there instead of starting over."""
        s = self.search
        for u in reversed(path[1:]):
            theta = s.space.theta(u)
            if all(
                least_damping(s.spec, s.law, m, theta)
                >= (floors[0] if m.nominal else floors[1]) - FEASIBILITY_TOL
                for m in loops
            ):
                return u
        return path[0]

    def _floors(self, values: Array) -> tuple[float, float]:
        nominal = np.array([m.nominal for m in self.search.bank])
        goal = self.search.goal
        zn = float(values[nominal].min()) if nominal.any() else 1.0
        zc = float(values[~nominal].min()) if (~nominal).any() else 1.0
        return min(goal, zn), min(goal, zc)

    def _near(self, values: Array, floors: tuple[float, float]) -> list[Model]:
        """The first active set: of the nominal arm's loops and of the corners', the
        ``NEAR_LOOPS`` least damped within ``NEAR_FLOOR`` of their floor, the loops a step
        along the floor can push below it (a loop damped well above its floor cannot cross it
        within the trust region; each active loop costs an eigen-decomposition and the law's
        linearisation per free gain at every step)."""
        out: list[Model] = []
        for want, floor in zip((True, False), floors, strict=True):
            order = [int(i) for i in np.argsort(values) if self.search.bank[i].nominal is want]
            near = [i for i in order if values[i] < floor + NEAR_FLOOR]
            fresh = [self.search.bank[i] for i in near if not self._is_active(i)]
            out += fresh[:NEAR_LOOPS]
        return out

    def _is_active(self, i: int) -> bool:
        return any(self.search.bank[i] is a for a in self.active)

    def _below(self, u: Array, floors: tuple[float, float], bank: bool = False) -> list[Model]:
        """The loops below their floor under ``u`` that are not active yet (of the watch list,
        or of the whole ``bank``), the ``NEAR_LOOPS`` least damped of the nominal arm's and of
        the corners' each."""
        s = self.search
        loops = s.bank if bank else self.watch
        if bank:
            values = s.bank_values(u)
        else:
            theta = s.space.theta(u)
            values = np.array([least_damping(s.spec, s.law, m, theta) for m in loops])
        out: list[Model] = []
        for want, floor in zip((True, False), floors, strict=True):
            order = [int(i) for i in np.argsort(values) if loops[i].nominal is want]
            short = [i for i in order if values[i] < floor - FEASIBILITY_TOL]
            fresh = [loops[i] for i in short if not any(loops[i] is a for a in self.active)]
            out += fresh[:NEAR_LOOPS]
        return out

    def _feasible(self, modes: list[Modes], floors: tuple[float, float]) -> bool:
        for m, md in zip(self.active, modes, strict=True):
            floor = floors[0] if m.nominal else floors[1]
            if float(md.damping.min()) < floor - FEASIBILITY_TOL:
                return False
        return True

    def _slp(self, here: Point, floors: tuple[float, float]) -> list[Point]:
        """The accepted points of the LP iteration from ``here`` (first)."""
        rho, path = START_RADIUS, [here]
        for _ in range(REFINE_ITERATIONS):
            if rho < MIN_RADIUS:
                break
            step = self._lp_step(here, floors, rho)
            if step is None:
                rho /= 2.0
                continue
            trial = self.point(np.clip(here.u + step, 0.0, 1.0))
            if self._better(trial, here, floors):
                here = trial
                path.append(here)
                rho = min(1.5 * rho, START_RADIUS)
            else:
                rho /= 2.0
        return path

    def _better(self, trial: Point, here: Point, floors: tuple[float, float]) -> bool:
        """``trial`` lowers the merit and keeps the active loops' floors."""
        return trial.merit < here.merit - 1e-9 and self._feasible(trial.modes, floors)

    def _lp_step(self, here: Point, floors: tuple[float, float], rho: float) -> Array | None:
        """The LP of the module docstring over ``[du, t, s_i]`` (a slack per noise share),
        ``|du| <= rho`` inside ``[0, 1]``; None when it fails or does not move."""
        from scipy.optimize import linprog

        d = here.u.size
        noise = here.noise if here.noise is not None and here.noise.gradient is not None else None
        k = 0 if noise is None else noise.value.size
        rows = [np.concatenate([g, [-1.0], np.zeros(k)]) for g in here.peaks.gradient]
        rhs = [-p for p in here.peaks.value]  # G du - t <= -p
        for m, md in zip(self.active, here.modes, strict=True):
            floor = floors[0] if m.nominal else floors[1]
            for z, g in zip(md.damping, md.gradient, strict=True):
                rows.append(np.concatenate([-g, np.zeros(1 + k)]))  # -g du <= z - floor
                rhs.append(max(z - floor, 0.0))
        if noise is not None and noise.gradient is not None:
            for i, (r, g) in enumerate(zip(noise.value, noise.gradient, strict=True)):
                slack = np.zeros(k)
                slack[i] = -1.0
                rows.append(np.concatenate([g, [0.0], slack]))  # g du - s_i <= 1 - r_i
                rhs.append(1.0 - r)
        if not rows:
            return None
        c = np.concatenate([np.zeros(d), [1.0], np.full(k, NOISE_PENALTY)])
        t_bounds = (None, None) if here.peaks.value.size else (0.0, 0.0)
        bounds = [(max(-rho, -x), min(rho, 1.0 - x)) for x in here.u]
        bounds += [t_bounds] + [(0.0, None)] * k
        res = linprog(c, A_ub=np.array(rows), b_ub=np.array(rhs), bounds=bounds, method="highs")
        if res.status != 0:
            return None
        step = np.asarray(res.x[:d], dtype=np.float64)
        return step if np.abs(step).max() > 0.0 else None
