"""A robot described by a URDF file: the serial chain of revolute joints the SEAs drive.

``robot: {urdf: robots/arm.urdf, base_link: base, tip_link: tool, gravity: 9.81}`` (the path
relative to the spec file, or ``package://PKG/...``: ``seadesign.spec.urdf_package``) names the
chain from ``base_link`` to ``tip_link``; the spec's ``joints[].name`` are its revolute (or
continuous) joints in order from the base, one SEA each. URDF conventions hold: SI units, the
joint frame is the child link's frame, ``axis`` in that frame, gravity along the world's -z, the
URDF's root link is the world (fixed). Movable joints outside the chain (a gripper's) are
locked, at zero or at their ``robot.locked_joints`` position: what they carry moves rigidly with
the chain link they hang on (the engines see them as fixed joints, ``urdf_text``). Links may be
massless (a tool frame); a joint that moves no mass at all, its own link and everything beyond
it, is refused. The tip link may sit at the last joint's origin: payloads there are placed by
``scenarios[].payloads[].offset`` (m, in the link's frame).

The plane of contact: a ball (``scenarios[].ball.center``) and the tip positions, velocities and
contact forces that simulate reports are in the world's **x-z plane** (``[x, z]``, z up), and
in-plane rotation rates are about **-y** (counterclockwise with x to the right and z up, the
planar chain's sense: joints about ``0 -1 0`` turn like ``robot.links`` joints). Contact needs an
arm that moves in that plane (every joint axis along the world's y at the zero posture, hence at
every posture): the ball is then the disc of the planar chain. For any other arm a ball is
refused (``urdf_checks``), never projected.

Only the standard library's XML parser is used here (the dynamics come from adam-robotics, in
``seadesign.plants.urdf_dynamics``); every problem is reported with its field path. The file is
read as a tree in ``urdf_tree``, its frames are ``urdf_frames``' poses, and what each joint of
the chain moves is summed in ``urdf_bodies``; this module finds the chain and checks its joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from seadesign.errors import Problem
from seadesign.spec.urdf_bodies import LinkBody, carriers, moved_bodies, segments
from seadesign.spec.urdf_frames import Vec3, unit
from seadesign.spec.urdf_joints import check_locked, world_axis
from seadesign.spec.urdf_package import describe_search, resolve_uri, search_roots
from seadesign.spec.urdf_text import engine_text
from seadesign.spec.urdf_tree import (
    URDF_FIELD,
    Joint,
    JointLimit,
    Tree,
    parse_robot,
    read_tree,
    read_urdf,
)

#: URDF joint types an SEA can drive (``continuous`` is a revolute joint without limits).
REVOLUTE_TYPES = ("revolute", "continuous")


@dataclass(frozen=True)
class UrdfRobot:
    """A validated URDF chain. ``text`` is the file's XML; ``segments[i]`` the vector, in the
    frame of joint i's child link, from joint i's origin to joint i+1's (the tip link's origin for
    the last joint; it may be zero): the link's direction and length (payload positions are
    measured along it). ``mass_scale``/``inertia_scale`` (per joint, default 1) scale the masses
    and inertias of the bodies each joint moves (the simulated plant's uncertainty). ``locked``:
    the positions of the movable joints outside the chain; ``package_roots``/``base_dir``: where
    ``package://`` mesh URIs and relative mesh paths resolve (``urdf_package``; no roots unless
    the spec gives ``robot.package_dirs``: meshes are for viewing, and only then kept); ``planar``:
    every joint axis along the world's y (the arm moves in the x-z plane of contact)."""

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
    locked: tuple[tuple[str, float], ...] = ()
    limits: tuple[JointLimit, ...] = ()
    planar: bool = True
    package_roots: tuple[str, ...] = ()
    base_dir: str = "."

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def lengths(self) -> tuple[float, ...]:
        return tuple(math.sqrt(sum(c * c for c in s)) for s in self.segments)

    def scales(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        ones = (1.0,) * self.n
        return (self.mass_scale or ones, self.inertia_scale or ones)

    def scaled_text(self, geometry: bool = False) -> str:
        """The URDF the engines see (``urdf_text.engine_text``): every moving body's mass and
        inertia scaled, joint axes normalised, joints outside the chain fixed at their locked
        positions, only rigid-body elements kept; with ``geometry`` (MuJoCo) and
        ``robot.package_dirs`` the visuals and collisions whose meshes resolve, else none."""
        ms, js = self.scales()
        owner = dict(self.owner)

        def scale(link: str) -> tuple[float, float]:
            i = owner.get(link, -1)
            return (ms[i], js[i]) if i >= 0 else (1.0, 1.0)

        resolve = None
        if geometry and self.package_roots:
            roots, base = [Path(r) for r in self.package_roots], Path(self.base_dir)

            def resolve(uri: str) -> Path | None:
                return resolve_uri(uri, roots, base)

        return engine_text(self.text, self.joints, dict(self.locked), scale, resolve)


def check_robot_keys(robot: dict[str, Any], problems: list[Problem]) -> None:
    """``base_link`` and ``tip_link`` come with ``urdf``, and only with it (as do
    ``package_dirs`` and ``locked_joints``)."""
    for key in ("base_link", "tip_link"):
        if "urdf" in robot and key not in robot:
            problems.append(Problem(f"robot.{key}", "required with urdf"))
    for key in ("base_link", "tip_link", "package_dirs", "locked_joints"):
        if "links" in robot and key in robot:
            problems.append(Problem(f"robot.{key}", "only with urdf (links start at the origin)"))


def _read(
    robot: dict[str, Any], base_dir: Path, problems: list[Problem]
) -> tuple[Path, list[Path], str | None]:
    """``(path, package roots, text)`` of ``robot.urdf``: the path resolved
    (``urdf_package``), the text None (with a problem) if it cannot be found or read."""
    name = robot["urdf"]
    roots = search_roots(robot.get("package_dirs") or [], base_dir)
    if name.startswith(("package://", "file://")):
        found = resolve_uri(name, roots, base_dir)
        if found is None:
            detail = describe_search(name, roots) if name.startswith("package://") else "no file"
            problems.append(Problem(URDF_FIELD, f"{name}: {detail}"))
            return Path(name), roots, None
        return found, roots, read_urdf(found, name, problems)
    path = base_dir / name
    return path, roots, read_urdf(path, name, problems)


def load_urdf_robot(
    robot: dict[str, Any],
    joint_names: list[str],
    spec_source: str,
    problems: list[Problem],
    text: str | None = None,
) -> UrdfRobot | None:
    """Read and check the URDF of a validated ``robot`` section; None (with problems) if bad.

    ``spec_source`` is the spec file's path (the URDF path is relative to its directory);
    ``text`` (optional) is the URDF's content when it travels with a design document. The steps:
    read and parse the file (``urdf_tree``), find the chain from ``base_link`` to ``tip_link``
    and check its joints against the spec's, then sum what each joint moves (``urdf_bodies``);
    each step runs only on a file that passed the ones before."""
    before = len(problems)
    base_dir = Path(spec_source).parent if spec_source else Path(".")
    name = robot["urdf"]
    if text is None:
        path, roots, text = _read(robot, base_dir, problems)
        if text is None:
            return None
    else:
        path, roots = base_dir / name, search_roots(robot.get("package_dirs") or [], base_dir)
    root = parse_robot(text, name, problems)
    if root is None:
        return None
    tree = read_tree(root, name, problems)
    if len(problems) > before:
        return None

    base, tip = robot["base_link"], robot["tip_link"]
    _check_ends(tree, base, tip, name, problems)
    if len(problems) > before:
        return None
    chain = _chain(tree, base, tip, name, problems)
    if chain is None:
        return None
    _check_fixed_base(tree, base, problems)
    moving = [j for j in chain if j.type != "fixed"]
    _check_sea_joints(moving, tree, joint_names, base, tip, name, problems)
    _check_axes(moving, name, problems)
    locked = check_locked(robot.get("locked_joints") or {}, tree, moving, name, problems)
    if len(problems) > before:
        return None

    carried = carriers(tree.links, tree.parent_joint, moving)
    bodies = moved_bodies(tree.links, carried, moving, name, problems)
    if bodies is None:
        return None
    return UrdfRobot(
        path=str(path),
        text=text,
        base_link=base,
        tip_link=tip,
        joints=tuple(j.name for j in moving),
        child_links=tuple(j.child for j in moving),
        axes=tuple(unit(j.axis) for j in moving),
        segments=segments(moving, carried, tip),
        bodies=bodies,
        owner=tuple(sorted((ln, carried[ln][0]) for ln in tree.links)),
        gravity=robot["gravity"],
        locked=locked,
        limits=tuple(j.limit for j in moving),
        planar=all(_along_y(world_axis(tree, j)) for j in moving),
        package_roots=tuple(str(r) for r in roots) if robot.get("package_dirs") else (),
        base_dir=str(path.parent),
    )


#: How far from the world's y a joint axis may be (|x|, |z| of the unit axis) and the arm
#: still count as planar in x-z: round-off of URDF rpy values written to ~11 digits.
PLANAR_TOLERANCE = 1e-9


def _along_y(a: Vec3) -> bool:
    return abs(a[0]) <= PLANAR_TOLERANCE and abs(a[2]) <= PLANAR_TOLERANCE


def _check_ends(tree: Tree, base: str, tip: str, name: str, problems: list[Problem]) -> None:
    """``base_link`` and ``tip_link`` are links of the file."""
    known = ", ".join(sorted(tree.links))
    for key, ln in (("base_link", base), ("tip_link", tip)):
        if ln not in tree.links:
            problems.append(Problem(f"robot.{key}", f"no link {ln!r} in {name} (links: {known})"))


def _chain(
    tree: Tree, base: str, tip: str, name: str, problems: list[Problem]
) -> list[Joint] | None:
    """The joints from ``base`` to ``tip``, base first (up from the tip, parent joint by parent
    joint); None (with a problem) if the tip does not hang below the base."""
    chain: list[Joint] = []
    at = tip
    seen: set[str] = set()
    while at != base:
        if at in seen or at not in tree.parent_joint:
            problems.append(
                Problem(
                    "robot.tip_link",
                    f"link {tip!r} does not hang below base_link {base!r} in {name}",
                )
            )
            return None
        seen.add(at)
        chain.append(tree.parent_joint[at])
        at = tree.parent_joint[at].parent
    chain.reverse()
    return chain


def _check_fixed_base(tree: Tree, base: str, problems: list[Problem]) -> None:
    """Above the base: fixed joints only (the base is the world)."""
    at = base
    while at in tree.parent_joint:
        j = tree.parent_joint[at]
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


def _check_sea_joints(
    moving: list[Joint],
    tree: Tree,
    joint_names: list[str],
    base: str,
    tip: str,
    name: str,
    problems: list[Problem],
) -> None:
    """The spec's joints are the chain's revolute joints, in order from the base (one SEA
    each); a moving joint of another type on the chain is refused."""
    start = len(problems)
    revolute = [j.name for j in moving if j.type in REVOLUTE_TYPES]
    for j in moving:
        if j.type not in REVOLUTE_TYPES and j.name not in joint_names:
            problems.append(
                Problem(
                    URDF_FIELD,
                    f"{name}: joint {j.name!r} on the chain is {j.type}: only revolute joints "
                    "(each with an SEA) and fixed joints are supported",
                )
            )
    joints = tree.joints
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
        p.path.startswith("joints[") for p in problems[start:]
    ):
        problems.append(
            Problem(
                "joints",
                f"the chain from {base!r} to {tip!r} of {name} has {len(revolute)} revolute "
                f"joint(s) ({', '.join(revolute) or 'none'}), the spec declares "
                f"{len(joint_names)}: one SEA per joint",
            )
        )


def _check_axes(moving: list[Joint], name: str, problems: list[Problem]) -> None:
    """Every moving joint has a non-zero axis."""
    for j in moving:
        norm = math.sqrt(sum(c * c for c in j.axis))
        if not norm > 1e-9:
            problems.append(Problem(URDF_FIELD, f"{name}: joint {j.name!r} has a zero axis"))
