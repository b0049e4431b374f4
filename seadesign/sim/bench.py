"""One joint on a test bench, run the way firmware runs it: the linear actuator (link free, or
against a rigid environment) integrated exactly between samples with the computed torque
arriving after a delay, the encoders and velocity estimation of the implementation
assumptions, and any controller (the Python reference or the compiled C).

Between samples the plant is exact (``seadesign.design.sampled.delayed_hold``: the same held
torque the sampled-loop certificate assumes, switching ``delay`` after the sample); the
sensors are those of every simulation (``seadesign.sim.sensors``). The default references
(``position_references``, ``force_references``) are what ``verify`` closes every joint on,
also for a spec without scenarios.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.running_bench import SETTLING_DECAYS
from seadesign.design.sampled import LinearSEA, delayed_hold, split_delay
from seadesign.results import Controller
from seadesign.sim.sensors import SensorModel, Sensors
from seadesign.spec.implementation import Implementation

Array = NDArray[np.float64]

#: The default position references (a smooth step, then a sine from zero phase) and the
#: settling time each phase allows are ``design.running_bench``'s, where the design stage
#: predicts what verify holds them to.
#: Force references: stepped sines of the spring torque at these frequencies (Hz), each for
#: ``FORCE_PERIODS`` periods after a settling window, amplitude ``FORCE_AMPLITUDE`` N m (or a
#: fifth of the torque limit, if smaller, or less where the loop needs more torque, below).
FORCE_FREQUENCIES = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0, 150.0, 200.0)
FORCE_PERIODS = 6
FORCE_AMPLITUDE = 10.0
#: Each sine fades in and out over this many of its periods (a C2 envelope: ``tau_ref``,
#: ``tau_ref'`` and ``tau_ref''`` stay continuous, so switching frequency is no step of the
#: reference; a sine cut at an arbitrary phase stepped the reference by up to its amplitude,
#: which drove a drive with a torque limit into saturation it did not leave).
FORCE_RAMP_PERIODS = 2.0
#: The sampled loop is linear (no torque limit): each sine's amplitude is capped so that the
#: torque the loop predicts for it (``loop_performance.torque_response``) is at most this share of
#: the limit. Against a locked link a spring-torque sine of amplitude A needs about
#: ``A |J w^2 / k - 1|`` of motor torque: 340 N m at 40 Hz for 10 N m on planar3's shoulder.
FORCE_TORQUE_SHARE = 1.0 / 3.0


@dataclass(frozen=True)
class BenchRun:
    t: Array
    reference: Array  # (N, 5)
    x: Array  # true plant state at each sample
    y: Array  # measurement [qJ, qJ', qm, qm']
    u: Array  # torque computed at each sample
    output: Array  # controlled output: link angle (rad) or spring torque (N m)


def _smoothstep(x: Array) -> tuple[Array, Array, Array]:
    """``10 x^3 - 15 x^4 + 6 x^5`` on [0, 1] (0 before, 1 after) and its first two derivatives
    in ``x``: both vanish at the ends (C2)."""
    x = np.clip(x, 0.0, 1.0)
    return (
        x**3 * (10.0 - 15.0 * x + 6.0 * x * x),
        30.0 * x * x * (1.0 - x) ** 2,
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x),
    )


def force_segments(impl: Implementation) -> list[tuple[float, float, float]]:
    """(frequency Hz, start s, end s) of each stepped sine: it fades in from ``start`` over
    ``FORCE_RAMP_PERIODS`` periods, settles, runs ``FORCE_PERIODS`` periods up to ``end`` (the
    window ``sine_response`` fits) and fades out over the ramp after ``end``."""
    settle = SETTLING_DECAYS / impl.min_decay_rate
    out, t0 = [], 0.0
    for f in FORCE_FREQUENCIES:
        ramp = FORCE_RAMP_PERIODS / f
        end = t0 + ramp + settle + FORCE_PERIODS / f
        out.append((f, t0, end))
        t0 = end + ramp
    return out


def force_amplitudes(torque_limit: float, torque_gain: Array | None = None) -> Array:
    """Amplitude of each sine (N m): ``FORCE_AMPLITUDE``, a fifth of the torque limit, and
    ``FORCE_TORQUE_SHARE`` of the limit over ``torque_gain`` (the predicted torque per N m of
    reference at each of ``FORCE_FREQUENCIES``), whichever is smallest."""
    amp = np.full(len(FORCE_FREQUENCIES), min(FORCE_AMPLITUDE, 0.2 * torque_limit))
    if torque_gain is not None and math.isfinite(torque_limit):
        with np.errstate(divide="ignore"):
            amp = np.minimum(amp, FORCE_TORQUE_SHARE * torque_limit / np.asarray(torque_gain))
    return amp


def force_references(
    T: float, impl: Implementation, torque_limit: float, torque_gain: Array | None = None
) -> tuple[Array, Array, list[tuple[float, float, float]], Array]:
    """(t, R, segments, amplitudes): stepped sines of the spring torque reference, each faded
    in and out (``force_segments``), amplitudes from ``force_amplitudes``."""
    amps = force_amplitudes(torque_limit, torque_gain)
    segs = force_segments(impl)
    t_end = segs[-1][2] + FORCE_RAMP_PERIODS / segs[-1][0]
    N = math.floor(t_end / T + 1e-9) + 1
    t = np.arange(N, dtype=np.float64) * T
    R = np.zeros((N, 5))
    for (f, a, b), amp in zip(segs, amps, strict=True):
        ramp = FORCE_RAMP_PERIODS / f
        on = (t >= a) & (t < b + ramp)
        tt = t[on]
        up, up1, up2 = _smoothstep((tt - a) / ramp)
        dn, dn1, dn2 = _smoothstep((b + ramp - tt) / ramp)
        e = up * dn  # envelope and its time derivatives
        e1 = (up1 * dn - up * dn1) / ramp
        e2 = (up2 * dn - 2.0 * up1 * dn1 + up * dn2) / ramp**2
        w = 2.0 * math.pi * f
        sn, cs = np.sin(w * (tt - a)), np.cos(w * (tt - a))
        R[on, 0] = amp * e * sn
        R[on, 1] = amp * (e1 * sn + w * e * cs)
        R[on, 2] = amp * (e2 * sn + 2.0 * w * e1 * cs - w * w * e * sn)
    return t, R, segs, amps


def run(
    controller: Controller,
    act: LinearSEA,
    impl: Implementation,
    delay: float,
    T: float,
    R: Array,
    output: Array,
) -> BenchRun:
    """Close ``controller`` around ``act`` for the references ``R`` (rows per sample); the
    torque computed at sample k reaches the motor ``delay`` later and is then held."""
    N = R.shape[0]
    n = act.A.shape[0]
    m, delta = split_delay(delay, T)
    Phi, G_new, G_old = delayed_hold(act.A, act.b, T, delta)
    sensors = Sensors(SensorModel.of([impl]), 1, T, N)
    x = np.zeros(n)
    past = np.zeros(m + 2)  # past[i] = u_{k-i}

    def true_state(x: Array) -> Array:
        q, v = act.angles @ x, act.rates @ x
        return np.array([q[0], v[0], q[1], v[1]])

    y = sensors.reset(true_state(x))
    controller.reset(y)
    X, Y, U = np.empty((N, n)), np.empty((N, 4)), np.empty(N)
    for k in range(N):
        u = float(controller.step(y, R[k])[0])
        X[k], Y[k], U[k] = x, y, u
        past = np.roll(past, 1)
        past[0] = u
        x = Phi @ x + G_old * past[m + 1] + G_new * past[m]
        if not np.all(np.isfinite(x)):
            X[k + 1 :], Y[k + 1 :], U[k + 1 :] = np.nan, np.nan, np.nan
            break
        y = sensors.measure(true_state(x))
    return BenchRun(np.arange(N, dtype=np.float64) * T, R, X, Y, U, X @ output)


def sine_response(t: Array, signal: Array, hz: float, start: float, end: float) -> complex:
    """Complex amplitude of the ``hz`` component of ``signal`` over the last
    ``FORCE_PERIODS`` whole periods before ``end`` (least-squares fit of sin, cos, offset)."""
    w = 2.0 * math.pi * hz
    a = max(start, end - FORCE_PERIODS / hz)
    on = (t >= a) & (t < end)
    if not np.any(on) or not np.all(np.isfinite(signal[on])):
        return complex(math.nan, math.nan)
    ph = w * (t[on] - start)
    basis = np.column_stack([np.sin(ph), np.cos(ph), np.ones(ph.size)])
    coef, *_ = np.linalg.lstsq(basis, signal[on], rcond=None)
    return complex(coef[0], coef[1])  # signal ~ Re(c) sin + Im(c) cos
