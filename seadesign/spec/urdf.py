"""A robot described by a URDF file: the serial chain of revolute joints the SEAs drive.

``robot: {urdf: robots/arm.urdf, base_link: base, tip_link: tool, gravity: 9.81}`` (the path
relative to the spec file) names the chain from ``base_link`` to ``tip_link``; the spec's
``joints[].name`` are its revolute (or continuous) joints in order from the base, one SEA each.
URDF conventions hold: SI units, the joint frame is the child link's frame, ``axis`` in that
frame, gravity along the world's -z, the URDF's root link is the world (fixed). Joints outside
the chain are locked at zero (as adam-robotics treats joints it is not given): what they carry
moves rigidly with the chain link they hang on.

The plane of contact: a ball (``scenarios[].ball.center``) and the tip positions, velocities and
contact forces that simulate reports are in the world's **x-z plane** (``[x, z]``, z up), and
in-plane rotation rates are about **-y** (counterclockwise with x to the right and z up, the
planar chain's sense: joints about ``0 -1 0`` turn like ``robot.links`` joints). For an arm that
moves in that plane (every joint axis along y) the ball is the disc of the planar chain; for any
other arm the tip's position is projected onto x-z, i.e. the ball acts as a cylinder along y.

Only the standard library's XML parser is used here (the dynamics come from adam-robotics, in
``seadesign.plants.urdf_dynamics``); every problem is reported with its field path.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from seadesign.errors import Problem, SpecError
from seadesign.spec.loading import read_text
from seadesign.spec.urdf_frames import (
    IDENTITY,
    Pose,
    Vec3,
    compose,
    parse_origin,
    parse_vec3,
    rotate,
    unit,
)

#: URDF joint types an SEA can drive (``continuous`` is a revolute joint without limits).
REVOLUTE_TYPES = ("revolute", "continuous")


@dataclass(frozen=True)
class LinkBody:
    """The rigid body moved by one chain joint: its mass (kg) and centre of mass in the joint's
    (child link's) frame, summed over the links rigidly attached to it."""

    mass: float
    com: Vec3


@dataclass(frozen=True)
class UrdfRobot:
    """A validated URDF chain. ``text`` is the file's XML; ``segments[i]`` the vector, in the
    frame of joint i's child link, from joint i's origin to joint i+1's (the tip link's origin for
    the last joint): the link's direction and length (payload positions are measured along it).
    ``mass_scale``/``inertia_scale`` (per joint, default 1) scale the masses and inertias of
    the bodies each joint moves (the simulated plant's uncertainty)."""

    path: str
    text: str
    base_link: str
    tip_link: str
    joints: tuple[str, ...]
    child_links: tuple[str, ...]
    axes: tuple[Vec3, ...]  # unit, in the child link's frame
    segments: tuple[Vec3, ...]
    bodies: tuple[LinkBody, ...]
    owner: tuple[tuple[str, int], ...]  # link -> moving joint index (-1: fixed to the world)
    gravity: float
    mass_scale: tuple[float, ...] = ()
    inertia_scale: tuple[float, ...] = ()

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def lengths(self) -> tuple[float, ...]:
        return tuple(math.sqrt(sum(c * c for c in s)) for s in self.segments)

    def scales(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        ones = (1.0,) * self.n
        return (self.mass_scale or ones, self.inertia_scale or ones)

    def scaled_text(self) -> str:
        """The URDF with every moving body's mass and inertia scaled and joint axes normalised
        (what the dynamics are built from)."""
        ms, js = self.scales()
        owner = dict(self.owner)
        root = ET.fromstring(self.text)
        for link in root.findall("link"):
            i = owner.get(link.get("name", ""), -1)
            inertial = link.find("inertial")
            if i < 0 or inertial is None:
                continue
            mass = inertial.find("mass")
            if mass is not None and ms[i] != 1.0:
                mass.set("value", repr(float(mass.get("value", "0")) * float(ms[i])))
            inertia = inertial.find("inertia")
            if inertia is not None and js[i] != 1.0:
                for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                    inertia.set(key, repr(float(inertia.get(key, "0")) * float(js[i])))
        for joint in root.findall("joint"):
            axis = joint.find("axis")
            if axis is not None:
                a = parse_vec3(axis.get("xyz"), (1.0, 0.0, 0.0))
                norm = math.sqrt(sum(c * c for c in a))
                axis.set("xyz", " ".join(repr(float(c / norm)) for c in a))
        return ET.tostring(root, encoding="unicode")


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: Pose
    axis: Vec3


def check_robot_keys(robot: dict[str, Any], problems: list[Problem]) -> None:
    """``base_link`` and ``tip_link`` come with ``urdf``, and only with it."""
    for key in ("base_link", "tip_link"):
        if "urdf" in robot and key not in robot:
            problems.append(Problem(f"robot.{key}", "required with urdf"))
        if "links" in robot and key in robot:
            problems.append(Problem(f"robot.{key}", "only with urdf (links start at the origin)"))


def load_urdf_robot(
    robot: dict[str, Any],
    joint_names: list[str],
    spec_source: str,
    problems: list[Problem],
    text: str | None = None,
) -> UrdfRobot | None:
    """Read and check the URDF of a validated ``robot`` section; None (with problems) if bad.

    ``spec_source`` is the spec file's path (the URDF path is relative to its directory);
    ``text`` (optional) is the URDF's content when it travels with a design document."""
    before = len(problems)
    base_dir = Path(spec_source).parent if spec_source else Path(".")
    path = base_dir / robot["urdf"]
    where = "robot.urdf"
    if text is None:
        try:
            text = read_text(path)
        except SpecError as err:
            problems.append(Problem(where, f"{robot['urdf']} ({path}): {err.problems[0].message}"))
            return None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        line, col = err.position
        problems.append(
            Problem(where, f"{robot['urdf']}: not valid XML at line {line}, column {col + 1}")
        )
        return None
    if root.tag != "robot":
        problems.append(
            Problem(where, f"{robot['urdf']}: the root element is <{root.tag}>, expected <robot>")
        )
        return None
    name = robot["urdf"]
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        ln = el.get("name")
        if not ln:
            problems.append(Problem(where, f"{name}: a <link> without a name"))
            continue
        links[ln] = el
    joints: dict[str, _Joint] = {}
    parent_joint: dict[str, _Joint] = {}
    for el in root.findall("joint"):
        jn = el.get("name") or "?"
        parent, child = el.find("parent"), el.find("child")
        p = parent.get("link") if parent is not None else None
        c = child.get("link") if child is not None else None
        if not p or not c or p not in links or c not in links:
            problems.append(
                Problem(
                    where,
                    f"{name}: joint {jn!r} needs a parent and a child link defined in the file",
                )
            )
            continue
        try:
            origin = parse_origin(el.find("origin"))
            axis_el = el.find("axis")
            axis = parse_vec3(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0))
        except ValueError as err:
            problems.append(Problem(where, f"{name}: joint {jn!r}: {err}"))
            continue
        j = _Joint(jn, el.get("type", ""), p, c, origin, axis)
        if c in parent_joint:
            problems.append(Problem(where, f"{name}: link {c!r} is the child of two joints"))
            continue
        joints[jn] = j
        parent_joint[c] = j
    if len(problems) > before:
        return None

    base, tip = robot["base_link"], robot["tip_link"]
    known = ", ".join(sorted(links))
    for key, ln in (("base_link", base), ("tip_link", tip)):
        if ln not in links:
            problems.append(Problem(f"robot.{key}", f"no link {ln!r} in {name} (links: {known})"))
    if len(problems) > before:
        return None
    # The chain: up from the tip to the base.
    chain: list[_Joint] = []
    at = tip
    seen: set[str] = set()
    while at != base:
        if at in seen or at not in parent_joint:
            problems.append(
                Problem(
                    "robot.tip_link",
                    f"link {tip!r} does not hang below base_link {base!r} in {name}",
                )
            )
            return None
        seen.add(at)
        chain.append(parent_joint[at])
        at = parent_joint[at].parent
    chain.reverse()
    # Above the base: fixed joints only (the base is the world).
    at = base
    while at in parent_joint:
        j = parent_joint[at]
        if j.type != "fixed":
            problems.append(
                Problem(
                    "robot.base_link",
                    f"joint {j.name!r} ({j.type}) between the URDF's root and base_link {base!r} "
                    "is not fixed: the base must not move",
                )
            )
        at = j.parent
        if at == base:
            break
    moving = [j for j in chain if j.type != "fixed"]
    revolute = [j.name for j in moving if j.type in REVOLUTE_TYPES]
    for j in moving:
        if j.type not in REVOLUTE_TYPES and j.name not in joint_names:
            problems.append(
                Problem(
                    where,
                    f"{name}: joint {j.name!r} on the chain is {j.type}: only revolute joints "
                    "(each with an SEA) and fixed joints are supported",
                )
            )
    for i, jn in enumerate(joint_names):
        jp = f"joints[{i}].name"
        if jn in joints and joints[jn].type not in REVOLUTE_TYPES:
            problems.append(
                Problem(
                    jp,
                    f"joint {jn!r} of {name} is {joints[jn].type or 'of no type'}: an SEA drives "
                    "a revolute joint",
                )
            )
        elif jn not in revolute:
            chain_list = ", ".join(revolute) or "none"
            problems.append(
                Problem(
                    jp,
                    f"no revolute joint {jn!r} on the chain from {base!r} to {tip!r} of {name} "
                    f"(its revolute joints, base to tip: {chain_list})",
                )
            )
        elif len(revolute) == len(joint_names) and revolute[i] != jn:
            problems.append(
                Problem(
                    jp,
                    f"joint {jn!r} is revolute joint {revolute.index(jn)} of the chain, listed at "
                    f"{i}: spec joints follow the chain from the base ({', '.join(revolute)})",
                )
            )
    if len(revolute) != len(joint_names) and not any(
        p.path.startswith("joints[") for p in problems[before:]
    ):
        problems.append(
            Problem(
                "joints",
                f"the chain from {base!r} to {tip!r} of {name} has {len(revolute)} revolute "
                f"joint(s) ({', '.join(revolute) or 'none'}), the spec declares "
                f"{len(joint_names)}: one SEA per joint",
            )
        )
    for j in moving:
        norm = math.sqrt(sum(c * c for c in j.axis))
        if not norm > 1e-9:
            problems.append(Problem(where, f"{name}: joint {j.name!r} has a zero axis"))
    if len(problems) > before:
        return None

    # Which moving joint carries each link (-1: fixed to the world), and its pose in that frame.
    index = {j.name: i for i, j in enumerate(moving)}
    carried: dict[str, tuple[int, Pose]] = {}

    def carrier(ln: str) -> tuple[int, Pose]:
        if ln in carried:
            return carried[ln]
        j = parent_joint.get(ln)
        if j is None:
            out = (-1, (IDENTITY, (0.0, 0.0, 0.0)))
        elif j.name in index:
            out = (index[j.name], (IDENTITY, (0.0, 0.0, 0.0)))
        else:
            k, pose = carrier(j.parent)
            out = (k, compose(pose, j.origin))
        carried[ln] = out
        return out

    masses = [0.0] * len(moving)
    moments = [[0.0, 0.0, 0.0] for _ in moving]
    single: list[list[Vec3]] = [[] for _ in moving]  # a lone body's centre, kept exact
    for ln, el in links.items():
        k, pose = carrier(ln)
        inertial = el.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        try:
            m = float(mass_el.get("value", "nan")) if mass_el is not None else math.nan
            com_local = parse_origin(inertial.find("origin"))[1]
            inertia_el = inertial.find("inertia")
            diag = [
                float(inertia_el.get(key, "nan")) if inertia_el is not None else 0.0
                for key in ("ixx", "iyy", "izz")
            ]
        except ValueError as err:
            problems.append(Problem(where, f"{name}: link {ln!r}: {err}"))
            continue
        if k < 0:
            continue
        if not math.isfinite(m) or m <= 0.0:
            given = mass_el.get("value") if mass_el is not None else "none"
            problems.append(
                Problem(
                    where,
                    f"{name}: link {ln!r} (moved by joint {moving[k].name!r}): mass must be "
                    f"finite and > 0, got {given}",
                )
            )
            continue
        if not all(math.isfinite(d) and d >= 0.0 for d in diag):
            problems.append(
                Problem(
                    where,
                    f"{name}: link {ln!r}: inertia ixx, iyy, izz must be finite and >= 0, got "
                    f"{diag}",
                )
            )
            continue
        cw = rotate(pose[0], com_local)
        cw = (cw[0] + pose[1][0], cw[1] + pose[1][1], cw[2] + pose[1][2])
        masses[k] += m
        single[k].append(cw)
        for a in range(3):
            moments[k][a] += m * cw[a]
    for k, j in enumerate(moving):
        if masses[k] <= 0.0 and not any(p.path == where for p in problems[before:]):
            problems.append(
                Problem(
                    where,
                    f"{name}: nothing moved by joint {j.name!r} has mass (link {j.child!r}): its "
                    "inertia would be zero",
                )
            )
    if len(problems) > before:
        return None

    segments: list[Vec3] = []
    for k in range(len(moving)):
        end = moving[k + 1].parent if k + 1 < len(moving) else tip
        kk, pose = carrier(end)
        if k + 1 < len(moving):
            pose = compose(pose, moving[k + 1].origin)
        assert kk == k
        segments.append(pose[1])
    for k, s in enumerate(segments):
        if not math.sqrt(sum(c * c for c in s)) > 0.0:
            nxt = moving[k + 1].name if k + 1 < len(moving) else f"tip_link {tip!r}"
            problems.append(
                Problem(
                    where,
                    f"{name}: joint {moving[k].name!r} and {nxt} are at the same point: the link "
                    "has no length to measure payload positions along",
                )
            )
    if len(problems) > before:
        return None
    return UrdfRobot(
        path=str(path),
        text=text,
        base_link=base,
        tip_link=tip,
        joints=tuple(j.name for j in moving),
        child_links=tuple(j.child for j in moving),
        axes=tuple(unit(j.axis) for j in moving),
        segments=tuple(segments),
        bodies=tuple(
            LinkBody(m, one[0] if len(one) == 1 else (mo[0] / m, mo[1] / m, mo[2] / m))
            for m, mo, one in zip(masses, moments, single, strict=True)
        ),
        owner=tuple(sorted((ln, carrier(ln)[0]) for ln in links)),
        gravity=robot["gravity"],
    )
