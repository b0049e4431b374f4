"""The spec's arm-level design mode (``robot.control``): how the joints of an arm are controlled
together.

``decentralised`` (the default, and what a spec without ``robot.control`` gets) is the paper's
law per joint, each designed for its own nominal link inertia (Eqs. 15-18). ``collocated``
controls the arm through the motors (``seadesign.design.arm.law``): a PD on each motor angle
about a set point that carries the nominal arm's inverse dynamics through the spring (Tomei,
IEEE TAC 36(10), 1991: PD plus gravity compensation on the motor side is stable for any link
inertia when the springs dominate gravity's stiffness; Albu-Schaeffer, Ott and Hirzinger, IJRR
26(1), 2007: torque feedback scales the motor inertia), the paper's matched-channel DOb
cancelling the motor-side disturbance, a slow link integral, an online estimate of a lumped
tip payload, optionally a lag on the motor error and Rayleigh damping of the links injected
through the motors (``rayleigh_alpha``/``rayleigh_beta``: damping ratio ``alpha / (2 w) + beta w
/ 2`` on a link mode at ``w``). ``min_damping`` makes the least damped mode of the coupled
sampled loop a requirement of verify's ``coupled[...]``. The engineering notes give the
evidence for this structure over a cascade through the paper's force law.

Every gain of ``DESIGNED`` the spec leaves out is chosen by synth (``design.arm.gains``); the
ones it gives stay fixed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from seadesign.spec.schema import Boolean, Choice, Number, Record

MODES = ("decentralised", "collocated")

ARM_CONTROL_FORMAT = Record(
    description="How the arm's joints are controlled together (default: decentralised).",
    fields={
        "mode": Choice(MODES, "decentralised: the paper's law per joint; collocated: arm-level"),
        "motor_stiffness": Number(
            "", "motor PD stiffness Kp as a multiple of the spring's k", gt=0.0
        ),
        "damping": Number("", "zeta of Kd = 2 zeta sqrt((Kp + k) J / (1 + Kt))", gt=0.0),
        "torque_feedback": Number("", "Kt: apparent motor inertia J / (1 + Kt)", ge=0.0),
        "integral_rate": Number("1/s", "link integral Ki = rate k Kp / (k + Kp); 0 = none", ge=0.0),
        "lag_stiffness": Number(
            "",
            "motor PD stiffness above lag_frequency, a multiple of k (motor_stiffness: DC)",
            gt=0.0,
        ),
        "lag_frequency": Number("rad/s", "corner of the lag on the motor error; 0 = none", ge=0.0),
        "rayleigh_alpha": Number(
            "1/s", "link damping injected through the motors, mass-proportional part", ge=0.0
        ),
        "rayleigh_beta": Number(
            "s", "link damping injected through the motors, stiffness-proportional part", ge=0.0
        ),
        "disturbance_observer": Boolean("cancel the motor side's disturbance (matched DOb)"),
        "min_damping": Number(
            "",
            "least damping ratio of any mode of the coupled sampled loop that verify's "
            "coupled[...] requires (0: stability only)",
            ge=0.0,
            lt=1.0,
        ),
        "payload_gain": Number("1/s", "gain of the tip-payload estimate; 0 = none", ge=0.0),
        "payload_filter": Number("rad/s", "low-pass of the payload estimate's residual", gt=0.0),
    },
    required=("mode",),
    defaults={
        "torque_feedback": 0.0,
        "disturbance_observer": True,
        "min_damping": 0.0,
        "payload_filter": 5.0,
    },
)

#: The gains ``synth`` designs where the spec leaves them out (``design.arm.gains``); a gain the
#: spec gives is kept as an override.
DESIGNED = (
    "motor_stiffness",
    "damping",
    "integral_rate",
    "lag_stiffness",
    "lag_frequency",
    "rayleigh_alpha",
    "rayleigh_beta",
    "payload_gain",
)


@dataclass(frozen=True)
class ArmControl:
    """``robot.control`` validated: defaults filled, a gain of ``DESIGNED`` that the spec
    leaves out ``None`` (``design.arm.gains.collocated_control`` designs it)."""

    mode: str
    torque_feedback: Any
    disturbance_observer: bool
    min_damping: float
    payload_filter: Any
    motor_stiffness: Any = None
    damping: Any = None
    integral_rate: Any = None
    lag_stiffness: Any = None
    lag_frequency: Any = None
    rayleigh_alpha: Any = None
    rayleigh_beta: Any = None
    payload_gain: Any = None

    @classmethod
    def of(cls, data: dict[str, Any]) -> ArmControl:
        """From a validated spec's data (``Spec.data``): a spec without ``robot.control`` is
        ``decentralised``."""
        raw = dict((data.get("robot") or {}).get("control") or {"mode": "decentralised"})
        for key, value in ARM_CONTROL_FORMAT.defaults.items():
            raw.setdefault(key, value)
        return cls(**raw)

    @property
    def collocated(self) -> bool:
        return self.mode == "collocated"

    @property
    def free(self) -> tuple[str, ...]:
        """The gains the spec leaves to the design, in ``DESIGNED``'s order."""
        return tuple(name for name in DESIGNED if getattr(self, name) is None)

    def given(self) -> dict[str, Any]:
        """The settings the spec gives (gains it leaves free omitted)."""
        return {k: v for k, v in vars(self).items() if v is not None}
