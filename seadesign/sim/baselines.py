"""Conventional baseline controllers, tuned to the proposed controller's bandwidth: PID, PD + DOb.

Both implement the ``Controller`` protocol of ``results.py`` joint by joint. Per joint the
controlled output ``y`` and its rate are the link angle ``qm`` and ``qm'`` (position joints, rad)
or the spring torque ``tau_s = k_n (qJ - qm)`` and ``tau_s' = k_n (qJ' - qm')`` (force joints,
N m); ``e = r0 - y`` with ``r0, r1`` the reference and its first derivative. Derivative terms
act on the *measured* rate, so nothing is differentiated numerically.

* ``PidController`` (``"pid"``)::

      u = sat(Kp e + Ki int(e) dt + Kd (r1 - y'))

  Integrator: backward Euler, ``I_k = I_{k-1} + T e_k``. Anti-windup by *conditional
  integration* (clamping): the sample's integration is discarded when the output saturates and
  ``e_k`` has the sign of the unsaturated output (integrating would drive it further into the
  limit). ``reset`` presets the integral term to the spring torque ``k_n (qJ - qm)`` the motor
  must supply to hold the measured deflection, so a controller switched on at rest does not jump.

* ``DobPdController`` (``"dob"``): a first-order DOb on the motor side only (the matched
  channel) cancelling its estimate, plus a PD::

      u = sat(Kp e + Kd (r1 - y') + tau_hat),
      tau_hat = Q(s) [u - J_n qJ'' - b_Jn qJ' - tau_s],   Q(s) = g / (s + g),

  i.e. ``tau_hat`` estimates ``tau_mtc`` of Eq. (7) (the usual bracket written the other way,
  ``J_n qJ'' + b_Jn qJ' + tau_s - u``, is ``-tau_mtc``, whose estimate would be subtracted).
  Pseudo-velocity form, no differentiation::

      z' = -g z + g (u - tau_s + (g J_n - b_Jn) qJ'),   tau_hat = z - g J_n qJ'.

  ``g`` is the joint's observer bandwidth (explicit poles: the smallest ``|pole|``). The DOb is
  fed the *applied* (saturated) torque, so saturation does not wind it up. The link equation
  is not observed, so a link-side (mismatched) disturbance is not rejected: a constant one
  leaves the static error ``tau_mmtc / Kp`` on the link angle.

Discretisation at the sample time ``T``: the PID integrator by backward Euler (above); the DOb's
filter exactly, as the proposed controller's DOb (``controller.foh_discretise``: measured state
linear between samples, applied torque held), so that the comparison isolates the structure of
the observer, not the quality of its discretisation. Non-finite input: as ``ProposedController``,
a joint whose measurement or reference is not finite keeps its state, holds its last output and
is flagged ``FLAG_NONFINITE``; a clipped output is flagged ``FLAG_SATURATED``.

Tuning ("comparable closed-loop bandwidth"), per joint, on the nominal continuous model: see
``BaselineTuning`` and ``tune``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np
import numpy.polynomial.polynomial as npoly
from numpy.typing import NDArray

from seadesign.design.analysis import (
    BANDWIDTH_DROP,
    BODE_POINTS,
    LoopModels,
    StateSpaceData,
    margins,
)
from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED, foh_discretise
from seadesign.design.pipeline import JointDesign
from seadesign.spec.spec import Mode, ObserverSpec

Array = NDArray[np.float64]
Kind = Literal["pid", "dob"]

#: Admissible loops keep at least this phase margin at the plant input (the smallest over all
#: gain crossovers, as ``analysis.margins`` reports it).
MIN_PHASE_MARGIN_DEG = 30.0
#: ... and at least this delay margin, in sample times. The continuous tuning must not pick a
#: loop the sampled implementation cannot carry: the hold alone delays by T/2, and the proposed
#: bench designs have 1.1-1.3 T. Without it the force-mode PD's tuning (whose static gain only
#: grows with the gain) would take the largest gain scanned, crossing over near Nyquist.
MIN_DELAY_MARGIN_SAMPLES = 1.0
#: Derivative weights tried (the ``alpha`` of the family, 1 = the textbook pole placement). A
#: derivative on the *link* velocity (position joints) is non-collocated and pumps energy into
#: the lightly damped spring mode, so the tuning must be allowed to back it off, down to none.
DERIVATIVE_WEIGHTS = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.0)
#: Design frequencies scanned, relative to the target bandwidth, and how many (log-spaced; a
#: ratio of 1.2 between neighbours, fine enough not to step over a feasible interval).
SCAN_LOW_FACTOR = 1e-3
SCAN_HIGH_FACTOR = 10.0
SCAN_POINTS = 51
#: Bisection on log(W) stops when the bracket is this narrow (relative); the bandwidth is then
#: within about the same relative distance of the target.
BISECTION_RTOL = 1e-6
#: The tuned bandwidth counts as "reached" within this relative distance of the target.
BANDWIDTH_RTOL = 1e-3
#: A closed-loop pole with Re > -STABILITY_TOL * omega_s (omega_s: the joint's spring resonance)
#: counts as unstable: roots of the scaled characteristic polynomial are good to ~1e-12.
STABILITY_TOL = 1e-9
#: A root x = omega^2 of the crossing polynomial counts as real if |Im x| <= this * |x|: simple
#: real roots come out with ~1e-12, a double one (a resonance peak just touching 0 dB) splits
#: into a pair ~sqrt(eps) = 1e-8 off the axis, which must still count as a crossing.
REAL_ROOT_TOL = 1e-7


@dataclass(frozen=True)
class BaselineTuning:
    """The tuned gains of one joint's baseline and what they achieve on the nominal model.

    How the tuning works (``tune``), with ``J, bJ, k, m, bm`` the nominal parameters:

    1. Nominal plant (Eq. 7 without disturbance), from ``u`` to the controlled output::

           Delta1(s) = J m s^3 + (J bm + bJ m) s^2 + (k (J + m) + bJ bm) s + k (bJ + bm)
           position: P(s) = k / (s Delta1(s)),   force: P(s) = k (m s + bm) / Delta1(s)

       (force joints: the common position of the free joint is unobservable from tau_s and is
       dropped; it stays a closed-loop pole at 0 that no torque controller can move).
    2. A family in one design frequency ``W`` (and a derivative weight ``alpha``): pole placement
       on a low-order design model ``a2 s^2 + a1 s + a0`` with input gain ``c`` - position: the
       whole joint as one rigid body, ``(J + m) s^2 + (bJ + bm) s``, ``c = 1``; force: the motor
       against the spring with the link held, ``J s^2 + bJ s + k``, ``c = k``::

           PID, closed loop (s + W)^3:  Kp = (3 a2 W^2 - a0) / c,  Ki = a2 W^3 / c,
                                        Kd = alpha (3 a2 W - a1) / c
           PD,  closed loop (s + W)^2:  Kp = (a2 W^2 - a0) / c,   Kd = alpha (2 a2 W - a1) / c

       each clipped at 0. The design model only fixes the gains' ratios; everything below is
       evaluated on the full nominal plant.
    3. Admissible: the nominal closed loop is stable, the phase margin at the plant input is
       >= MIN_PHASE_MARGIN_DEG (the smallest over all gain crossovers) and the delay margin is
       >= MIN_DELAY_MARGIN_SAMPLES sample times. Loop at the plant input (the DOb fed the
       commanded torque, as in ``analysis``)::

           PID: L = (Kd s^2 + Kp s + Ki) / s * P
           DOb: L = g / s + (s + g) / s * (Kp + Kd s) P

       (nominally the motor equation holds exactly, so the DOb adds the integrator g/s).
    4. Bandwidth: the closed loop from the reference ``r0`` to the controlled output with the
       reference's derivative *not* fed forward (``analysis``'s feedback bandwidth)::

           PID: T = (Kp s + Ki) P / (s + (Kd s^2 + Kp s + Ki) P)
           DOb: T = Kp P / (1 + (Kp + Kd s) P)     (the nominal DOb cancels out of T)

       ``bandwidth`` is the first frequency, on ``BODE_POINTS`` log-spaced frequencies from
       ``min(analysis low end, SCAN_LOW_FACTOR * target)`` to the analysis high end, at which
       ``|T|`` falls below ``1/sqrt(2)`` (log-log interpolated; inf if it never does). It is
       referred to the *ideal* unit gain, which is ``analysis``'s ``|T(w_low)|``-referred
       definition whenever ``|T(w_low)| = 1`` (the proposed loops, every PID, a position PD);
       a loop that is more than 3 dB short at DC (``static_gain = |T(0)|``) or at the lowest
       frequency has bandwidth 0. That is the force-mode PD on a free link, whose static gain
       is ``Kp bm / (bJ + bm + Kp bm)`` and whose ``|T|`` *rises* from there: referred to its
       own low-frequency gain it would show a meaningless bandwidth above the spring mode.
    5. Search: for each ``alpha`` in DERIVATIVE_WEIGHTS, ``W`` is scanned over SCAN_POINTS
       log-spaced values in ``[SCAN_LOW_FACTOR, SCAN_HIGH_FACTOR] * target`` and, where two
       admissible neighbours bracket the target, bisected on ``log W`` to the target. Among the
       ``alpha`` that reach it the largest phase margin wins (then the larger ``alpha``). If none
       does, the target is unattainable in the family: the admissible point with the highest
       bandwidth (then static gain, then phase margin) is taken, pushed by bisection to the
       admissibility boundary above it, and ``reached`` is False. The DOb's ``g`` is the spec's,
       not tuned (nominally it leaves T unchanged and only shapes L).

    The search uses exact polynomial arithmetic (characteristic roots; gain crossovers as the
    real roots of ``|N(jw)|^2 - |D(jw)|^2`` in ``w^2``). The numbers recorded here are then
    recomputed on state-space models with python-control (``analysis.margins`` for the phase
    and delay margins, the frequency response for the bandwidth, the eigenvalues for the poles).

    Units: position joints Kp N m/rad, Ki N m/(rad s), Kd N m s/rad; force joints Kp 1, Ki 1/s,
    Kd s.
    """

    joint: str
    mode: Mode
    controller: str  # "pid" | "dob"
    kp: float
    ki: float  # 0 for the DOb baseline
    kd: float
    design_frequency: float  # W, rad/s
    derivative_weight: float  # alpha
    observer_bandwidth: float  # g, rad/s (nan for the PID)
    target_bandwidth: float  # rad/s, the proposed controller's feedback bandwidth
    bandwidth: float  # rad/s, achieved (see 4.)
    static_gain: float  # T(0)
    phase_margin_deg: float
    gain_crossover: float  # rad/s, where the smallest phase margin is
    delay_margin: float  # s
    closed_poles: tuple[complex, ...]  # nominal closed loop, state space (force: incl. the 0)
    reached: bool  # bandwidth within BANDWIDTH_RTOL of the target


# ---------------------------------------------------------------------------------------------
# Nominal plant and the polynomial evaluation used by the search
# ---------------------------------------------------------------------------------------------


def _mul(a: Array | list[float], b: Array | list[float]) -> Array:
    """Product of two polynomials (coefficient arrays, lowest power first)."""
    return np.asarray(np.convolve(a, b), dtype=np.float64)


def _add(a: Array, b: Array) -> Array:
    out = np.zeros(max(a.size, b.size))
    out[: a.size] += a
    out[: b.size] += b
    return out


def _roots(p: Array) -> NDArray[np.complex128]:
    """Roots of a polynomial given lowest power first."""
    return np.asarray(np.roots(p[::-1]), dtype=np.complex128)


@dataclass(frozen=True)
class _Plant:
    """``P = num / den`` (coefficients lowest power first) and the design model of the family."""

    num: Array
    den: Array
    a2: float
    a1: float
    a0: float
    c: float
    scale: float  # rad/s, the free joint's spring resonance sqrt(k (J + m) / (J m))


def _nominal_plant(jd: JointDesign) -> _Plant:
    J, bJ, k, m, bm = jd.model.parameters.as_tuple()
    delta1 = np.array([k * (bJ + bm), k * (J + m) + bJ * bm, J * bm + bJ * m, J * m])
    scale = math.sqrt(k * (J + m) / (J * m))
    if jd.spec.mode is Mode.POSITION:
        den = _mul([0.0, 1.0], delta1)
        return _Plant(np.array([k]), den, J + m, bJ + bm, 0.0, 1.0, scale)
    return _Plant(np.array([k * bm, k * m]), delta1, J, bJ, k, k, scale)


def _gains(kind: Kind, plant: _Plant, W: float, alpha: float) -> tuple[float, float, float]:
    """(Kp, Ki, Kd) of the family at design frequency W and derivative weight alpha."""
    a2, a1, a0, c = plant.a2, plant.a1, plant.a0, plant.c
    if kind == "pid":
        kp, ki, kd = (3 * a2 * W**2 - a0) / c, a2 * W**3 / c, (3 * a2 * W - a1) / c
    else:
        kp, ki, kd = (a2 * W**2 - a0) / c, 0.0, (2 * a2 * W - a1) / c
    return max(kp, 0.0), max(ki, 0.0), alpha * max(kd, 0.0)


@dataclass(frozen=True)
class _Point:
    """One gain set evaluated on the nominal plant."""

    W: float
    alpha: float
    gains: tuple[float, float, float]
    stable: bool
    phase_margin: float
    delay_margin: float
    bandwidth: float
    static_gain: float

    def admissible(self, sample_time: float) -> bool:
        return (
            self.stable
            and self.phase_margin >= MIN_PHASE_MARGIN_DEG
            and self.delay_margin >= MIN_DELAY_MARGIN_SAMPLES * sample_time
        )

    def rank(self) -> tuple[float, float, float]:
        """Order of preference when the target is out of reach."""
        return (self.bandwidth, self.static_gain, self.phase_margin)


@dataclass(frozen=True)
class _Polys:
    loop_num: Array
    loop_den: Array
    char: Array
    t_num: Array


def _polys(kind: Kind, plant: _Plant, g: float, gains: tuple[float, float, float]) -> _Polys:
    """Loop at the plant input, characteristic polynomial and numerator of T (see the class)."""
    kp, ki, kd = gains
    if kind == "pid":
        nc, dc, nr = np.array([ki, kp, kd]), np.array([0.0, 1.0]), np.array([ki, kp])
    else:
        nc, dc, nr = np.array([kp, kd]), np.array([1.0]), np.array([kp])
    nl, dl = _mul(nc, plant.num), _mul(dc, plant.den)
    char = _add(dl, nl)
    if kind == "dob":
        nl, dl = _add(g * dl, _mul([g, 1.0], nl)), _mul([0.0, 1.0], dl)
    return _Polys(nl, dl, char, _mul(nr, plant.num))


def _scaled(p: Array, scale: float) -> Array:
    """Coefficients of p(scale * s)."""
    return np.asarray(p * scale ** np.arange(p.size), dtype=np.float64)


def _magnitude_squared(p: Array) -> Array:
    """Coefficients in x = w^2 of |p(j w)|^2 (p real, lowest power first)."""
    pj = p * (1j) ** np.arange(p.size)
    sq = np.convolve(pj, np.conj(pj)).real
    return np.asarray(sq[::2], dtype=np.float64)


def _crossovers(num: Array, den: Array, scale: float) -> Array:
    """Frequencies w > 0 with |num(jw)| = |den(jw)|, from the real roots of a polynomial in w^2."""
    q = _add(_magnitude_squared(_scaled(num, scale)), -_magnitude_squared(_scaled(den, scale)))
    q = np.trim_zeros(q / np.max(np.abs(q)), "b")
    if q.size < 2:
        return np.zeros(0)
    x = _roots(q)
    real = x[(np.abs(x.imag) <= REAL_ROOT_TOL * np.abs(x)) & (x.real > 0)].real
    return np.asarray(np.sort(np.sqrt(real)) * scale, dtype=np.float64)


def _phase_and_delay(num: Array, den: Array, scale: float) -> tuple[float, float, float]:
    """(smallest phase margin in degrees, its crossover, delay margin) as ``analysis`` does."""
    wc = _crossovers(num, den, scale)
    if wc.size == 0:
        return math.inf, math.nan, math.inf
    L = npoly.polyval(1j * wc, num) / npoly.polyval(1j * wc, den)
    pm = np.remainder(np.angle(L, deg=True), 360.0) - 180.0
    delay = float(np.min(np.radians(np.remainder(pm, 360.0)) / wc))
    j = int(np.argmin(pm))
    return float(pm[j]), float(wc[j]), delay


def _bandwidth(magnitude: Array, w: Array, static_gain: float) -> float:
    """First frequency where ``magnitude`` falls below BANDWIDTH_DROP (see the class, 4.)."""
    drop = BANDWIDTH_DROP
    if static_gain < drop or magnitude[0] < drop:
        return 0.0
    below = np.nonzero(magnitude < drop)[0]
    if not below.size:
        return math.inf
    k = int(below[0])
    x0, x1 = math.log(w[k - 1]), math.log(w[k])
    y0, y1 = math.log(magnitude[k - 1]), math.log(magnitude[k])
    return math.exp(x0 + (math.log(drop) - y0) * (x1 - x0) / (y1 - y0))


def _evaluate(kind: Kind, plant: _Plant, g: float, W: float, alpha: float, w: Array) -> _Point:
    gains = _gains(kind, plant, W, alpha)
    p = _polys(kind, plant, g, gains)
    roots = _roots(_scaled(p.char, plant.scale))
    stable = bool(np.all(roots.real < -STABILITY_TOL))
    static = float(abs(p.t_num[0] / p.char[0])) if p.char[0] != 0.0 else math.inf
    if not stable:
        return _Point(W, alpha, gains, False, -math.inf, 0.0, 0.0, static)
    pm, _, delay = _phase_and_delay(p.loop_num, p.loop_den, plant.scale)
    T = np.abs(npoly.polyval(1j * w, p.t_num) / npoly.polyval(1j * w, p.char))
    return _Point(W, alpha, gains, True, pm, delay, _bandwidth(T, w, static), static)


# ---------------------------------------------------------------------------------------------
# Search
# ---------------------------------------------------------------------------------------------


def _bisect(
    lo: _Point, hi: _Point, better: bool, target: float, ev: _Evaluator, sample_time: float
) -> _Point:
    """Bisect log W between admissible ``lo`` and ``hi``.

    ``better=False``: ``hi`` is admissible and bracket the target (``lo.bandwidth < target <=
    hi.bandwidth``); converge onto the target. ``better=True``: ``hi`` is inadmissible; push
    ``lo`` to the admissibility boundary.
    """
    while hi.W / lo.W > 1.0 + BISECTION_RTOL:
        mid = ev(math.sqrt(lo.W * hi.W), lo.alpha)
        ok = mid.admissible(sample_time)
        if better:
            lo, hi = (mid, hi) if ok and mid.rank() >= lo.rank() else (lo, mid)
        elif not ok:
            hi = mid  # a hole in the admissible set: settle below it
            better = True
        elif mid.bandwidth < target:
            lo = mid
        else:
            hi = mid
    if not better and abs(hi.bandwidth / target - 1.0) < abs(lo.bandwidth / target - 1.0):
        return hi
    return lo


class _Evaluator:
    def __init__(self, kind: Kind, plant: _Plant, g: float, w: Array) -> None:
        self.kind, self.plant, self.g, self.w = kind, plant, g, w

    def __call__(self, W: float, alpha: float) -> _Point:
        return _evaluate(self.kind, self.plant, self.g, W, alpha, self.w)


def _search_family(
    ev: _Evaluator, alpha: float, target: float, sample_time: float
) -> tuple[_Point | None, bool]:
    """Best point of one alpha: (point, reached); None if nothing is admissible."""
    Ws = np.geomspace(SCAN_LOW_FACTOR * target, SCAN_HIGH_FACTOR * target, SCAN_POINTS)
    pts = [ev(float(W), alpha) for W in Ws]
    ok = [p.admissible(sample_time) for p in pts]
    for i in range(len(pts) - 1):
        if ok[i] and ok[i + 1] and pts[i].bandwidth < target <= pts[i + 1].bandwidth:
            p = _bisect(pts[i], pts[i + 1], False, target, ev, sample_time)
            if abs(p.bandwidth / target - 1.0) <= BANDWIDTH_RTOL:
                return p, True
    cands = [i for i in range(len(pts)) if ok[i]]
    if not cands:
        return None, False
    i = max(cands, key=lambda j: pts[j].rank())
    best = pts[i]
    if i + 1 < len(pts) and not ok[i + 1]:
        best = _bisect(best, pts[i + 1], True, target, ev, sample_time)
    return best, False


def observer_bandwidth(obs: ObserverSpec) -> float:
    """g of the baseline DOb: the spec's binomial bandwidth, else the smallest |pole|."""
    return float(obs.bandwidth) if obs.bandwidth is not None else min(abs(p) for p in obs.poles)


