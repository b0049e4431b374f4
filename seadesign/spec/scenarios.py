"""The simulation part of a spec: robot, actual plant, sensors and scenarios (format version 1);
their cross-field rules are ``seadesign.spec.simulation_checks``.

All sections are optional for ``synth``; ``simulate`` needs ``scenarios``. Without a ``robot``
section each joint is simulated alone on a test bench (link on a fixed base, no gravity, link
inertia from ``actual`` or the nominal one). SI units and radians throughout.

References (one per joint, per scenario):

* ``step``: piecewise-constant targets joined by C4-smooth transitions of ``transition``
  seconds (the 9th-order polynomial whose first four derivatives vanish at both ends), because
  position mode needs the reference up to its 4th derivative; ``start`` is the value before the
  first step (default: where the robot is at t = 0: the initial link angle, or the spring torque
  holding the initial posture);
* ``sine``: ``offset + amplitude sin(2 pi frequency t + phase)``;
* ``constant``: ``value`` (default: as ``start`` above).

With ``relative: true`` every value (start, step targets, offset, constant) is an offset from
where the robot is at t = 0.

Contact (``ball``): Kelvin-Voigt normal force and, with ``ball.friction``, regularised Coulomb
friction ``F_t = -mu F_n tanh(v_s / slip_velocity)`` at the tip (``seadesign.plants``).
Without ``friction`` the ball is frictionless (the default, as before friction existed).
``contact_force`` is the intended normal contact force (N, along the ball's outward normal at
the tip), a reference of the same types as the joints'; it is not given to the controller
(which tracks the joints' references) but measured against: the simulation reports
``contact_force_rms_error`` and ``contact_force_max_error`` after ``settle``. Its ``relative``
values are offsets from the normal force at t = 0 (0 unless the tip starts pressed in).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from seadesign.spec.identifiers import Identifier
from seadesign.spec.schema import Boolean, Choice, Number, Record, Seq

UNCERTAIN_KEYS = (
    "motor_inertia",
    "motor_damping",
    "stiffness",
    "link_damping",
    "link_mass",
    "link_inertia",
)

_FRICTION = Record(
    description="Stribeck friction: (Fc + (Fs - Fc) exp(-(v/vs)^2)) tanh(v/v_eps).",
    fields={
        "coulomb": Number("N m", "Fc", ge=0.0),
        "static": Number("N m", "Fs (>= Fc for a Stribeck dip)", ge=0.0),
        "stribeck_velocity": Number("rad/s", "vs", gt=0.0),
    },
    required=("coulomb",),
    defaults={"static": None, "stribeck_velocity": 0.01},
)

_ACTUAL_JOINT = Record(
    description="Actual parameters of one joint (explicit values override the uncertainty).",
    fields={
        "motor_inertia": Number("kg m^2", "", gt=0.0),
        "motor_damping": Number("N m s/rad", "", ge=0.0),
        "stiffness": Number("N m/rad", "", gt=0.0),
        "link_damping": Number("N m s/rad", "", ge=0.0),
        "link_inertia": Number(
            "kg m^2", "bench only (with a robot it comes from the links)", gt=0.0
        ),
        "motor_friction": _FRICTION,
        "link_friction": _FRICTION,
        "hysteresis": Record(
            description="Dahl hysteresis in the gearbox: h' = sigma (qJ' - |qJ'| h / h_max).",
            fields={
                "max_torque": Number("N m", "h_max", ge=0.0),
                "stiffness": Number("N m/rad", "sigma", gt=0.0),
            },
            required=("max_torque", "stiffness"),
        ),
    },
)

ACTUAL_FORMAT = Record(
    description="The plant used for simulation, which differs from the nominal design model.",
    fields={
        "seed": Number("", "seed of the draw of uncertain parameters", ge=0, integer=True),
        "uncertainty": Record(
            description="Relative uncertainty: actual = nominal (1 + u U[-1, 1]).",
            fields={k: Number("", "relative", ge=0.0, lt=1.0) for k in UNCERTAIN_KEYS},
        ),
        "joints": Seq(_ACTUAL_JOINT, "per joint, in joint order"),
    },
    defaults={"seed": 0},
)


def _reference_format(unit: str, description: str) -> Record:
    return Record(
        description=description,
        fields={
            "type": Choice(("step", "sine", "constant"), ""),
            "relative": Boolean("values are offsets from where the robot is at t = 0"),
            "start": Number(unit, "value before the first step"),
            "steps": Seq(
                Record(
                    fields={
                        "time": Number("s", "", ge=0.0),
                        "value": Number(unit, ""),
                    },
                    required=("time", "value"),
                ),
                "targets, in time order",
                min_items=1,
            ),
            "transition": Number("s", "duration of each smooth transition", gt=0.0),
            "amplitude": Number(unit, ""),
            "frequency": Number("Hz", "", gt=0.0),
            "offset": Number(unit, ""),
            "phase": Number("rad", ""),
            "value": Number(unit, ""),
        },
        required=("type",),
    )


_REFERENCE = _reference_format("rad or N m", "Reference of one joint: step | sine | constant.")
DEFAULT_TRANSITION = 0.2

#: Default slip velocity of the contact friction's tanh (m/s); see docs/engineering-notes.md
#: (contact friction) for the measurements behind it.
DEFAULT_SLIP_VELOCITY = 0.01

_CONTACT_FRICTION = Record(
    description=(
        "Regularised Coulomb friction at the contact: F_t = -mu F_n tanh(v_s / v_eps), v_s the "
        "tip's slip velocity along the tangent; absent = frictionless."
    ),
    fields={
        "coefficient": Number("", "mu (Coulomb friction coefficient)", ge=0.0, le=10.0),
        "slip_velocity": Number(
            "m/s", "v_eps: below it the tip creeps instead of sticking", gt=0.0, le=10.0
        ),
    },
    required=("coefficient",),
    defaults={"slip_velocity": DEFAULT_SLIP_VELOCITY},
)

SCENARIO_FORMAT = Record(
    description="A closed-loop run.",
    fields={
        "name": Identifier(31, "scenario name"),
        "duration": Number("s", "", gt=0.0),
        "settle": Number("s", "metrics use t >= settle", ge=0.0),
        "mode": Choice(("position", "force"), "override every joint's mode"),
        "initial": Seq(Number("rad", "initial link angle"), "per joint, at rest"),
        "references": Seq(_REFERENCE, "one per joint", min_items=1),
        "payloads": Seq(
            Record(
                fields={
                    "link": Number("", "link index, 0 = first", ge=0, integer=True),
                    "position": Number(
                        "m", "distance along the link from its joint (default 0)", ge=0.0
                    ),
                    "offset": Seq(
                        Number("m", ""),
                        "robot.urdf: [x, y, z] added in the link's (joint's child link's) "
                        "frame, e.g. on a link of zero length (default 0)",
                        min_items=3,
                        max_items=3,
                    ),
                    "mass": Number("kg", "", gt=0.0),
                    "time": Number("s", "attached at", ge=0.0),
                },
                required=("link", "mass", "time"),
            ),
            "point masses attached during the run",
        ),
        "ball": Record(
            description="A ball the tip can touch (Kelvin-Voigt contact, no pulling).",
            fields={
                "center": Seq(Number("m", ""), "[x, y]", min_items=2, max_items=2),
                "radius": Number("m", "", gt=0.0),
                "stiffness": Number("N/m", "", gt=0.0),
                "damping": Number("N s/m", "", ge=0.0),
                "friction": _CONTACT_FRICTION,
            },
            required=("center", "radius", "stiffness", "damping"),
        ),
        "contact_force": _reference_format(
            "N",
            "Intended normal contact force at the ball (along its outward normal at the tip): "
            "step | sine | constant, as a joint reference; measured, not controlled.",
        ),
        "substeps": Number(
            "", "plant RK4 steps per sample (default: chosen)", ge=1, le=1000, integer=True
        ),
        "requirements": Seq(
            Record(
                description="Limits on one joint's metrics in this scenario (checked by verify).",
                fields={
                    "joint": Identifier(31, "joint name"),
                    "max_error": Number("rad or N m", "after the settling window", gt=0.0),
                    "rms_error": Number("rad or N m", "after the settling window", gt=0.0),
                    "settling_time": Number("s", "", gt=0.0),
                    "max_torque": Number("N m", "peak motor torque", gt=0.0),
                    "max_saturation_time": Number("s", "time spent saturated", ge=0.0),
                    "min_yield": Number("", "sweep samples to meet the limits", gt=0.0, le=1.0),
                },
                required=("joint",),
            ),
            "per-joint requirements",
        ),
    },
    required=("name", "duration", "references"),
    defaults={
        "settle": 0.0,
        "payloads": [],
        "mode": None,
        "initial": None,
        "ball": None,
        "contact_force": None,
        "substeps": None,
    },
)


@dataclass(frozen=True)
class Reference:
    type: str
    start: float | None = None
    steps: tuple[tuple[float, float], ...] = ()
    transition: float = 0.2
    amplitude: float = 0.0
    frequency: float = 0.0
    offset: float = 0.0
    phase: float = 0.0
    value: float | None = None
    relative: bool = False


@dataclass(frozen=True)
class Payload:
    """A point mass attached at ``time``: on link ``link``, ``position`` along it from its joint
    plus ``offset`` in its frame (URDF arms only)."""

    link: int
    position: float
    mass: float
    time: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _payload(p: dict[str, Any]) -> Payload:
    off = p.get("offset") or (0.0, 0.0, 0.0)
    return Payload(
        p["link"], p.get("position", 0.0), p["mass"], p["time"], (off[0], off[1], off[2])
    )


@dataclass(frozen=True)
class Ball:
    x: float
    y: float
    radius: float
    stiffness: float
    damping: float
    friction: float = 0.0  # Coulomb coefficient mu (0 = frictionless)
    slip_velocity: float = DEFAULT_SLIP_VELOCITY  # m/s, of the friction's tanh


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    settle: float
    mode: str | None
    initial: tuple[float, ...] | None
    references: tuple[Reference, ...]
    payloads: tuple[Payload, ...]
    ball: Ball | None
    substeps: int | None
    requirements: tuple[dict[str, Any], ...] = ()
    contact_force: Reference | None = None  # intended normal contact force, N


def _reference(r: dict[str, Any]) -> Reference:
    return Reference(
        type=r["type"],
        start=r.get("start"),
        steps=tuple((s["time"], s["value"]) for s in r.get("steps", [])),
        transition=r.get("transition", DEFAULT_TRANSITION),
        amplitude=r.get("amplitude", 0.0),
        frequency=r.get("frequency", 0.0),
        offset=r.get("offset", 0.0),
        phase=r.get("phase", 0.0),
        value=r.get("value"),
        relative=r.get("relative", False),
    )


def scenario(sc: dict[str, Any]) -> Scenario:
    refs = tuple(_reference(r) for r in sc["references"])
    ball = sc.get("ball")
    friction = (ball or {}).get("friction") or {}
    return Scenario(
        name=sc["name"],
        duration=sc["duration"],
        settle=sc["settle"],
        mode=sc.get("mode"),
        initial=tuple(sc["initial"]) if sc.get("initial") is not None else None,
        references=refs,
        payloads=tuple(_payload(p) for p in sc["payloads"]),
        ball=Ball(
            ball["center"][0],
            ball["center"][1],
            ball["radius"],
            ball["stiffness"],
            ball["damping"],
            friction.get("coefficient", 0.0),
            friction.get("slip_velocity", DEFAULT_SLIP_VELOCITY),
        )
        if ball is not None
        else None,
        substeps=sc.get("substeps"),
        requirements=tuple(dict(r) for r in sc.get("requirements") or []),
        contact_force=_reference(sc["contact_force"])
        if sc.get("contact_force") is not None
        else None,
    )
