"""The multi-model search behind ``gains``: maximise the least damping ratio of a bank of
coupled sampled loops over normalised gains ``u in [0, 1]^d``, by sequential linear
programming on the eigenvalues' first-order sensitivities (the nonsmooth max-min of
Apkarian and Noll, IEEE TAC 51(1), 2006, solved with a trust region as in Polak's methods of
outer approximation).

For a loop ``x+ = A_cl(u) x`` with a simple eigenvalue ``z`` (right vector ``v``, left ``w``),
``dz = w^H dA_cl v / (w^H v)`` (e.g. Golub and Van Loan, Matrix Computations, 7.2.2). The loop
matrix is affine in the controller's matrices (``loop.coupled_loop``), so ``dA_cl / du_j``
is the loop of the controller's derivative, taken by a forward difference of the law's
linearisation (``DIFFERENCE_STEP``). With ``s = ln(z) / T`` and ``zeta = -Re(s) / |s|``:

    ds = dz / (z T),   d|s| = Re(conj(s) ds) / |s|,   dzeta = -(Re(ds) |s| - Re(s) d|s|) / |s|^2.

Each iteration solves the LP

    maximise  t_n + CORNER_WEIGHT t_c - grad(REGULARISATION ||u - u0||^2) . du
    s.t.      zeta_i + grad zeta_i . du >= t_n   (the nominal arm's modes below the goal + a band)
              zeta_i + grad zeta_i . du >= t_c   (the corners')
              t_n, t_c <= goal,   |du|_inf <= rho,   0 <= u + du <= 1

and takes the step if the true objective improves (else halves ``rho``); it stops when ``rho``
falls below ``MIN_RADIUS`` or after ``MAX_ITERATIONS``. The engineering notes compare it with
derivative-free Nelder-Mead on the same objective.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import (
    Model,
    ParametricLaw,
    least_damping,
    loop_matrix,
    spread,
)
from seadesign.design.arm.gain_space import Space
from seadesign.design.arm.loop import damping_ratios
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: Forward-difference step of the law's linearisation in ``u`` (the gains vary smoothly over
#: [0, 1]; 1e-6 keeps truncation ~1e-6 of the gradient and round-off ~1e-10 relative).
DIFFERENCE_STEP = 1e-6
#: The modes of a loop entered into the LP: those within this of the loop's least damping
#: (a mode that becomes the least damped within the trust region must be in it), at most
#: ``MAX_MODES`` of them, least damped first (a complex pair counts twice). Their gradients cost
#: a product with the loop's derivative each: UR5's loops (~130 states) kept ~60 modes, and
#: those products were a third of its design time.
MODE_BAND = 0.05
MAX_MODES = 12
#: Trust region (in u) at the start, its floor (stop), and iterations at most.
START_RADIUS = 0.15
MIN_RADIUS = 2e-3
MAX_ITERATIONS = 40


@dataclass(frozen=True)
class Objective:
    """What is maximised: ``min(zeta_nominal, goal) + corner_weight min(zeta_corners, goal) -
    regularisation ||u - u0||^2``."""

    goal: float
    corner_weight: float
    regularisation: float
    u0: Array

    def value(self, nominal: float, corners: float, u: Array) -> float:
        score = min(nominal, self.goal) + self.corner_weight * min(corners, self.goal)
        return score - self.regularisation * float(np.sum((u - self.u0) ** 2))


@dataclass(frozen=True)
class Modes:
    """A loop's modes near its least damped: damping ratios and their gradients in ``u``."""

    damping: Array  # (k,)
    gradient: Array  # (k, d)


