"""A URDF file read as a tree: its named links and the joints between them (type, parent and
child link, origin pose, axis). Every problem of the file is reported at ``robot.urdf``, the
spec field that names it; which chain of the tree the SEAs drive is ``seadesign.spec.urdf``'s."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from seadesign.errors import Problem, SpecError
from seadesign.spec.loading import read_text
from seadesign.spec.urdf_frames import Pose, Vec3, parse_origin, parse_vec3

#: The spec field that names the URDF file: where the file's own problems are reported.
URDF_FIELD = "robot.urdf"


@dataclass(frozen=True)
class JointLimit:
    """A joint's ``<limit>``: ``lower``/``upper`` (rad or m; None when absent, on a continuous
    joint, or when ``lower >= upper``: a placeholder, as in many public files, e.g. the double
    pendulum's ``lower="0" upper="0"``) and ``effort`` (N m or N; None when absent or not > 0)."""

    lower: float | None = None
    upper: float | None = None
    effort: float | None = None


@dataclass(frozen=True)
class Joint:
    """A ``<joint>``: its pose in the parent link's frame is ``origin``; ``axis`` (as written,
    not normalised) is in the child link's frame; ``limit`` its ``<limit>``."""

    name: str
    type: str
    parent: str
    child: str
    origin: Pose
    axis: Vec3
    limit: JointLimit = JointLimit()


@dataclass(frozen=True)
class Tree:
    """The file's ``<link>`` elements by name, its joints by name, and for each link the joint
    it is the child of (the root link has none)."""

    links: dict[str, ET.Element]
    joints: dict[str, Joint]
    parent_joint: dict[str, Joint]


def read_urdf(path: Path, name: str, problems: list[Problem]) -> str | None:
    """The text of the URDF at ``path`` (``name`` as the spec gives it); None (with a problem)
    if it cannot be read."""
    try:
        return read_text(path)
    except SpecError as err:
        problems.append(Problem(URDF_FIELD, f"{name} ({path}): {err.problems[0].message}"))
        return None


def parse_robot(text: str, name: str, problems: list[Problem]) -> ET.Element | None:
    """The ``<robot>`` root element of the XML ``text``; None (with a problem) if the text is
    not XML or its root is another element."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        line, col = err.position
        problems.append(
            Problem(URDF_FIELD, f"{name}: not valid XML at line {line}, column {col + 1}")
        )
        return None
    if root.tag != "robot":
        problems.append(
            Problem(URDF_FIELD, f"{name}: the root element is <{root.tag}>, expected <robot>")
        )
        return None
    return root


def read_tree(root: ET.Element, name: str, problems: list[Problem]) -> Tree:
    """The links and joints of ``root``; every link without a name and every joint without
    defined parent and child links, with bad numbers or with a child that already has a parent
    joint is a problem (and left out)."""
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        ln = el.get("name")
        if not ln:
            problems.append(Problem(URDF_FIELD, f"{name}: a <link> without a name"))
            continue
        links[ln] = el
    joints: dict[str, Joint] = {}
    parent_joint: dict[str, Joint] = {}
    for el in root.findall("joint"):
        j = _joint(el, links, name, problems)
        if j is None:
            continue
        if j.child in parent_joint:
            problems.append(
                Problem(URDF_FIELD, f"{name}: link {j.child!r} is the child of two joints")
            )
            continue
        joints[j.name] = j
        parent_joint[j.child] = j
    for j in _loop_closers(parent_joint):
        problems.append(
            Problem(
                URDF_FIELD,
                f"{name}: joint {j.name!r} closes a loop of links (its child {j.child!r} is "
                "above its parent): a URDF's links must form a tree",
            )
        )
        del joints[j.name], parent_joint[j.child]
    return Tree(links, joints, parent_joint)


def _loop_closers(parent_joint: dict[str, Joint]) -> list[Joint]:
    """One joint of every loop of links (following each link's parent joint up the tree comes
    back to the link), so that the rest of the loader only ever walks up to a root."""
    closers: list[Joint] = []
    done: set[str] = set()
    for start in parent_joint:
        path: list[str] = []
        link: str | None = start
        while link is not None and link not in done and link not in path:
            path.append(link)
            j = parent_joint.get(link)
            link = j.parent if j is not None else None
        if link is not None and link in path:  # back at a link of this walk: a loop
            closer = parent_joint[link]
            closers.append(closer)
        done.update(path)
    return closers


def _joint(
    el: ET.Element, links: dict[str, ET.Element], name: str, problems: list[Problem]
) -> Joint | None:
    """One ``<joint>`` element; None (with a problem) if its parent or child link is missing
    or its origin or axis has bad numbers."""
    jn = el.get("name") or "?"
    parent, child = el.find("parent"), el.find("child")
    p = parent.get("link") if parent is not None else None
    c = child.get("link") if child is not None else None
    if not p or not c or p not in links or c not in links:
        problems.append(
            Problem(
                URDF_FIELD,
                f"{name}: joint {jn!r} needs a parent and a child link defined in the file",
            )
        )
        return None
    try:
        origin = parse_origin(el.find("origin"))
        axis_el = el.find("axis")
        axis = parse_vec3(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0))
        limit = _limit(el.find("limit"), el.get("type", ""))
    except ValueError as err:
        problems.append(Problem(URDF_FIELD, f"{name}: joint {jn!r}: {err}"))
        return None
    return Joint(jn, el.get("type", ""), p, c, origin, axis, limit)


def _limit(el: ET.Element | None, kind: str) -> JointLimit:
    """A ``<limit>`` as ``JointLimit`` (its docstring); ValueError if a number is bad."""
    if el is None:
        return JointLimit()
    values = {}
    for key in ("lower", "upper", "effort"):
        text = el.get(key)
        v = float(text) if text is not None else math.nan
        if text is not None and math.isnan(v):
            raise ValueError(f"<limit {key}> must be a number, got {text!r}")
        values[key] = v
    lo, hi, effort = values["lower"], values["upper"], values["effort"]
    ranged = kind != "continuous" and math.isfinite(lo) and math.isfinite(hi) and lo < hi
    return JointLimit(
        lo if ranged else None,
        hi if ranged else None,
        effort if math.isfinite(effort) and effort > 0.0 else None,
    )
