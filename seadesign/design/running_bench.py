"""What verify's ``running[joint]`` holds a position joint's loop to, predicted on the sampled
loop so that the design stage can judge it (``acceptance``): one definition of the bench's
position references and of the limit, which the bench that runs them (``sim.bench``) and the
check (``verify.running_checks``) use too.

The bench closes the compiled controller around the actuator at the certificate's worst corner
and delay and asks, at the end of each phase (a step, then a sine starting at zero phase, each
lasting the certified settling time), for the link-angle error within ``SETTLED_FRACTION`` of
the step plus ``QUANTUM_COUNTS`` encoder counts (``settled_limit``). The step's transient is
what the sampled certificate bounds (it decays at ``min_decay_rate``); what is left at the end
of the sine phase is the loop's steady-state error for the sine, ``|1 - H(e^{j w T})| A``
(``H`` the sampled loop's response from the reference to the link angle,
``loop_performance.frequency_response``), plus the error the angle measurements' errors cause,
whose stationary rms is ``sum_i S_ii sum_k h_k,i^2`` over the impulse response from the errors
to the true link angle (``loop_performance.stationary_energy``, as for the noise torque). A loop
slowed far enough cannot follow the sine (the bench's 1 Hz), and a slow loop lets quantisation
wander the link: both are refused before verify would fail them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seadesign.design.controller import DiscreteJoint
from seadesign.design.loop_performance import (
    frequency_response,
    measurement_variance,
    stationary_energy,
)
from seadesign.design.sampled import ControllerMap, LinearSEA, sampled_loop, spectral_radius
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import NominalParameters

#: The bench's position references: a C4-smooth step of this amplitude (rad), then a sine of
#: the same amplitude at this frequency (Hz) starting at zero phase.
STEP_AMPLITUDE = 0.05
SINE_FREQUENCY = 1.0
#: The error left at the end of each phase, relative to the step amplitude, plus a few encoder
#: counts (quantisation limits what any controller can hold).
SETTLED_FRACTION = 0.02
QUANTUM_COUNTS = 4.0


def settled_limit(impl: Implementation) -> float:
    """The link-angle error (rad) the bench allows at the end of a phase."""
    return SETTLED_FRACTION * STEP_AMPLITUDE + QUANTUM_COUNTS * impl.resolution


@dataclass(frozen=True)
class Tracking:
    """The bench's sine phase predicted on the sampled loop (rad)."""

    sine_error: float  # amplitude of the steady-state error for the sine
    noise: float  # rms of the link-angle error the measurement errors cause
    limit: float  # settled_limit

    def summary(self, sigmas: float) -> str:
        return (
            f"the running bench's {SINE_FREQUENCY:g} Hz sine of {STEP_AMPLITUDE:g} rad leaves "
            f"{self.sine_error:.3g} rad of error and the measurement errors {self.noise:.3g} rad "
            f"rms: {self.sine_error:.3g} + {sigmas:g} sigma exceeds the {self.limit:.3g} rad "
            "the bench allows (verify's running[...] would fail it)"
        )


def position_tracking(
    joint: DiscreteJoint, p: NominalParameters, delay: float, impl: Implementation
) -> Tracking:
    """The prediction (module docstring) for actuator ``p`` and ``delay`` (the certificate's
    worst corner and delay, where the bench runs); inf for a loop that does not decay."""
    T = joint.sample_time
    loop = sampled_loop(LinearSEA.free(p), T, delay, ControllerMap.of(joint), impl)
    limit = settled_limit(impl)
    rho = spectral_radius(loop.A, np.zeros(0, dtype=np.complex128))
    if rho >= 1.0:
        return Tracking(math.inf, math.inf, limit)
    row = np.eye(4)[2]
    H = frequency_response(loop, row, "position", np.array([SINE_FREQUENCY]), T)[0]
    energy, _ = stationary_energy(
        loop, loop.output(row), np.zeros(2), measurement_variance(impl), rho
    )
    return Tracking(float(abs(1.0 - H)) * STEP_AMPLITUDE, math.sqrt(energy), limit)
