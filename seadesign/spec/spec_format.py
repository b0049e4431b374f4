"""The spec file's format, version 1: the joints' sections (nominal model, observer, pole
region, disturbance bounds) and the top-level record gathering every section. One definition:
validation (``seadesign.spec.spec``) and the JSON Schema for editors both come from it."""

from __future__ import annotations

from typing import Any

from seadesign.spec.identifiers import Identifier
from seadesign.spec.implementation import IMPLEMENTATION_FORMAT, JOINT_IMPLEMENTATION_FORMAT
from seadesign.spec.robot import ROBOT_FORMAT
from seadesign.spec.scenarios import ACTUAL_FORMAT, SCENARIO_FORMAT
from seadesign.spec.schema import Choice, Const, Either, Number, Record, Seq, Text

SPEC_FORMAT_VERSION = 1

#: Longest spec or joint name: the spec name prefixes exported C symbols (``<name>_reset``),
#: and C99 guarantees 31 significant characters for external identifiers (5.2.4.1).
MAX_SPEC_NAME = 24
MAX_JOINT_NAME = 31
MAX_JOINTS = 64

_NOMINAL = Record(
    description="Nominal (design) model of the joint, Eq. (2); joint side of any gearing.",
    fields={
        "motor_inertia": Number("kg m^2", "J_n: motor inertia", gt=0.0),
        "motor_damping": Number("N m s/rad", "b_Jn: motor viscous damping", ge=0.0),
        "stiffness": Number("N m/rad", "k_n: spring stiffness", gt=0.0),
        "link_inertia": Number("kg m^2", "m_n: link inertia", gt=0.0),
        "link_damping": Number("N m s/rad", "b_mn: link viscous damping", ge=0.0),
    },
    required=("motor_inertia", "motor_damping", "stiffness", "link_inertia", "link_damping"),
)

_COMPLEX_PAIR = Record(
    description="A complex-conjugate pole pair re +/- j im (counts as two poles).",
    fields={
        "re": Number("rad/s", "real part", lt=0.0),
        "im": Number("rad/s", "imaginary part (> 0; the conjugate is implied)", gt=0.0),
    },
    required=("re", "im"),
)

_OBSERVER = Record(
    description=(
        "Second-order disturbance observer, Eqs. (9)-(12): error polynomial "
        "s^3 + L1 s^2 + L2 s + L3. Give a bandwidth (binomial (s+g)^3) or three poles."
    ),
    fields={
        "bandwidth": Number("rad/s", "g: all three observer poles at -g", gt=0.0),
        "poles": Seq(
            Either(Number("rad/s", "a real pole", lt=0.0), _COMPLEX_PAIR),
            "three poles: real numbers < 0, or {re, im} pairs counting as two",
            min_items=1,
            max_items=3,
        ),
    },
    exclusive=(("bandwidth", "poles"),),
)

_DESIGN = Record(
    description="Pole region of the closed-loop error dynamics (LMI regions, Chilali-Gahinet).",
    fields={
        "decay_rate": Number("rad/s", "every closed-loop pole has Re <= -decay_rate", gt=0.0),
        "min_damping": Number(
            "", "every closed-loop pole has damping ratio >= this", ge=0.0, lt=1.0
        ),
        "max_natural_frequency": Number("rad/s", "every closed-loop pole has |s| <= this", gt=0.0),
    },
    required=("decay_rate", "min_damping", "max_natural_frequency"),
)

_BOUNDS = Record(
    description="Bounds on the third time derivative of the disturbances (for the ultimate bound).",
    fields={
        "matched": Number("N m/s^3", "sup |d^3/dt^3 tau_dis^mtc|", ge=0.0, le=1e12),
        "mismatched": Number("N m/s^3", "sup |d^3/dt^3 tau_dis^mmtc|", ge=0.0, le=1e12),
    },
    required=("matched", "mismatched"),
)

JOINT_FORMAT = Record(
    description="One SEA-driven joint.",
    fields={
        "name": Identifier(MAX_JOINT_NAME, "joint name (a C identifier, unique in the spec)"),
        "mode": Choice(("position", "force"), "controlled quantity: link angle or spring torque"),
        "nominal": _NOMINAL,
        "observer": _OBSERVER,
        "design": _DESIGN,
        "disturbance_bounds": _BOUNDS,
        "torque_limit": Number("N m", "motor torque saturation (default: none)", gt=0.0),
        "force_regulariser": Record(
            description=(
                "Force mode: virtual spring/damper tying the reference generator's link to its "
                "angle at reset (keeps unconstrained directions bounded); default none."
            ),
            fields={
                "stiffness": Number("N m/rad", "Kv", ge=0.0),
                "damping": Number("N m s/rad", "Bv", ge=0.0),
            },
            defaults={"stiffness": 0.0, "damping": 0.0},
        ),
        "implementation": JOINT_IMPLEMENTATION_FORMAT,
    },
    required=("name", "mode", "nominal", "observer", "design", "disturbance_bounds"),
)

SPEC_FORMAT = Record(
    description="seadesign spec: SEA-driven joints to design robust motion controllers for.",
    fields={
        "seadesign": Const(SPEC_FORMAT_VERSION, "spec format version"),
        "name": Identifier(MAX_SPEC_NAME, "spec name; prefixes the generated C symbols"),
        "description": Text("free text"),
        "sample_time": Number("s", "controller period", gt=0.0),
        "joints": Seq(JOINT_FORMAT, "the joints, in order", min_items=1, max_items=MAX_JOINTS),
        "robot": ROBOT_FORMAT,
        "actual": ACTUAL_FORMAT,
        "implementation": IMPLEMENTATION_FORMAT,
        "scenarios": Seq(SCENARIO_FORMAT, "closed-loop runs for simulate/verify", min_items=1),
    },
    required=("seadesign", "name", "sample_time", "joints"),
    defaults={"description": ""},
)


def json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of the spec format, for editor completion."""
    out = SPEC_FORMAT.schema()
    out["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    out["title"] = f"seadesign spec, format version {SPEC_FORMAT_VERSION}"
    return out
