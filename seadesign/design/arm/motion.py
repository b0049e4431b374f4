"""The loop along the motion: how fast a small perturbation of the closed loop grows along a
scenario's own trajectory (the loop as a time-varying system), window by window.

The frozen-posture gate (``sampled_scan``) linearises the loop at rest at the postures a
scenario visits; a loop can pass it and still diverge along a fast motion, where what it
leaves out acts: the velocity-dependent terms of the arm and of the law, the feedforward along
the reference's jet, the payload estimate's residual during acceleration (engineering notes: a
2-joint chain with least damping 0.06 at every frozen posture whose 0.2 rad step diverged).

``perturbation_growth`` runs the closed loop as the simulator does (``sim.simulate``: the arm's
RK4 period with the torque held, the actuation delay of every joint's ``max_delay`` splitting
the period where the new torque arrives, the differenced and filtered velocities, the payloads
attached at their times) with ideal encoders (quantisation and noise are bounded inputs: they
do not change the variational equation, and would part two runs at the quantum), twice in
lockstep, the second started with its angles moved by ``PERTURBATION``. Every ``window``
seconds the second run's difference from the first (plant, torques in flight, law's state,
measurement) is scaled back to ``PERTURBATION`` (the renormalisation of Benettin, Galgani,
Giorgilli and Strelcyn, Meccanica 15, 1980), and the window's rate is

    lambda_w = ln(d_end / PERTURBATION) / window,   d = max |angle difference| (rad)   (1/s)

a finite-time estimate of the loop's leading Lyapunov exponent there: while the difference is
small it follows the linearisation along the trajectory, and a generic start direction has a
component along the most growing one, which dominates once it grows. What it can show: that
the loop along this trajectory (this plant, this reference, ideal sensors) amplifies a
perturbation, and when; what it cannot: a bound over every direction (one is followed), other
trajectories (another plant draw, sensor noise's own path), or finite perturbations. Measured
against the alternative of propagating the exact Jacobians (QR method on the whole loop's
state): that costs ~80 ms per sample on planar3 (the RK4 period's Jacobian and the law's,
uncompiled; the period's generated C hit the compiler's time limit) against ~0.3 ms here, and
its short-window exponents, in a norm mixing radians, torques and observer units, showed the
transient growth of stable loops as large as the failure's before it blew up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.actuation import Actuation
from seadesign.plants import Arm
from seadesign.spec.references import sample
from seadesign.spec.spec import Spec

if TYPE_CHECKING:
    from seadesign.spec.scenarios import Scenario

Array = NDArray[np.float64]

#: The window over which a growth rate is measured and the perturbation renormalised (s):
#: long against the loop's
#: fast transients (a perturbation's transient growth of a non-normal stable loop lasts a few
#: of its fastest time constants, ~ms), short against a motion (planar3's steps take 0.6 s, the
#: chain's 0.2 s), so that growth confined to a motion is not averaged away by rest.
MOTION_WINDOW = 0.1

#: The seed of the perturbation's direction (any: a random direction has a component along the
#: most growing one with probability 1; fixed, so that the check is reproducible).
VECTOR_SEED = 0


def _measurement_map(spec: Spec, n: int, N: int) -> Array:
    """``Y``: ``y_k`` (joint-major ``[qJ, qJ', qm, qm']``) as a linear map of the loop's state
    ``z = [x (the arm's 5n), s, the torques in flight, y_{k-1}]``, ``N`` its size: the angles
    of the arm's state, the velocities measured or differenced and low-passed (``sim.sensors``:
    ``v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / T``, ``a = exp(-w_c T)``)."""
    T = spec.sample_time
    Y = np.zeros((4 * n, N))
    prev = N - 4 * n
    for i, j in enumerate(spec.joints):
        imp = j.implementation
        for c, (angle, rate) in enumerate(((i, n + i), (2 * n + i, 3 * n + i))):
            Y[4 * i + 2 * c, angle] = 1.0
            if imp.velocity == "measured":
                Y[4 * i + 2 * c + 1, rate] = 1.0
                continue
            a = math.exp(-imp.velocity_filter * T)
            Y[4 * i + 2 * c + 1, prev + 4 * i + 2 * c + 1] = a
            Y[4 * i + 2 * c + 1, angle] = (1.0 - a) / T
            Y[4 * i + 2 * c + 1, prev + 4 * i + 2 * c] = -(1.0 - a) / T
    return Y


@dataclass
class _Start:
    """The scenario's run as the simulator starts it: times, references (position joints:
    the link angle's jet from where the arm is), the arm at rest at its initial posture with
    the payloads of ``t <= 0`` attached, the drives holding the static load, the payloads'
    attachment samples; ``fed`` what the law is given (with a preview the jets at ``t +
    preview``, else ``R``)."""

    t: Array
    R: Array
    x: Array
    held: Array
    w: Array
    masses: Array
    events: dict[int, list[int]]
    fed: Array


def _start(spec: Spec, arm: Arm, sc: Scenario) -> _Start:
    n, T = len(spec.joints), spec.sample_time
    N = math.floor(sc.duration / T + 1e-9) + 1
    t: Array = np.arange(N, dtype=np.float64) * T
    q0 = np.array(sc.initial if sc.initial is not None else [0.0] * n, dtype=np.float64)
    masses = np.array([p.mass for p in sc.payloads], dtype=np.float64)
    attach = np.array([p.time for p in sc.payloads], dtype=np.float64)
    w = np.where(attach <= 0.0, masses, 0.0)
    wa = w if arm.n_payloads else None
    x = arm.rest_state(q0, wa)
    R, fed = np.zeros((N, 5 * n)), np.zeros((N, 5 * n))
    for i, ref in enumerate(sc.references):
        R[:, 5 * i : 5 * i + 5] = sample(ref, t, float(q0[i]))
        fed[:, 5 * i : 5 * i + 5] = sample(ref, t + spec.preview * T, float(q0[i]))
    events: dict[int, list[int]] = {}
    for idx, k in enumerate(np.searchsorted(t, attach - 1e-12)):
        events.setdefault(int(k), []).append(idx)
    return _Start(t, R, x, arm.holding_torque(q0, wa), w, masses, events, fed)


#: The initial perturbation of the plant's angles (rad): far above float64 round-off of the
#: angles (~1e-16 rad), far below any nonlinearity the loop has at rest (the gravity torque's
#: curvature over 1e-6 rad is 1e-12 of it), so that the difference of the runs follows the
#: linearisation along the trajectory until it has grown by orders of magnitude.
PERTURBATION = 1e-6

#: The largest growth rate of a perturbation a loop may show over a window (1/s). A stable loop
#: amplifies a perturbation transiently while it moves (its feedback, the spring's winding, the
#: coupled joints): measured at most 6.1 1/s on planar3 (regulation, during the first step;
#: tracking 5.8), 8.0 on UR5 (payload_step), -1.2 on the 2-joint chain with the payload
#: estimate's floor; the chain without it +101 1/s over its last window (the estimate driven
#: to -1 kg, the arm 2 rad off). 30 1/s (a growth of e^3 = 20x per window) leaves the stable
#: loops a factor of 3.7 and fails the divergence by a factor of 3.
MOTION_RATE_LIMIT = 30.0

#: The largest link error the first run may show, as a share of what its reference moves (its
#: peak-to-peak excursion, at least ``MIN_EXCURSION``): a loop can drift away without a growing
#: perturbation (two nearby runs converge to each other while both leave the reference: the
#: 2-joint chain with planar3's gains and no payload floor reached 2.4 rad on a 0.2 rad step,
#: its perturbation's rate -1.4 1/s). Measured: planar3 1.6 % (9.5 mrad on 0.6 rad steps,
#: the payloads' landing), the chain with the floor 0.3 %; 0.5 fails only a loop that does
#: not follow its reference at all.
MOTION_ERROR_SHARE = 0.5
#: The excursion a reference held still is measured against (rad): a payload landing on a
#: held arm may leave tens of mrad, a loop 0.05 rad off has left its posture.
MIN_EXCURSION = 0.1


@dataclass(frozen=True)
class PerturbationGrowth:
    """Two runs of the loop along a scenario (ideal encoders), the second started with its
    plant's angles moved by ``PERTURBATION`` along a seeded direction: their largest angle
    difference over time, as a ratio to the start (``ratio[k]`` at ``t[k]``)."""

    scenario: str
    t: Array
    ratio: Array
    peak_error: float  # the first run's largest link error (rad)
    per: int  # samples per window (the difference renormalised at every window's end)
    error_share: float  # the first run's largest link error as a share of its excursion

    @property
    def rates(self) -> Array:
        """Per window, the growth rate ``ln(ratio at its end) / window`` (1/s; ``inf`` where a
        run became non-finite)."""
        ends = self.ratio[self.per :: self.per]
        T = float(self.t[1] - self.t[0]) if self.t.size > 1 else 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.log(ends) / (self.per * T)
        return np.asarray(np.where(np.isfinite(r) | (r < 0), r, np.inf), dtype=np.float64)

    @property
    def worst_rate(self) -> float:
        """The largest window rate (1/s); ``inf`` for a run that became non-finite."""
        r = self.rates
        return float(r.max()) if r.size else -math.inf

    @property
    def followed(self) -> bool:
        """The first run stayed within ``MOTION_ERROR_SHARE`` of its reference's excursion."""
        return self.error_share <= MOTION_ERROR_SHARE

    @property
    def holds(self) -> bool:
        """The verdict: no window grows faster than ``MOTION_RATE_LIMIT`` and the run follows
        its reference."""
        return self.worst_rate <= MOTION_RATE_LIMIT and self.followed

    @property
    def worst_rate_time(self) -> float:
        """When the window of ``worst_rate`` starts (s)."""
        r = self.rates
        return float(self.t[self.per * int(np.argmax(r))]) if r.size else 0.0

    @property
    def worst(self) -> float:
        """The largest angle difference over the run as a ratio to the start (between
        renormalisations)."""
        r = self.ratio
        return float(r.max()) if np.isfinite(r).all() else math.inf

    @property
    def worst_time(self) -> float:
        r = np.where(np.isfinite(self.ratio), self.ratio, np.inf)
        return float(self.t[int(np.argmax(r))])

    @property
    def final(self) -> float:
        return float(self.ratio[-1])

    def summary(self) -> str:
        return (
            f"a {PERTURBATION:g} rad perturbation of the angles, renormalised every "
            f"{self.per} samples, grew at most {self.worst:.3g}x (t = {self.worst_time:.3g} s); "
            f"peak link error of the run {self.peak_error:.3g} rad "
            f"({100 * self.error_share:.3g} % of the reference's excursion)"
        )


def _segment_arms(arm: Arm, schedule: Actuation, T: float) -> list[Arm]:
    """The arm stepping each segment of the period (itself for a whole period)."""
    out = []
    for length, _ in schedule.segments:
        if abs(length - T) <= 1e-12 * T:
            out.append(arm)
        else:
            out.append(Arm(arm.params, length, max(1, math.ceil(arm.substeps * length / T))))
    return out


def perturbation_growth(
    spec: Spec, controllers: tuple[Any, Any], arm: Arm, sc: Scenario, window: float = MOTION_WINDOW
) -> PerturbationGrowth:
    """The loop along ``sc`` twice, in lockstep (module docstring: the arm's period with the
    delayed torques, the differenced velocities, the payloads), the second run's initial motor
    and link angles moved by ``PERTURBATION`` times a seeded direction, the difference scaled
    back to it every ``window``. ``controllers``: two instances of the same law (they hold
    state; ``reset``, ``step``, an assignable ``state``), ``arm`` the plant they run on (the
    scenario's actual arm, or the nominal one a design expects); position scenarios (the
    references are link angles)."""
    n, T = len(spec.joints), spec.sample_time
    st = _start(spec, arm, sc)
    sched = Actuation.of([j.implementation.max_delay for j in spec.joints], T)
    arms, lags = _segment_arms(arm, sched, T), sched.lags()
    D, ns, nx = sched.depth, controllers[0].state.size, arm.n_states
    Y = _measurement_map(spec, n, nx + ns + n * D + 4 * n)
    Yx, Yp = Y[:, :nx], Y[:, nx + ns + n * D :]  # y_k from x_k and y_{k-1}
    angles = np.r_[np.arange(n), 2 * n + np.arange(n)]  # qJ, qm in the arm's state
    direction = np.random.default_rng(VECTOR_SEED).standard_normal(angles.size)
    x = [st.x.copy(), st.x.copy()]
    x[1][angles] += PERTURBATION * direction / np.abs(direction).max()
    hist = [np.tile(st.held, (D + 1, 1)) for _ in range(2)]  # hist[l]: u_{k-l} once stepped
    y = [arm.measurement(xi) for xi in x]
    for c, yi in zip(controllers, y, strict=True):
        c.reset(yi)
        for k in range(min(spec.preview, st.t.size)):  # the planner's first jets
            c.preload(st.R[k])
    w, N, cols = st.w, st.t.size, np.arange(n)
    ratio, errors = np.empty(N), np.zeros(n)
    per = max(1, round(window / T))
    for k in range(N):
        for idx in st.events.get(k, ()):
            w[idx] = st.masses[idx]
        ratio[k] = np.abs(x[1][angles] - x[0][angles]).max() / PERTURBATION
        if k and k % per == 0 and np.isfinite(ratio[k]) and ratio[k] > 0:
            # back to PERTURBATION (Benettin's renormalisation): every difference of the
            # second run from the first, plant, torques in flight, law and measurement alike
            f = 1.0 / ratio[k]
            x[1] = x[0] + f * (x[1] - x[0])
            hist[1] = hist[0] + f * (hist[1] - hist[0])
            y[1] = y[0] + f * (y[1] - y[0])
            b, a = controllers[1], controllers[0]
            b.state = a.state + f * (b.state - a.state)
        errors = np.fmax(errors, np.abs(x[0][2 * n : 3 * n] - st.R[k, 0::5]))
        for i, c in enumerate(controllers):
            h = hist[i]
            h[1:] = h[:-1]
            h[0] = c.step(y[i], st.fed[k])
            xi = x[i]
            for a, lag in zip(arms, lags, strict=True):
                xi = a.step(xi, h[lag, cols], w if a.n_payloads else None)
            x[i] = xi
            y[i] = Yx @ xi + Yp @ y[i]
    excursion = np.maximum(np.ptp(st.R[:, 0::5], axis=0), MIN_EXCURSION)
    share = float(np.max(errors / excursion)) if np.isfinite(errors).all() else math.inf
    return PerturbationGrowth(sc.name, st.t, ratio, float(errors.max()), per, share)


def nominal_motion(spec: Spec, sc: Scenario, window: float = MOTION_WINDOW) -> PerturbationGrowth:
    """``perturbation_growth`` of the spec's arm-level position law (its gains as designed,
    ``gains.collocated_gains``) on the nominal arm (``plants.nominal.nominal_arm``: the nominal
    actuators, no friction) with the scenario's payloads at their places: what synth can run on
    the gains it designs, before it writes them (design may not import the simulator)."""
    from dataclasses import replace

    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.plants.nominal import nominal_arm
    from seadesign.plants.parameters import PayloadSlot

    params = replace(nominal_arm(spec), payload_slots=tuple(PayloadSlot.of(p) for p in sc.payloads))
    pair = (CollocatedController(spec), CollocatedController(spec))
    return perturbation_growth(spec, pair, Arm(params, spec.sample_time), sc, window)
