"""State-feedback synthesis for the Brunovsky error system by LMIs (cvxpy + Clarabel).

The error ``e = xi_ref - xi`` of the controller of Eqs. (15)-(16) obeys (see ``law.py``)

    e' = (Lambda - beta K) e + D g,   |g_i| <= 1,

where ``g`` are the DOb's zeroth-order estimation errors normalised by their bounds. With
``X = P^-1``, ``Y = K X`` and ``W = Lambda X - beta Y`` we require (Chilali & Gahinet, IEEE TAC
41(3), 1996, for the regions; Boyd et al., "LMIs in System and Control Theory", 1994, sec. 6.1.3,
for the invariant ellipsoid):

* decay rate ``alpha``:          ``W + W^T + 2 alpha X < 0``
* disk ``|s| <= r``:             ``[[-r X, W], [W^T, -r X]] < 0``
* sector, damping >= cos(theta): ``[[sin(th)(W + W^T), cos(th)(W - W^T)], [cos(th)(W^T - W),
  sin(th)(W + W^T)]] < 0``
* invariant ellipsoid ``{e : e^T X^-1 e <= 1}`` for every ``|g_i| <= 1`` (S-procedure with one
  multiplier per input, ``sum mu = a``): ``[[W + W^T + a X, D], [D^T, -diag(mu)]] <= 0``

and minimise ``c^T X c``, the square of the certified ultimate bound on the output ``c^T e``
(link-angle or spring-torque error), with a line search over ``a``. ``P = X^-1`` then satisfies
Eq. (18), ``(Lambda - beta K)^T P + P (Lambda - beta K) = -Q`` with ``Q > 0``.

Conditioning. (1) With ``K = a_c + K0`` the closed loop is ``S - e4 K0`` (S the shift matrix):
the LMIs are solved for K0 on the plant-free integrator chain. (2) The Brunovsky coordinates
are badly scaled (components differ by powers of the bandwidth), so the problem is solved for
``xi = diag(s) xi'`` with ``s = diag(1, w, w^2, w^3) d`` and time ``tau = w t`` (``w`` = the
largest allowed natural frequency; ``d`` a balancing from the reachable set of a reference
loop), giving ``K0 = s4 w K' diag(s)^-1`` and ``X = n^2 diag(s) X' diag(s)``, where ``D`` was
normalised by ``n`` (the ellipsoid scales with it). (3) The region is shrunk and D inflated by
REGION_MARGIN. Every certificate is then re-checked with numpy from K, X and mu alone,
independently of the solver's status, in coordinates of X's own Jacobi scaling (a congruence
and a time scaling, which preserve definiteness), and the closed-loop eigenvalues are checked
in the original coordinates too (``certificate.recheck``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from seadesign.design.certificate import Certificate, recheck, region_lmis
from seadesign.errors import DesignError
from seadesign.spec.spec import DesignRegion

Array = NDArray[np.float64]

#: Margin imposed on every strict LMI in scaled coordinates (cvxpy has no strict inequalities).
#: Clarabel's feasibility tolerance is 1e-8, so 1e-6 is a margin the solver cannot fake.
LMI_MARGIN = 1e-6
#: Line search over the S-procedure multiplier a (scaled units): coarse geometric grid, then
#: golden-section refinement in the bracket around the best point.
A_GRID = tuple(np.geomspace(1e-3, 2.0, 9))
GOLDEN_STEPS = 7
#: A coarser line search (grid, golden-section steps) for screening many candidate regions
#: (``synth --adjust``'s search, ``design.acceptance``): a third of the solves, the bound a few
#: per cent above the full search's; what is written is always designed with the full one.
SCREENING = (tuple(np.geomspace(1e-3, 2.0, 4)), 2)
#: The LMIs are solved on the spec's region shrunk by this relative amount (decay rate up,
#: radius and sector angle down) and with the disturbance map inflated by it, so that the
#: solutions, which sit on the boundary of what they are asked, meet the spec's own region and
#: ellipsoid with a margin the independent re-check can see (without it, bound-minimising
#: solutions kept margins of ~1e-9, below the re-check's threshold).
REGION_MARGIN = 1e-3
#: Solver statuses whose point is examined; it counts only if it then re-checks independently.
ACCEPTED = ("optimal", "optimal_inaccurate")


@dataclass(frozen=True)
class Synthesis:
    """K, P, Q of Eq. (18) with the certified ultimate bound and the re-checked certificate."""

    K: Array
    P: Array
    Q: Array
    X: Array
    closed_loop_poles: tuple[complex, ...]
    output: Array  # c, the row whose ultimate bound was minimised
    output_bound: float  # sup |c^T e| after transients (physical units)
    component_bounds: Array  # sup |e_i|
    feedback_bound: float  # sup |K e| (N m)
    multiplier: float  # a of the S-procedure (1/s)
    multipliers: Array  # mu of the S-procedure (1/s, sum = a)
    scale_frequency: float
    certificate: Certificate
    solves: int = 0
    solver_status: tuple[str, ...] = field(default=())


def _sym(M: cp.Expression) -> cp.Expression:
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class _Scaled:
    """The problem in scaled coordinates ``xi = diag(s) xi'``, time ``tau = w t``.

    ``A' = diag(s)^-1 Lambda diag(s) / w``, ``b' = e4`` (input scaled by ``s4 w``),
    ``D' = diag(s)^-1 D / (w n)`` with unit norm, ``c' = diag(s) c`` normalised.
    """

    A: Array
    D: Array
    n: float  # norm removed from D' (0 when no disturbance bound is given)
    c: Array
    alpha: float
    theta: float
    s: Array
    w: float

    @property
    def b(self) -> Array:
        return np.eye(4)[:, 3]

    def gain(self, Kp: Array) -> Array:
        """Physical K from the scaled gain: ``K = s4 w K' diag(s)^-1``."""
        return np.asarray(self.s[3] * self.w * Kp.reshape(4) / self.s, dtype=np.float64)

    def ellipsoid(self, Xp: Array) -> Array:
        """Physical X from the scaled one: ``X = n^2 diag(s) X' diag(s)``."""
        X = (self.n**2 if self.n > 0 else 1.0) * (self.s[:, None] * Xp * self.s[None, :])
        return np.asarray(0.5 * (X + X.T), dtype=np.float64)