def loop_modes(
    spec: Spec, law: ParametricLaw, m: Model, theta_of: Callable[[Array], Array], u: Array
) -> Modes:
    """The damping ratios within ``MODE_BAND`` of the loop's least and their gradients."""
    import scipy.linalg

    T = spec.sample_time
    A0 = loop_matrix(spec, law, m, theta_of(u))
    z, W, V = scipy.linalg.eig(A0, left=True, right=True)
    zeta = damping_ratios(z, T)
    order = np.argsort(zeta, kind="stable")
    keep = order[zeta[order] <= zeta.min() + MODE_BAND][:MAX_MODES]
    Wk, Vk = W[:, keep].conj(), V[:, keep]
    denom = np.sum(Wk * Vk, axis=0)
    grads = np.zeros((keep.size, u.size))
    for j in range(u.size):
        du = np.zeros_like(u)
        du[j] = DIFFERENCE_STEP if u[j] + DIFFERENCE_STEP <= 1.0 else -DIFFERENCE_STEP
        dA = (loop_matrix(spec, law, m, theta_of(u + du)) - A0) / du[j]
        dz = np.sum(Wk * (dA @ Vk), axis=0) / denom
        for r, i in enumerate(keep):
            grads[r, j] = _damping_derivative(complex(z[i]), complex(dz[r]), T)
    return Modes(zeta[keep], grads)


def _damping_derivative(z: complex, dz: complex, T: float) -> float:
    """``dzeta`` for ``dz`` (module docstring); 0 at z = 0 or s = 0 (no direction)."""
    if z == 0:
        return 0.0
    s = np.log(z) / T
    mag = abs(s)
    if mag == 0:
        return 0.0
    ds = dz / (z * T)
    dmag = (s.conjugate() * ds).real / mag
    return float(-(ds.real * mag - s.real * dmag) / mag**2)


def slp_search(
    evaluate: Callable[[Array], tuple[list[Modes], list[bool]]],
    objective: Objective,
    u: Array,
) -> tuple[Array, int]:
    """The LP iteration of the module docstring from ``u``; ``evaluate(u)``: the modes of each
    loop and whether it is the nominal arm's. Returns the best ``u`` and the iterations."""
    rho, it = START_RADIUS, 0
    modes, nominal = evaluate(u)
    best = _score(objective, modes, nominal, u)
    while it < MAX_ITERATIONS and rho >= MIN_RADIUS:
        it += 1
        step = _lp_step(objective, modes, nominal, u, rho)
        if step is None:
            rho /= 2.0
            continue
        trial = np.clip(u + step, 0.0, 1.0)
        t_modes, t_nominal = evaluate(trial)
        score = _score(objective, t_modes, t_nominal, trial)
        if score > best + 1e-9:
            u, modes, nominal, best = trial, t_modes, t_nominal, score
            rho = min(1.5 * rho, START_RADIUS)
        else:
            rho /= 2.0
    return u, it


def _score(obj: Objective, modes: list[Modes], nominal: list[bool], u: Array) -> float:
    zn = min(
        (float(m.damping.min()) for m, n in zip(modes, nominal, strict=True) if n), default=1.0
    )
    zc = min(
        (float(m.damping.min()) for m, n in zip(modes, nominal, strict=True) if not n), default=1.0
    )
    return obj.value(zn, zc, u)


def _lp_step(
    obj: Objective, modes: list[Modes], nominal: list[bool], u: Array, rho: float
) -> Array | None:
    """The LP's step ``du`` (None if the LP fails)."""
    from scipy.optimize import linprog

    d = u.size
    # variables [du (d), t_n, t_c]; linprog minimises
    slope = 2.0 * obj.regularisation * (u - obj.u0)
    c = np.concatenate([slope, [-1.0, -obj.corner_weight]])
    rows, rhs = [], []
    for m, is_nominal in zip(modes, nominal, strict=True):
        for z, g in zip(m.damping, m.gradient, strict=True):
            t = np.zeros(2)
            t[0 if is_nominal else 1] = 1.0
            rows.append(np.concatenate([-g, t]))  # t - g du <= z
            rhs.append(z)
    bounds = [(max(-rho, -x), min(rho, 1.0 - x)) for x in u]
    bounds += [(None, obj.goal), (None, obj.goal)]
    res = linprog(c, A_ub=np.array(rows), b_ub=np.array(rhs), bounds=bounds, method="highs")
    if res.status != 0:
        return None
    step = np.asarray(res.x[:d], dtype=np.float64)
    return step if np.abs(step).max() > 0.0 else None


