"""Joints of a URDF beyond the chain's own checks: the movable joints outside the chain and
where ``robot.locked_joints`` locks them, and a chain joint's axis in the world at the zero
posture (whether the arm moves in the x-z plane of contact, ``seadesign.spec.urdf``)."""

from __future__ import annotations

import math
from typing import Any

from seadesign.errors import Problem
from seadesign.spec.schema import join
from seadesign.spec.urdf_frames import IDENTITY, Pose, Vec3, compose, rotate, unit
from seadesign.spec.urdf_text import MOVABLE
from seadesign.spec.urdf_tree import Joint, Tree

LOCKED_FIELD = "robot.locked_joints"

#: Joint types a locked position can be given for (a floating or planar joint is locked at its
#: origin only: it has no one axis).
LOCKABLE = ("revolute", "continuous", "prismatic")


def check_locked(
    locked: dict[str, Any],
    tree: Tree,
    moving: list[Joint],
    name: str,
    problems: list[Problem],
) -> tuple[tuple[str, float], ...]:
    """The positions of every movable joint outside the chain (``locked`` given, 0 otherwise),
    sorted by name; a ``locked`` entry that names no such joint, a non-finite value or one
    outside the joint's URDF limits is a problem at ``robot.locked_joints.NAME``."""
    chain = {j.name for j in moving}
    out: dict[str, float] = {
        j.name: 0.0 for j in tree.joints.values() if j.type in MOVABLE and j.name not in chain
    }
    for jn, value in locked.items():
        at = join(LOCKED_FIELD, jn)
        j = tree.joints.get(jn)
        if j is None:
            problems.append(Problem(at, f"no joint {jn!r} in {name}"))
        elif jn in chain:
            problems.append(Problem(at, f"joint {jn!r} is on the chain: an SEA drives it"))
        elif j.type not in LOCKABLE:
            problems.append(
                Problem(
                    at,
                    f"joint {jn!r} is {j.type or 'of no type'}: only a revolute or "
                    "prismatic joint outside the chain is locked at a position",
                )
            )
        elif not math.isfinite(value):
            problems.append(Problem(at, f"must be finite, got {value}"))
        elif (
            j.limit.lower is not None
            and j.limit.upper is not None
            and not j.limit.lower <= value <= j.limit.upper
        ):
            problems.append(
                Problem(
                    at,
                    f"{value:g} is outside joint {jn!r}'s URDF limits "
                    f"[{j.limit.lower:g}, {j.limit.upper:g}]",
                )
            )
        else:
            out[jn] = float(value)
    return tuple(sorted(out.items()))


def world_pose(tree: Tree, link: str) -> Pose:
    """The pose of ``link`` in the URDF's root frame with every joint at zero (the origins
    composed down from the root)."""
    pose: Pose = (IDENTITY, (0.0, 0.0, 0.0))
    at = link
    seen: set[str] = set()
    while at in tree.parent_joint and at not in seen:
        seen.add(at)
        j = tree.parent_joint[at]
        pose = compose(j.origin, pose)
        at = j.parent
    return pose


def world_axis(tree: Tree, joint: Joint) -> Vec3:
    """The unit axis of ``joint`` in the root frame at the zero posture."""
    return rotate(world_pose(tree, joint.child)[0], unit(joint.axis))
