"""What verify's ``running[joint]`` holds a position joint's loop to, predicted on the sampled
loop so that the design stage can judge it (``acceptance``): one definition of the bench's
position references (``position_references``) and of the limit (``settled_limit``), which the
bench that runs the compiled controller (``sim.bench``) and the check
(``verify.running_checks``) use too.

The bench closes the controller around the actuator at the certificate's worst corner and
delay, on a smooth step and then a sine starting at zero phase (a velocity the link at rest
does not have), each phase lasting the certified settling time, and asks for the link-angle
error after each phase's settling (``settled_windows``) within ``SETTLED_FRACTION`` of the
step plus ``QUANTUM_COUNTS`` encoder counts. Two things break it that the sampled certificate
does not see:

* the torque limit: the sine's start asks for more torque than a small drive has, and a
  saturated loop need not come back (measured: an ankle slowed to 95 / 63 rad/s on a 60 N m
  drive limit-cycled at 0.18 rad rms, noise-free, where 69 / 96 rad/s recovered at once);
* a slow loop: it cannot follow the 1 Hz sine, and lets quantisation wander the link.

So ``position_bench`` runs the bench's references through the exact sampled loop
(``sampled.sampled_loop``: plant, delay, velocity estimate and controller, as exported) with
the torque clipped at the limit, ``s_{k+1} = A s_k + B r_k + Bu (u_k - u_raw_k)``, ``u_k =
clip(u_raw_k)``, noise-free, and adds ``sigmas`` standard deviations of the link-angle error
the measurement errors cause in the linear loop (``loop_performance.stationary_energy``, as for
the noise torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint
from seadesign.design.loop_performance import measurement_variance, stationary_energy
from seadesign.design.sampled import ControllerMap, LinearSEA, sampled_loop, spectral_radius
from seadesign.spec.implementation import Implementation
from seadesign.spec.references import sample
from seadesign.spec.scenarios import Reference
from seadesign.spec.spec import NominalParameters

Array = NDArray[np.float64]

#: The bench's position references: a C4-smooth step of this amplitude (rad) over this
#: transition (s), then a sine of the same amplitude at this frequency (Hz) starting at zero
#: phase, i.e. with a velocity the link at rest does not have.
STEP_AMPLITUDE = 0.05
STEP_TRANSITION = 0.2
SINE_FREQUENCY = 1.0
#: Each phase lasts the certified settling time (``SETTLING_DECAYS / min_decay_rate``: the
#: transient decays by exp(-5) < 1 %) plus the transition, at least ``MIN_PHASE`` s.
SETTLING_DECAYS = 5.0
MIN_PHASE = 0.25
#: The error left at the end of each phase, relative to the step amplitude, plus a few encoder
#: counts (quantisation limits what any controller can hold).
SETTLED_FRACTION = 0.02
QUANTUM_COUNTS = 4.0


def settled_limit(impl: Implementation) -> float:
    """The link-angle error (rad) the bench allows at the end of a phase."""
    return SETTLED_FRACTION * STEP_AMPLITUDE + QUANTUM_COUNTS * impl.resolution


def phase_length(impl: Implementation) -> float:
    return max(SETTLING_DECAYS / impl.min_decay_rate + STEP_TRANSITION, MIN_PHASE)


def _sine_from(t: Array, t0: float, amplitude: float, hz: float) -> Array:
    """A sine of zero phase at ``t0`` and its derivatives (``references.sample``), zero before."""
    ref = Reference(type="sine", amplitude=amplitude, frequency=hz)
    return np.where((t >= t0)[:, None], sample(ref, t - t0, 0.0), 0.0)


def position_references(T: float, impl: Implementation) -> tuple[Array, Array, list[float]]:
    """(t, R, phase ends): a smooth step of ``STEP_AMPLITUDE``, then a sine from zero phase."""
    L = phase_length(impl)
    N = math.floor(2 * L / T + 1e-9) + 1
    t = np.arange(N, dtype=np.float64) * T
    step = Reference(
        type="step", start=0.0, steps=((0.0, STEP_AMPLITUDE),), transition=STEP_TRANSITION
    )
    R = sample(step, t, 0.0) + _sine_from(t, L, STEP_AMPLITUDE, SINE_FREQUENCY)
    return t, R, [L, 2 * L]


def settled_windows(t: Array, ends: list[float], impl: Implementation) -> list[NDArray[np.bool_]]:
    """The samples of each phase after the certified settling (``SETTLING_DECAYS /
    min_decay_rate`` after the step's transition, and after the sine's start), at least the
    phase's last: where the bench holds the error to ``settled_limit``."""
    T = float(t[1] - t[0])
    settle = SETTLING_DECAYS / impl.min_decay_rate
    starts = [STEP_TRANSITION + settle, ends[0] + settle]
    return [(t >= min(a, b - T)) & (t <= b) for a, b in zip(starts, ends, strict=True)]


@dataclass(frozen=True)
class BenchPrediction:
    """The bench's position run predicted on the sampled loop (rad)."""

    settled_error: float  # largest |error| after each phase's settling, noise-free, clipped
    noise: float  # rms of the link-angle error the measurement errors cause
    limit: float  # settled_limit
    saturated: float  # share of the samples at the torque limit

    def error(self, sigmas: float) -> float:
        return self.settled_error + sigmas * self.noise

    def summary(self, sigmas: float) -> str:
        return (
            f"the running bench (a {STEP_AMPLITUDE:g} rad step, then a {SINE_FREQUENCY:g} Hz "
            f"sine from zero phase) leaves {self.settled_error:.3g} rad of error after a "
            f"phase's settling"
            + (
                f" (at the torque limit {100 * self.saturated:.0f} % of the time)"
                if self.saturated
                else ""
            )
            + f" and the measurement errors {self.noise:.3g} rad rms: with {sigmas:g} sigma "
            f"over the {self.limit:.3g} rad it allows (verify's running[...] would fail it)"
        )


def position_bench(
    joint: DiscreteJoint, p: NominalParameters, delay: float, impl: Implementation
) -> BenchPrediction:
    """The prediction (module docstring) for actuator ``p`` and ``delay`` (the certificate's
    worst corner and delay, where the bench runs); inf for a loop that does not decay."""
    T = joint.sample_time
    loop = sampled_loop(LinearSEA.free(p), T, delay, ControllerMap.of(joint), impl)
    limit = settled_limit(impl)
    rho = spectral_radius(loop.A, np.zeros(0, dtype=np.complex128))
    if rho >= 1.0:
        return BenchPrediction(math.inf, math.inf, limit, 0.0)
    t, R, ends = position_references(T, impl)
    s = np.zeros(loop.A.shape[0])
    u_max = joint.torque_limit
    out = np.empty(t.size)
    clipped = 0
    for k in range(t.size):
        out[k] = s[2]
        raw = float(loop.U[0] @ s + loop.Ur[0] @ R[k])
        u = min(max(raw, -u_max), u_max)
        clipped += u != raw
        s = loop.A @ s + loop.B @ R[k] + loop.Bu * (u - raw)
        if not np.all(np.isfinite(s)):
            return BenchPrediction(math.inf, math.inf, limit, clipped / t.size)
    e = R[:, 0] - out
    worst = max(float(np.max(np.abs(e[w]))) for w in settled_windows(t, ends, impl))
    row = loop.output(np.eye(4)[2])
    energy, _ = stationary_energy(loop, row, np.zeros(2), measurement_variance(impl), rho)
    return BenchPrediction(worst, math.sqrt(energy), limit, clipped / t.size)