#: Aimed above the requirement: the bank is a sample of postures and corners, and verify checks
#: the drawn plant at every posture (planar3: the drawn plant's least damping is within 0.005
#: of the nominal's).
DAMPING_MARGIN = 0.01
#: Weight of the distance to the defaults against damping (0.02: a gain moved over its whole
#: range costs 0.02 of damping ratio, so reaching the goal always comes first).
REGULARISATION = 0.02
#: The corners' weight against the nominal arm's in the objective.
CORNER_WEIGHT = 0.02
#: Rounds of (optimise on the active loops, check the bank, add the worst) and the optimiser's
#: loops added per round (of the nominal arm's and of the corners' each).
MAX_ROUNDS = 6
ADDED_PER_ROUND = 4
#: A round that raises the bank's score by no more than this ends the search: measured on
#: planar3 (reduced) and UR5, no round after a stalled one ever raised it (UR5: five rounds,
#: none above the starts' 0.05475), and on a refusal the rounds only add loops (the Panda at
#: 3000 N m/rad: more than 10 CPU minutes).
STALL = 1e-6
#: The global phase: Sobol points scored, and the local searches started (the defaults and the
#: best points), with the Sobol sequence's seed.
GLOBAL_SAMPLES = 64
STARTS = 3
SOBOL_SEED = 19
#: The first active set: this many postures of the bank, evenly spread, at every delay.
ACTIVE_POSTURES = 6


