"""The scenarios ``simulate`` runs on a spec that defines none: the default references that
``verify``'s ``running[joint]`` closes every joint on (``design.running_bench``, ``sim.bench``),
as scenarios of the actual plant.

* ``default_step``: every joint steps by ``STEP_AMPLITUDE`` rad (position) or by
  ``force_amplitudes(torque_limit)[0]`` N m of spring torque (force) from where it is at t = 0,
  over ``STEP_TRANSITION`` s (C4-smooth, ``spec.references``), then holds;
* ``default_sine``: a sine of the same amplitude at ``SINE_FREQUENCY`` Hz about where the joint
  is at t = 0, from zero phase (so with a velocity the link at rest does not have).

Each lasts two of verify's phases (``phase_length``: the certified settling time plus the
transition, of the slowest joint); metrics count the second (``settle`` = one phase), after
the transient the certificate allows has decayed. No requirements: these scenarios measure.
"""

from __future__ import annotations

from seadesign.design.running_bench import (
    SINE_FREQUENCY,
    STEP_AMPLITUDE,
    STEP_TRANSITION,
    phase_length,
)
from seadesign.sim.bench import force_amplitudes
from seadesign.spec.scenarios import Reference, Scenario
from seadesign.spec.spec import Mode, Spec

#: The names of the default scenarios, in the order they run.
DEFAULT_SCENARIOS = ("default_step", "default_sine")


def _amplitude(spec: Spec, index: int) -> float:
    """The reference amplitude of joint ``index``: rad in position mode, N m in force mode."""
    j = spec.joints[index]
    if j.mode is Mode.FORCE:
        return float(force_amplitudes(j.torque_limit)[0])
    return STEP_AMPLITUDE


def default_scenarios(spec: Spec) -> tuple[Scenario, ...]:
    """``default_step`` and ``default_sine`` for every joint of ``spec`` (module docstring)."""
    phase = max(phase_length(j.implementation) for j in spec.joints)
    amplitudes = [_amplitude(spec, i) for i in range(len(spec.joints))]
    steps = tuple(
        Reference(
            type="step", start=0.0, steps=((0.0, a),), transition=STEP_TRANSITION, relative=True
        )
        for a in amplitudes
    )
    sines = tuple(
        Reference(type="sine", amplitude=a, frequency=SINE_FREQUENCY, relative=True)
        for a in amplitudes
    )
    return tuple(
        Scenario(
            name=name,
            duration=2.0 * phase,
            settle=phase,
            mode=None,
            initial=None,
            references=refs,
            payloads=(),
            ball=None,
            substeps=None,
        )
        for name, refs in zip(DEFAULT_SCENARIOS, (steps, sines), strict=True)
    )