def _frequencies(jd: JointDesign, target: float) -> Array:
    low = min(jd.analysis_range[0], SCAN_LOW_FACTOR * target)
    return np.geomspace(low, jd.analysis_range[1], BODE_POINTS)


def tune(jd: JointDesign, kind: Kind, sample_time: float) -> BaselineTuning:
    """Tune one joint's baseline to ``jd.margins.bandwidth`` (see ``BaselineTuning``)."""
    target = jd.margins.bandwidth
    if not (math.isfinite(target) and target > 0.0):
        raise ValueError(f"joint {jd.spec.name}: no finite target bandwidth ({target})")
    plant = _nominal_plant(jd)
    g = observer_bandwidth(jd.spec.observer) if kind == "dob" else math.nan
    w = _frequencies(jd, target)
    ev = _Evaluator(kind, plant, g, w)
    results = [_search_family(ev, a, target, sample_time) for a in DERIVATIVE_WEIGHTS]
    hits = [p for p, reached in results if reached and p is not None]
    if hits:  # largest phase margin, then the larger alpha (earlier in the list)
        best, reached = max(hits, key=lambda p: (p.phase_margin, p.alpha)), True
    else:
        found = [p for p, _ in results if p is not None]
        if not found:
            raise ValueError(
                f"joint {jd.spec.name}: no admissible {kind} gains in the tuning family"
            )
        best, reached = max(found, key=lambda p: (*p.rank(), p.alpha)), False
    return _verified(jd, kind, best, g, target, w, reached)