class Search:
    """The active-set search of the module docstring over one bank of loops."""

    def __init__(
        self, spec: Spec, law: ParametricLaw, bank: list[Model], space: Space, goal: float
    ) -> None:
        self.spec, self.law, self.bank, self.space, self.goal = spec, law, bank, space, goal
        self.evaluations = 0
        self._bank_cache: tuple[bytes, Array] | None = None
        nominal = [m for m in bank if m.nominal]
        corners = [m for m in bank if not m.nominal]
        self.active = spread(nominal, ACTIVE_POSTURES) + spread(corners, ACTIVE_POSTURES)

    def damping(self, u: Array, models: list[Model]) -> float:
        theta = self.space.theta(u)
        self.evaluations += 1
        return min((least_damping(self.spec, self.law, m, theta) for m in models), default=1.0)

    def objective(self, u: Array, u0: Array) -> float:
        theta = self.space.theta(u)
        self.evaluations += 1
        nominal, corners = 1.0, 1.0
        for m in self.active:
            z = least_damping(self.spec, self.law, m, theta)
            if m.nominal:
                nominal = min(nominal, z)
            else:
                corners = min(corners, z)
        score = min(nominal, self.goal) + CORNER_WEIGHT * min(corners, self.goal)
        return -score + REGULARISATION * float(np.sum((u - u0) ** 2))

    def bank_values(self, u: Array) -> Array:
        """Every loop's least damping under ``u`` (kept for the last ``u`` asked: the design
        checks its result again, and the second stage starts from it)."""
        key = u.tobytes()
        if self._bank_cache is None or self._bank_cache[0] != key:
            theta = self.space.theta(u)
            values = np.array([least_damping(self.spec, self.law, m, theta) for m in self.bank])
            self._bank_cache = (key, values)
        return self._bank_cache[1]

    def bank_damping(self, u: Array) -> tuple[tuple[float, Model], tuple[float, Model]]:
        """The least damping and its loop, on the nominal arm and over the corners."""
        values = self.bank_values(u)
        out = []
        for want in (True, False):
            idx = [i for i, m in enumerate(self.bank) if m.nominal is want]
            if not idx:
                out.append((1.0, self.bank[0]))
                continue
            i = min(idx, key=lambda k: values[k])
            out.append((float(values[i]), self.bank[i]))
        return out[0], out[1]

    def _slp(self, u: Array, u0: Array) -> Array:
        def evaluate(x: Array) -> tuple[list[Modes], list[bool]]:
            self.evaluations += 1
            modes = [loop_modes(self.spec, self.law, m, self.space.theta, x) for m in self.active]
            return modes, [m.nominal for m in self.active]

        obj = Objective(self.goal, CORNER_WEIGHT, REGULARISATION, u0)
        u, _ = slp_search(evaluate, obj, u)
        return u

    def _starts(self, u0: Array) -> list[Array]:
        """The defaults and the best ``STARTS - 1`` of ``GLOBAL_SAMPLES`` scrambled Sobol points
        (seed ``SOBOL_SEED``) on the first active set: the objective has local maxima (from
        the defaults alone, planar3's search stopped at 0.076 where 0.109 exists)."""
        from scipy.stats import qmc

        points = qmc.Sobol(len(u0), scramble=True, seed=SOBOL_SEED).random(GLOBAL_SAMPLES)
        scored = sorted(points, key=lambda x: self.objective(x, u0))
        return [u0, *scored[: STARTS - 1]]

    def bank_score(self, u: Array, u0: Array) -> tuple[float, Array]:
        """The objective on the whole bank, and the bank's values."""
        values = self.bank_values(u)
        nominal = np.array([m.nominal for m in self.bank])
        zn = float(values[nominal].min()) if nominal.any() else 1.0
        zc = float(values[~nominal].min()) if (~nominal).any() else 1.0
        score = min(zn, self.goal) + CORNER_WEIGHT * min(zc, self.goal)
        return score - REGULARISATION * float(np.sum((u - u0) ** 2)), values

    def run(self) -> Array:
        """The best gains on the bank over every round (a round optimises on the active loops,
        which may lose damping at a loop not yet active), until a round does not raise the
        bank's score (``STALL``) or no loop of the bank falls short of the goal."""
        u0 = self.space.start()
        if not self.space.free:
            return u0
        local = self._slp
        scored = [
            (*self.bank_score(u, u0), u) for u in map(lambda x: local(x, u0), self._starts(u0))
        ]
        best_score, values, best = max(scored, key=lambda c: c[0])
        for round_ in range(MAX_ROUNDS):
            if round_ > 0:
                u = local(best, u0)
                score, values = self.bank_score(u, u0)
                if score <= best_score + STALL:
                    break  # the active set already holds what binds (engineering notes)
                best, best_score = u, score
            fresh = self._fresh(values)
            if not fresh:
                break
            self.active += fresh
        return best

    def _fresh(self, values: Array) -> list[Model]:
        """The loops to add to the active set: of the nominal arm's and of the corners', the
        ``ADDED_PER_ROUND`` least damped below the goal that are not active yet."""
        out = []
        for want in (True, False):
            order = [int(i) for i in np.argsort(values) if self.bank[i].nominal is want]
            short = [i for i in order if values[i] < self.goal - DAMPING_MARGIN]
            new = [self.bank[i] for i in short if not any(self.bank[i] is a for a in self.active)]
            out += new[:ADDED_PER_ROUND]
        return out

    def diagnosis(self, u: Array, required: float) -> str:
        """Which assumption the best gains fail on: the tolerance box (the nominal arm holds),
        the delay (the loops without delay hold), else the family itself."""
        nominal = [m for m in self.bank if m.nominal]
        undelayed = [m for m in nominal if m.delay == 0.0]
        if self.damping(u, nominal) >= required:
            return (
                "the nominal arm holds: narrow actual.uncertainty, or lower "
                "robot.control.min_damping"
            )
        if undelayed and self.damping(u, undelayed) >= required:
            return (
                "the loops without delay hold: a shorter implementation.max_delay or a faster "
                "sample_time"
            )
        return (
            "no gains of the family hold even the nominal arm without delay: lower "
            "robot.control.min_damping, stiffer springs, or a faster sample_time"
        )