def _reference_gain(A: Array, omega: float) -> Array:
    """Gain placing the scaled error poles at ``(s + omega)^4`` (notes, section 1)."""
    coeffs = np.array([omega**4, 4 * omega**3, 6 * omega**2, 4 * omega])
    return np.asarray(coeffs + A[3], dtype=np.float64)


def _scaled_problem(Lambda: Array, D: Array, c: Array, region: DesignRegion) -> _Scaled:
    """Frequency scaling (powers of w) followed by a balancing from a reference design.

    The second, diagonal scaling equalises the components of the reachable set of a reference
    closed loop (poles at the geometric mean of the decay rate and the disk radius), so that the
    ellipsoid the solver works with is within a few decades of a sphere.
    """
    w = region.max_natural_frequency
    s = np.array([1.0, w, w**2, w**3])
    A1 = (Lambda * s[None, :] / s[:, None]) / w
    D1 = D / s[:, None] / w
    if float(np.linalg.norm(D1)) == 0.0:
        # No disturbance bound given: shape the ellipsoid for a unit matched-channel disturbance.
        D1 = np.eye(4)[:, 3:4]
        zero = True
    else:
        zero = False
    omega0 = math.sqrt(region.decay_rate / w)
    Acl = A1 - np.outer(np.eye(4)[:, 3], _reference_gain(A1, omega0))
    Xref = scipy.linalg.solve_continuous_lyapunov(Acl, -D1 @ D1.T)
    d = np.sqrt(np.maximum(np.diag(Xref), 1e-300))
    d = d / d[0]
    s2 = s * d
    A = (Lambda * s2[None, :] / s2[:, None]) / w
    # Input scaling keeps b' = e4: nu = s2[3] w nu'.
    Ds = (D if not zero else np.eye(4)[:, 3:4] * s[3] * w) / s2[:, None] / w
    n = float(np.linalg.norm(Ds, 2))
    cs = s2 * c
    cn = float(np.linalg.norm(cs))
    return _Scaled(
        A=A,
        D=Ds / n,
        n=0.0 if zero else n,
        c=cs / cn if cn > 0 else cs,
        alpha=region.decay_rate / w,
        theta=math.acos(region.min_damping),
        s=s2,
        w=w,
    )