# ---------------------------------------------------------------------------------------------
# State-space models (python-control) for the recorded numbers
# ---------------------------------------------------------------------------------------------


def output_rows(jd: JointDesign) -> tuple[Array, Array]:
    """Rows ``c``, ``cd`` with ``y = c x`` and ``y' = cd x`` (controlled output and its rate)."""
    if jd.spec.mode is Mode.POSITION:
        return np.array([0.0, 0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])
    k = jd.model.parameters.stiffness
    return k * np.array([1.0, 0.0, -1.0, 0.0]), k * np.array([0.0, 1.0, 0.0, -1.0])


def _dob_rows(jd: JointDesign, g: float) -> tuple[Array, Array, float]:
    """(Bzx, Lx, Bzu) of the pseudo-velocity DOb: z' = -g z + Bzx x + Bzu u, tau_hat = z - Lx x."""
    J, bJ, k, _, _ = jd.model.parameters.as_tuple()
    Bzx = g * np.array([-k, g * J - bJ, k, 0.0])
    Lx = np.array([0.0, g * J, 0.0, 0.0])
    return Bzx, Lx, g


def controller_state_space(
    jd: JointDesign, kind: Kind, gains: tuple[float, float, float], g: float
) -> tuple[Array, Array, Array, Array, Array]:
    """Continuous controller ``q' = Ac q + Bc x + Br r0``, ``u = Cc q + Dc x + Dr r0``.

    Returns ``(Ac, Bc, Cc, Dc, [Br; Dr])``. PID: ``q = int(e)``; DOb: ``q = z`` with the
    commanded torque substituted (then ``z' = (Bzx - g Lx + g Dpd) x + g Kp r0``: the -g z of the
    filter cancels against the fed-back estimate).
    """
    kp, ki, kd = gains
    c, cd = output_rows(jd)
    Dpd = -(kp * c + kd * cd)
    if kind == "pid":
        return np.zeros((1, 1)), -c[None, :], np.array([[ki]]), Dpd[None, :], np.array([1.0, kp])
    Bzx, Lx, Bzu = _dob_rows(jd, g)
    Bc = Bzx - Bzu * Lx + Bzu * Dpd
    Dc = (Dpd - Lx)[None, :]
    return np.zeros((1, 1)), Bc[None, :], np.ones((1, 1)), Dc, np.array([Bzu * kp, kp])


