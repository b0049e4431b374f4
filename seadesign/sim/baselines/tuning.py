"""Tuning of the baseline controllers (``seadesign.sim.baselines.controllers``) to the proposed
controller's feedback bandwidth, per joint, on the nominal continuous model; how it works is
written out on ``BaselineTuning``. The search uses exact polynomial arithmetic (``family``: the
gains, their evaluation and the admissibility limits); the numbers recorded are then recomputed
on state-space models with python-control (``nominal_loops``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from seadesign.design.analysis import (
    BODE_POINTS,
    LoopModels,
    StateSpaceData,
    margins,
)
from seadesign.design.pipeline import JointDesign
from seadesign.sim.baselines.family import (
    Evaluator,
    GainPoint,
    Kind,
    bandwidth_of,
    nominal_plant,
)
from seadesign.spec.spec import Mode, ObserverSpec

Array = NDArray[np.float64]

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
    controller: str  # "pid" | "dob-pd"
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
# Search
# ---------------------------------------------------------------------------------------------


def _bisect(
    lo: GainPoint, hi: GainPoint, better: bool, target: float, ev: Evaluator, sample_time: float
) -> GainPoint:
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


def _search_family(
    ev: Evaluator, alpha: float, target: float, sample_time: float
) -> tuple[GainPoint | None, bool]:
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
    plant = nominal_plant(jd)
    g = observer_bandwidth(jd.spec.observer) if kind == "dob-pd" else math.nan
    w = _frequencies(jd, target)
    ev = Evaluator(kind, plant, g, w)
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


def dob_rows(jd: JointDesign, g: float) -> tuple[Array, Array, float]:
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
    Bzx, Lx, Bzu = dob_rows(jd, g)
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
    jd: JointDesign, kind: Kind, p: GainPoint, g: float, target: float, w: Array, reached: bool
) -> BaselineTuning:
    L, T = nominal_loops(jd, kind, p.gains, g)

    def data(s: control.StateSpace) -> StateSpaceData:
        return StateSpaceData(np.asarray(s.A), np.asarray(s.B), np.asarray(s.C), np.asarray(s.D))

    poles = np.linalg.eigvals(np.asarray(T.A))
    ordered = tuple(complex(z) for z in sorted(poles, key=lambda z: (z.real, z.imag)))
    mg = margins(LoopModels(data(L), data(T), ordered), jd.spec.mode, float(w[0]), float(w[-1]))
    mag = np.abs(np.asarray(control.frequency_response(T, w).complex, dtype=complex).reshape(-1))
    bw = bandwidth_of(mag, w, p.static_gain)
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