def diagnose_region(Lambda: Array, region: DesignRegion) -> tuple[bool, str]:
    """Can the pole region be met with a common Lyapunov matrix? If not, which constraint to relax.

    Solves the feasibility form (``min t`` s.t. each region LMI ``<= t I``, ``trace X = 1``,
    ``X > 0``; the LMIs are homogeneous in X, so the trace only fixes the scale): feasible
    iff ``t < -LMI_MARGIN``. On failure, drops each constraint in turn and names those whose
    removal restores feasibility.
    """
    sc = _scaled_problem(Lambda, np.zeros((4, 1)), np.zeros(4), region)
    A, b = sc.A, sc.b

    def feasible(active: tuple[str, ...]) -> bool:
        X = cp.Variable((4, 4), symmetric=True)
        Y = cp.Variable((1, 4))
        t = cp.Variable()
        W = A @ X - b[:, None] @ Y
        blocks = region_lmis(W, X, sc.alpha, sc.theta, cp.bmat)
        cons = [X >> LMI_MARGIN * np.eye(4), cp.trace(X) == 1.0]
        for name in active:
            B = blocks[name]
            cons.append(_sym(B) << t * np.eye(B.shape[0]))
        prob = cp.Problem(cp.Minimize(t), cons)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return False
        return prob.status in ACCEPTED and t.value is not None and float(t.value) < -LMI_MARGIN

    names = ("decay", "disk", "sector")
    if feasible(names):
        return True, ""
    fields = {
        "decay": f"design.decay_rate ({region.decay_rate:.8g} rad/s)",
        "disk": f"design.max_natural_frequency ({region.max_natural_frequency:.8g} rad/s)",
        "sector": f"design.min_damping ({region.min_damping:.8g})",
    }
    culprits = [n for n in names if feasible(tuple(m for m in names if m != n))]
    hint = ""
    if region.decay_rate >= region.max_natural_frequency:
        hint = (
            " (no pole can have Re <= -decay_rate and |s| <= max_natural_frequency when "
            "decay_rate >= max_natural_frequency)"
        )
    if culprits:
        return False, "relax " + " or ".join(fields[n] for n in culprits) + hint
    return False, "relax at least two of " + ", ".join(fields.values()) + hint


@dataclass(frozen=True)
class _Candidate:
    """A solver result at one value of a, mapped to physical units and re-checked."""

    bound: float  # sup |c^T e| (inf if not certified)
    K: Array
    X: Array
    mu: Array
    a: float
    certificate: Certificate | None
    P: Array
    Q: Array
    poles: tuple[complex, ...]


def _line_search(
    sc: _Scaled,
    certify: Callable[[Array, Array, Array, float], _Candidate | None],
    grid_a: tuple[float, ...] = A_GRID,
    golden_steps: int = GOLDEN_STEPS,
) -> tuple[_Candidate | None, int, list[str]]:
    """Minimise the certified bound over the region and the invariant-ellipsoid LMI.

    For each multiplier a (scaled) the LMI problem is solved (a is a cvxpy Parameter, so the
    problem is compiled once); results marked optimal or optimal_inaccurate are mapped back and
    re-checked by ``certify``, and only those that pass count. Coarse geometric grid in a, then
    golden-section refinement around the best certified point.
    """
    X = cp.Variable((4, 4), symmetric=True)
    Y = cp.Variable((1, 4))
    m = sc.D.shape[1]
    mu = cp.Variable(m, nonneg=True)
    a = cp.Parameter(nonneg=True)
    W = sc.A @ X - sc.b[:, None] @ Y
    blocks = region_lmis(W, X, sc.alpha, sc.theta, cp.bmat)
    ell = cp.bmat([[W + W.T + a * X, sc.D], [sc.D.T, -cp.diag(mu)]])
    eps = LMI_MARGIN
    cons = [X >> eps * np.eye(4), cp.sum(mu) == a, _sym(ell) << -eps * np.eye(4 + m)]
    cons += [_sym(B) << -eps * np.eye(B.shape[0]) for B in blocks.values()]
    prob = cp.Problem(cp.Minimize(cp.trace(np.outer(sc.c, sc.c) @ X)), cons)
    statuses: list[str] = []
    results: dict[float, _Candidate | None] = {}

    def value(av: float) -> float:
        if av not in results:
            a.value = av
            try:
                with warnings.catch_warnings():  # "inaccurate" points are re-checked anyway
                    warnings.simplefilter("ignore", UserWarning)
                    prob.solve(solver=cp.CLARABEL)
                status = str(prob.status)
            except cp.error.SolverError:
                status = "solver_error"
            statuses.append(status)
            cand = None
            if status in ACCEPTED and X.value is not None and Y.value is not None:
                cand = certify(np.array(X.value), np.array(Y.value), np.array(mu.value), av)
            results[av] = cand
        c = results[av]
        return c.bound if c is not None else math.inf

    grid = list(grid_a)
    vals = [value(av) for av in grid]
    i = int(np.argmin(vals))
    if math.isfinite(vals[i]):
        # Golden-section search in log(a) on the bracket around the best grid point.
        g = (math.sqrt(5.0) - 1.0) / 2.0
        x0, x1 = math.log(grid[max(i - 1, 0)]), math.log(grid[min(i + 1, len(grid) - 1)])
        p, q = x1 - g * (x1 - x0), x0 + g * (x1 - x0)
        fp, fq = value(math.exp(p)), value(math.exp(q))
        for _ in range(golden_steps):
            if fp <= fq:
                x1, q, fq = q, p, fp
                p = x1 - g * (x1 - x0)
                fp = value(math.exp(p))
            else:
                x0, p, fp = p, q, fq
                q = x0 + g * (x1 - x0)
                fq = value(math.exp(q))
    certified = [c for c in results.values() if c is not None]
    best = min(certified, key=lambda c: c.bound) if certified else None
    return best, len(statuses), statuses