def nominal_loops(
    jd: JointDesign, kind: Kind, gains: tuple[float, float, float], g: float
) -> tuple[control.StateSpace, control.StateSpace]:
    """(L, T): the loop at the plant input ``-C P`` and the closed loop r0 -> controlled output."""
    A, b = jd.model.A, jd.model.b
    Ac, Bc, Cc, Dc, rr = controller_state_space(jd, kind, gains, g)
    P = control.ss(A, b[:, None], np.eye(4), np.zeros((4, 1)))
    C = control.ss(Ac, Bc, Cc, Dc)
    L = -control.series(P, C)
    Acl = np.block([[A + np.outer(b, Dc[0]), b[:, None] @ Cc], [Bc, Ac]])
    Bcl = np.concatenate([b * rr[1], rr[:1]])[:, None]
    c, _ = output_rows(jd)
    T = control.ss(Acl, Bcl, np.concatenate([c, [0.0]])[None, :], np.zeros((1, 1)))
    return L, T


def _verified(
    jd: JointDesign, kind: Kind, p: _Point, g: float, target: float, w: Array, reached: bool
) -> BaselineTuning:
    L, T = nominal_loops(jd, kind, p.gains, g)

    def data(s: control.StateSpace) -> StateSpaceData:
        return StateSpaceData(np.asarray(s.A), np.asarray(s.B), np.asarray(s.C), np.asarray(s.D))

    poles = np.linalg.eigvals(np.asarray(T.A))
    ordered = tuple(complex(z) for z in sorted(poles, key=lambda z: (z.real, z.imag)))
    mg = margins(LoopModels(data(L), data(T), ordered), jd.spec.mode, float(w[0]), float(w[-1]))
    mag = np.abs(np.asarray(control.frequency_response(T, w).complex, dtype=complex).reshape(-1))
    bw = _bandwidth(mag, w, p.static_gain)
    kp, ki, kd = p.gains
    return BaselineTuning(
        joint=jd.spec.name,
        mode=jd.spec.mode,
        controller=kind,
        kp=kp,
        ki=ki,
        kd=kd,
        design_frequency=p.W,
        derivative_weight=p.alpha,
        observer_bandwidth=g,
        target_bandwidth=target,
        bandwidth=bw,
        static_gain=p.static_gain,
        phase_margin_deg=mg.phase_margin_deg,
        gain_crossover=mg.gain_crossover,
        delay_margin=mg.delay_margin,
        closed_poles=ordered,
        reached=reached and abs(bw / target - 1.0) <= BANDWIDTH_RTOL,
    )


