"""Implementation assumptions: how the controller actually runs (format version 1).

A certificate is only as good as the loop it describes. The spec's ``implementation`` section
(with per-joint overrides in ``joints[].implementation``) states what the design must survive
and what the simulations apply, one definition for both:

* ``velocity``: how the controller's velocities are obtained: ``difference`` (backward
  difference of the encoder angle over one sample through a first-order low-pass of bandwidth
  ``velocity_filter``, ``v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / T``, ``a = exp(-w_f T)``)
  or ``measured`` (a velocity sensor: the true velocity);
* ``encoder_bits`` (counts per revolution ``2^bits``, joint side) and white angle noise;
* ``max_delay``: computation plus actuation delay. The torque computed from sample ``k`` is
  applied somewhere in ``[t_k, t_k + max_delay]`` and held until the next one arrives; the
  design must hold for every delay in the interval;
* ``tolerance``: relative deviation of the actual stiffness, motor and link inertia from the
  nominal values that the sampled-loop certificate covers;
* ``min_decay_rate``: the decay rate the sampled loop must keep in the worst case, i.e. its
  spectral radius is at most ``exp(-min_decay_rate * T)``;
* ``preview`` (spec level only, default 0): how far ahead of ``t`` the controller receives its
  reference, in seconds (a whole number of samples). Robot controllers get their trajectories
  from a planner, so a look-ahead of tens of milliseconds is ordinary; the arm-level law uses it
  to plan the torque through the limits (``design.arm.preview``). Like the delay, it is an
  assumption about the firmware: the exported step then takes the reference jet at
  ``t + preview`` beside the one at ``t``.

Defaults are those of a typical microcontroller loop, stated and conservative: differenced
velocities filtered at ``1 / sample_time`` rad/s, up to one sample of delay, 16-bit encoders,
+-10 % stiffness and inertias, and half the joint's design decay rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from seadesign.errors import Problem
from seadesign.spec.schema import Choice, Number, Record, join

#: Default bits per revolution of the joint-side encoders (a common absolute encoder).
DEFAULT_ENCODER_BITS = 16
#: Default relative tolerance of stiffness, motor inertia and link inertia.
DEFAULT_TOLERANCE = 0.1
#: Default sampled-loop decay rate, as a fraction of the joint's design decay rate: the sampled
#: loop may lose some of the continuous design's decay, but not all of it.
DEFAULT_DECAY_FRACTION = 0.5
#: Longest delay accepted, in samples: beyond a few samples a loop this fast is not a design
#: the tool can certify (and the delay states would dominate the analysis).
MAX_DELAY_SAMPLES = 8.0
#: Longest preview accepted, s: beyond a second a reference is a plan, not a look-ahead, and
#: the law's ring of predicted excess (``design.arm.preview``) would outgrow a microcontroller.
MAX_PREVIEW = 1.0
#: Largest relative tolerance accepted (a parameter off by half is a different actuator).
MAX_TOLERANCE = 0.5

#: How far from a whole number of samples a preview may be (the seconds a YAML file writes are
#: decimal: 0.04 / 0.0005 is 80 to 1e-14).
PREVIEW_SAMPLE_TOL = 1e-6

TOLERANCE_KEYS = ("stiffness", "motor_inertia", "link_inertia")

_TOLERANCE = Record(
    description=(
        "Relative deviation of the actual actuator from the nominal model that the sampled-loop "
        "certificate covers (each parameter in [1 - t, 1 + t] times nominal)."
    ),
    fields={
        k: Number("", f"relative tolerance of {k.replace('_', ' ')}", ge=0.0, le=MAX_TOLERANCE)
        for k in TOLERANCE_KEYS
    },
)

_FIELDS: dict[str, Any] = {
    "velocity": Choice(
        ("difference", "measured"),
        "difference: backward difference of the encoder angle (through velocity_filter); "
        "measured: a velocity sensor",
    ),
    "velocity_filter": Number(
        "rad/s", "first-order low-pass on the differenced velocity (default 1/sample_time)", gt=0.0
    ),
    "encoder_bits": Number("bit", "counts per revolution = 2^bits", ge=4, le=32, integer=True),
    "motor_angle_noise": Number("rad", "standard deviation of the motor angle", ge=0.0),
    "link_angle_noise": Number("rad", "standard deviation of the link angle", ge=0.0),
    "max_delay": Number(
        "s",
        "computation + actuation delay, anywhere in [0, max_delay] (default one sample)",
        ge=0.0,
    ),
    "tolerance": _TOLERANCE,
    "min_decay_rate": Number(
        "rad/s",
        "decay rate the sampled loop keeps in the worst case (default half of design.decay_rate)",
        gt=0.0,
    ),
}

IMPLEMENTATION_FORMAT = Record(
    description=(
        "How the controller runs (velocity estimation, encoders, delay, actuator tolerances): "
        "what synth designs for, verify checks and simulate applies."
    ),
    fields={
        **_FIELDS,
        "seed": Number("", "sensor noise seed (simulations)", ge=0, integer=True),
        "preview": Number(
            "s",
            "how far ahead the controller receives its reference (a whole number of samples; "
            "default 0)",
            ge=0.0,
            le=MAX_PREVIEW,
        ),
    },
)

#: The per-joint override: the same fields but the noise seed (one per spec).
JOINT_IMPLEMENTATION_FORMAT = Record(
    description="Per-joint override of the spec's implementation section (same fields).",
    fields=dict(_FIELDS),
)


@dataclass(frozen=True)
class Tolerance:
    stiffness: float = DEFAULT_TOLERANCE
    motor_inertia: float = DEFAULT_TOLERANCE
    link_inertia: float = DEFAULT_TOLERANCE


@dataclass(frozen=True)
class Implementation:
    """The resolved implementation assumptions of one joint (defaults filled in)."""

    velocity: str  # "difference" | "measured"
    velocity_filter: float  # rad/s (used with "difference")
    encoder_bits: int
    motor_angle_noise: float  # rad
    link_angle_noise: float  # rad
    max_delay: float  # s
    tolerance: Tolerance
    min_decay_rate: float  # rad/s
    seed: int

    @property
    def resolution(self) -> float:
        """Encoder quantum, rad."""
        return 2.0 * math.pi / 2.0**self.encoder_bits

    def as_dict(self) -> dict[str, Any]:
        return {
            "velocity": self.velocity,
            "velocity_filter": self.velocity_filter,
            "encoder_bits": self.encoder_bits,
            "motor_angle_noise": self.motor_angle_noise,
            "link_angle_noise": self.link_angle_noise,
            "max_delay": self.max_delay,
            "tolerance": {k: getattr(self.tolerance, k) for k in TOLERANCE_KEYS},
            "min_decay_rate": self.min_decay_rate,
            "seed": self.seed,
        }


def resolve(
    spec_level: dict[str, Any] | None,
    joint_level: dict[str, Any] | None,
    sample_time: float,
    decay_rate: float,
) -> Implementation:
    """One joint's assumptions: its override, else the spec's section, else the default."""
    merged: dict[str, Any] = dict(spec_level or {})
    own = dict(joint_level or {})
    tol = {**(merged.get("tolerance") or {}), **(own.pop("tolerance", None) or {})}
    merged.update(own)
    return Implementation(
        velocity=merged.get("velocity", "difference"),
        velocity_filter=float(merged.get("velocity_filter", 1.0 / sample_time)),
        encoder_bits=int(merged.get("encoder_bits", DEFAULT_ENCODER_BITS)),
        motor_angle_noise=float(merged.get("motor_angle_noise", 0.0)),
        link_angle_noise=float(merged.get("link_angle_noise", 0.0)),
        max_delay=float(merged.get("max_delay", sample_time)),
        tolerance=Tolerance(**{k: float(tol.get(k, DEFAULT_TOLERANCE)) for k in TOLERANCE_KEYS}),
        min_decay_rate=float(merged.get("min_decay_rate", DEFAULT_DECAY_FRACTION * decay_rate)),
        seed=int(merged.get("seed", 0)),
    )


def check_implementation(
    path: str, data: dict[str, Any] | None, sample_time: float, problems: list[Problem]
) -> None:
    """Cross-field rules of one implementation section (spec level or a joint's override)."""
    if not data:
        return
    d = data.get("max_delay")
    if d is not None and d > MAX_DELAY_SAMPLES * sample_time:
        problems.append(
            Problem(
                join(path, "max_delay"),
                f"at most {MAX_DELAY_SAMPLES:g} samples ({MAX_DELAY_SAMPLES * sample_time:g} s) "
                f"of delay can be certified, got {d:g} s; sample slower or compute faster",
            )
        )
    wf = data.get("velocity_filter")
    if wf is not None and data.get("velocity") == "measured":
        problems.append(
            Problem(
                join(path, "velocity_filter"),
                "only used with velocity: difference (a measured velocity is not filtered)",
            )
        )


def preview_samples(data: dict[str, Any], sample_time: float) -> int:
    """``implementation.preview`` in whole samples (0 without one)."""
    h = float((data.get("implementation") or {}).get("preview", 0.0))
    return round(h / sample_time)


def check_preview(data: dict[str, Any], sample_time: float, problems: list[Problem]) -> None:
    """``implementation.preview`` is a whole number of samples (the law's ring holds samples)."""
    h = (data.get("implementation") or {}).get("preview")
    if h is None:
        return
    n = h / sample_time
    if abs(n - round(n)) > PREVIEW_SAMPLE_TOL:
        problems.append(
            Problem(
                "implementation.preview",
                f"must be a whole number of samples of {sample_time:g} s, got {h:g} s "
                f"({n:.4g} samples); e.g. {round(n) * sample_time:g}",
            )
        )


def preview_notes(data: dict[str, Any]) -> list[str]:
    """A ``note:`` where a preview is given that no law of the spec uses: only the arm-level
    law (``robot.control.mode: collocated``) takes the reference ahead."""
    h = (data.get("implementation") or {}).get("preview") or 0.0
    control = ((data.get("robot") or {}).get("control") or {}).get("mode")
    if h > 0.0 and control != "collocated":
        return [
            "note: implementation.preview is used by the arm-level law (robot.control.mode: "
            "collocated) only; the per-joint laws get the reference at t"
        ]
    return []


def describe_implementation(impl: Implementation) -> str:
    """One line of what a joint's assumptions are (for messages and reports)."""
    vel = (
        f"differenced velocities filtered at {impl.velocity_filter:.4g} rad/s"
        if impl.velocity == "difference"
        else "measured velocities"
    )
    t = impl.tolerance
    return (
        f"{vel}, delay up to {impl.max_delay * 1e3:.4g} ms, {impl.encoder_bits}-bit encoders, "
        f"stiffness +-{t.stiffness * 100:g}%, motor inertia +-{t.motor_inertia * 100:g}%, link "
        f"inertia +-{t.link_inertia * 100:g}%, sampled decay >= {impl.min_decay_rate:g} 1/s"
    )