def _shrunk(region: DesignRegion, m: float) -> DesignRegion:
    theta = math.acos(region.min_damping) * (1.0 - m)
    return DesignRegion(
        decay_rate=region.decay_rate * (1.0 + m),
        min_damping=math.cos(theta),
        max_natural_frequency=region.max_natural_frequency * (1.0 - m),
    )


def synthesise(
    joint: str,
    Lambda: Array,
    beta: Array,
    D: Array,
    c: Array,
    region: DesignRegion,
    screening: bool = False,
) -> Synthesis:
    """K and P for the error system ``e' = (Lambda - beta K) e + D g`` in the given region.

    Minimises the certified ultimate bound on ``|c^T e|`` (``screening``: with the coarser
    line search ``SCREENING``). When no solution re-checks, the region alone is tested
    (``diagnose_region``) and DesignError names the constraint to relax.
    """
    # With K = a_c + K0 the closed loop is Lambda - beta K = S - e4 K0, S the shift matrix
    # (Lambda's last row is a_c, beta = e4): the LMIs are solved for K0 on the plant-free chain,
    # whose data are O(1) after scaling however stiff or slow the joint is.
    a_c = np.asarray(Lambda[3], dtype=np.float64)
    shift = np.eye(4, k=1)
    sc = _scaled_problem(shift, D * (1.0 + REGION_MARGIN), c, _shrunk(region, REGION_MARGIN))
    has_d = sc.n > 0
    D_check = D if has_d else np.zeros_like(D)
    failures: list[str] = []

    def certify(Xs: Array, Ys: Array, mu: Array, a_s: float) -> _Candidate | None:
        K = a_c + sc.gain(Ys @ np.linalg.inv(Xs))
        X = sc.ellipsoid(Xs)
        mu_phys = mu * sc.w
        cert, P, Q, poles = recheck(Lambda, beta, K, X, D_check, mu_phys, region)
        if not cert.passed:
            failures.extend(cert.failures)
            return None
        bound = math.sqrt(max(float(c @ X @ c), 0.0)) if has_d else 0.0
        return _Candidate(bound, K, X, mu_phys, a_s * sc.w, cert, P, Q, poles)

    best, solves, statuses = _line_search(sc, certify, *(SCREENING if screening else ()))
    if best is None or best.certificate is None:
        ok, diagnosis = diagnose_region(shift, region)
        if not ok:
            raise DesignError(joint, "the pole region cannot be met", diagnosis)
        detail = ", ".join(sorted(set(statuses)))
        if failures:
            detail += "; re-check failures: " + "; ".join(sorted(set(failures))[:3])
        raise DesignError(
            joint,
            f"no certified invariant ellipsoid found in the pole region (solver: {detail})",
            "widen the region: lower design.decay_rate or design.min_damping, or raise "
            "design.max_natural_frequency",
        )
    X, K = best.X, best.K
    comps = np.sqrt(np.maximum(np.diag(X), 0.0)) if has_d else np.zeros(4)
    fb = math.sqrt(max(float(K @ X @ K), 0.0)) if has_d else 0.0
    return Synthesis(
        K=K,
        P=best.P,
        Q=best.Q,
        X=X,
        closed_loop_poles=best.poles,
        output=c,
        output_bound=best.bound,
        component_bounds=comps,
        feedback_bound=fb,
        multiplier=best.a,
        multipliers=best.mu,
        scale_frequency=sc.w,
        certificate=best.certificate,
        solves=solves,
        solver_status=tuple(sorted(set(statuses))),
    )