# ---------------------------------------------------------------------------------------------
# Discrete controllers
# ---------------------------------------------------------------------------------------------


class _Baseline:
    """What both baselines share: per-joint rows, limits, flags and the non-finite guard."""

    name: str
    kind: Kind

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        if not designs:
            raise ValueError("no joints")
        if not sample_time > 0.0:
            raise ValueError(f"sample time must be positive, got {sample_time}")
        self.designs = tuple(designs)
        self.n_joints = n = len(designs)
        self.sample_time = float(sample_time)
        if tunings is None:
            tunings = [tune(jd, self.kind, sample_time) for jd in designs]
        if len(tunings) != n or any(t.controller != self.kind for t in tunings):
            raise ValueError(f"need one {self.kind} tuning per joint")
        self.tunings = tuple(tunings)
        rows = [output_rows(jd) for jd in designs]
        self._c = np.array([r[0] for r in rows])  # (n, 4)
        self._cd = np.array([r[1] for r in rows])
        self._kp = np.array([t.kp for t in tunings])
        self._ki = np.array([t.ki for t in tunings])
        self._kd = np.array([t.kd for t in tunings])
        self._umax = np.array([jd.spec.torque_limit for jd in designs])
        self._stiffness = np.array([jd.model.parameters.stiffness for jd in designs])
        self._u = np.zeros(n)
        self.flags = np.zeros(n, dtype=np.int32)

    def _split(self, y: Array, r: Array) -> tuple[Array, Array]:
        return y.reshape(self.n_joints, 4), r.reshape(self.n_joints, 5)

    def _pd(self, X: Array, R: Array) -> tuple[Array, Array]:
        """(e, r1 - y') per joint."""
        return R[:, 0] - np.sum(self._c * X, axis=1), R[:, 1] - np.sum(self._cd * X, axis=1)

    def _saturate(self, raw: Array) -> Array:
        u: Array = np.clip(raw, -self._umax, self._umax)
        self.flags = np.where(u != raw, FLAG_SATURATED, 0).astype(np.int32)
        return u

    def step(self, y: Array, r: Array) -> Array:
        """One sample; returns the saturated torques and sets ``flags`` per joint."""
        X, R = self._split(np.asarray(y, dtype=np.float64), np.asarray(r, dtype=np.float64))
        bad = np.asarray(~(np.isfinite(X).all(axis=1) & np.isfinite(R).all(axis=1)), dtype=bool)
        if not bad.any():
            self._u = self._advance(X, R)
            return self._u.copy()
        state = self._state()
        held = self._u.copy()
        X = np.where(bad[:, None], self._last_x(), X)
        R = np.where(bad[:, None], 0.0, R)
        u = self._advance(X, R)
        self._restore(state, bad)
        self._u = np.where(bad, held, u)
        self.flags = np.where(bad, FLAG_NONFINITE, self.flags).astype(np.int32)
        return self._u.copy()

    # Per-controller parts.
    def _advance(self, X: Array, R: Array) -> Array:
        raise NotImplementedError

    def _state(self) -> tuple[Array, ...]:
        raise NotImplementedError

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        raise NotImplementedError

    def _last_x(self) -> Array:
        raise NotImplementedError


