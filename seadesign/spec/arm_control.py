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
        "motor_stiffness": 3.0,
        "damping": 0.7,
        "torque_feedback": 0.0,
        "integral_rate": 1.0,
        "lag_stiffness": 1.0,
        "lag_frequency": 0.0,
        "rayleigh_alpha": 0.0,
        "rayleigh_beta": 0.0,
        "disturbance_observer": True,
        "min_damping": 0.0,
        "payload_gain": 3.0,
        "payload_filter": 5.0,
    },
)


@dataclass(frozen=True)
class ArmControl:
    """``robot.control`` validated (defaults filled)."""

    mode: str
    motor_stiffness: float
    damping: float
    torque_feedback: float
    integral_rate: float
    lag_stiffness: float
    lag_frequency: float
    rayleigh_alpha: float
    rayleigh_beta: float
    disturbance_observer: bool
    min_damping: float
    payload_gain: float
    payload_filter: float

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
