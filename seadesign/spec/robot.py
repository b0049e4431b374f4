"""The spec's ``robot`` section: the arm the joints drive, as a planar chain of links or as
the serial chain of a URDF file (``seadesign.spec.urdf``), with its gravity, tip radius and
arm-level control mode (``seadesign.spec.arm_control``)."""

from __future__ import annotations

from seadesign.spec.arm_control import ARM_CONTROL_FORMAT
from seadesign.spec.schema import Number, Record, Seq, Table, Text

_LINK = Record(
    description="A rigid link, base to tip.",
    fields={
        "length": Number("m", "joint to next joint (or tip)", gt=0.0),
        "mass": Number("kg", "", ge=0.0),
        "com": Number("m", "centre of mass, distance from the link's joint", ge=0.0),
        "inertia": Number("kg m^2", "about the centre of mass", ge=0.0),
    },
    required=("length", "mass", "com", "inertia"),
)

ROBOT_FORMAT = Record(
    description=(
        "The arm: a planar chain in a vertical plane, one link per joint (the paper's Fig. 2), "
        "or the serial chain of a URDF file from base_link to tip_link (seadesign.spec.urdf)."
    ),
    fields={
        "gravity": Number("m/s^2", "along -y (links) or the world's -z (urdf)", ge=0.0),
        "tip_radius": Number("m", "radius of the tip, for contact", ge=0.0),
        "links": Seq(_LINK, "one per joint, in joint order", min_items=1),
        "urdf": Text(
            "URDF file, relative to the spec file, or package://PKG/path (searched in "
            "package_dirs, then the installed share folders: seadesign[robots] installs "
            "example-robot-data's robots)",
            max_length=4096,
        ),
        "package_dirs": Seq(
            Text("a folder, relative to the spec file", max_length=4096),
            "urdf: where package://PKG/... URIs (the URDF, its meshes) are searched first: "
            "folders holding PKG/, or PKG itself",
        ),
        "locked_joints": Table(
            Number("m or rad", "position along (prismatic) or about (revolute) the joint's axis"),
            "urdf: movable joints outside the chain (grippers) and where they are locked "
            "(default: every such joint at 0)",
        ),
        "base_link": Text("urdf: the link the chain starts from (fixed to the world)"),
        "tip_link": Text("urdf: the link whose origin is the tip"),
        "control": ARM_CONTROL_FORMAT,
    },
    exclusive=(("links", "urdf"),),
    defaults={"gravity": 9.81, "tip_radius": 0.0},
)