class PidController(_Baseline):
    """Conventional PID per joint on the link angle or the spring torque (module docstring).

    ``tunings``: one ``BaselineTuning`` per joint (computed by ``tune`` unless given).
    """

    name = "pid"
    kind: Kind = "pid"

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        super().__init__(designs, sample_time, tunings)
        n = self.n_joints
        self._integral = np.zeros(n)  # int(e) dt per joint
        self._x = np.zeros((n, 4))

    def reset(self, y: Array) -> None:
        X = np.asarray(y, dtype=np.float64).reshape(self.n_joints, 4)
        tau_s = self._stiffness * (X[:, 0] - X[:, 2])
        self._integral = np.divide(tau_s, self._ki, out=np.zeros(self.n_joints), where=self._ki > 0)
        self._x = X.copy()
        self._u = np.zeros(self.n_joints)
        self.flags[:] = 0

    def _advance(self, X: Array, R: Array) -> Array:
        e, de = self._pd(X, R)
        integral = self._integral + self.sample_time * e
        raw = self._kp * e + self._ki * integral + self._kd * de
        windup = (np.abs(raw) > self._umax) & (np.sign(e) == np.sign(raw))
        integral = np.where(windup, self._integral, integral)
        raw = self._kp * e + self._ki * integral + self._kd * de
        self._integral, self._x = integral, X
        return self._saturate(raw)

    def _state(self) -> tuple[Array, ...]:
        return (self._integral.copy(), self._x.copy())

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        self._integral = np.where(bad, state[0], self._integral)
        self._x = np.where(bad[:, None], state[1], self._x)

    def _last_x(self) -> Array:
        return self._x

    def estimates(self) -> None:
        """A PID estimates no disturbance."""
        return None


class DobPdController(_Baseline):
    """Conventional DOb-based controller: matched-only first-order DOb plus PD (module doc).

    ``estimates()`` reports the DOb's ``tau_hat`` as the matched torque of each joint and zeros
    for the other five entries (its derivatives and the mismatched channel are neither
    estimated nor compensated).
    """

    name = "dob"
    kind: Kind = "dob"

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        super().__init__(designs, sample_time, tunings)
        n, T = self.n_joints, self.sample_time
        phi, g0, g1, gu = [], [], [], []
        lx = []
        for jd, t in zip(self.designs, self.tunings, strict=True):
            Bzx, Lx, Bzu = _dob_rows(jd, t.observer_bandwidth)
            Az = np.array([[-t.observer_bandwidth]])
            Phi, G0, G1, Gu = foh_discretise(Az, Bzx[None, :], T, np.array([[Bzu]]))
            phi.append(Phi[0, 0])
            g0.append(G0[0])
            g1.append(G1[0])
            gu.append(Gu[0, 0])
            lx.append(Lx)
        self._phi, self._gu = np.array(phi), np.array(gu)
        self._g0, self._g1, self._lx = np.array(g0), np.array(g1), np.array(lx)
        self._z = np.zeros(n)
        self._x = np.zeros((n, 4))
        self._tau_hat = np.zeros(n)
        self._first = True

    def reset(self, y: Array) -> None:
        X = np.asarray(y, dtype=np.float64).reshape(self.n_joints, 4)
        self._tau_hat = np.zeros(self.n_joints)
        self._z = np.sum(self._lx * X, axis=1)
        self._x = X.copy()
        self._u = np.zeros(self.n_joints)
        self._first = True
        self.flags[:] = 0

    def _advance(self, X: Array, R: Array) -> Array:
        if self._first:  # no previous interval to integrate over
            self._first = False
        else:
            self._z = (
                self._phi * self._z
                + np.sum(self._g0 * self._x, axis=1)
                + np.sum(self._g1 * X, axis=1)
                + self._gu * self._u
            )
        self._tau_hat = self._z - np.sum(self._lx * X, axis=1)
        self._x = X
        e, de = self._pd(X, R)
        return self._saturate(self._kp * e + self._kd * de + self._tau_hat)

    def _state(self) -> tuple[Array, ...]:
        return (self._z.copy(), self._x.copy(), self._tau_hat.copy())

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        self._z = np.where(bad, state[0], self._z)
        self._x = np.where(bad[:, None], state[1], self._x)
        self._tau_hat = np.where(bad, state[2], self._tau_hat)

    def _last_x(self) -> Array:
        return self._x

    def estimates(self) -> Array:
        """``[tau_hat, 0, 0, 0, 0, 0]`` per joint (N m); see the class docstring."""
        out = np.zeros((self.n_joints, 6))
        out[:, 0] = self._tau_hat
        return out.reshape(-1)
