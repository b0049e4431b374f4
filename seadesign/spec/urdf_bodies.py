"""What each moving joint of a URDF chain carries: the links that move with it (through fixed
joints) and their poses in its frame, their masses and centres of mass summed into one body per
joint, and the segment from each joint to the next (the link's direction and length)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

from seadesign.errors import Problem
from seadesign.spec.urdf_frames import IDENTITY, Pose, Vec3, compose, parse_origin, rotate
from seadesign.spec.urdf_tree import URDF_FIELD, Joint

#: Which moving joint carries a link (its index in the chain's moving joints, -1: fixed to the
#: world) and the link's pose in that joint's (child link's) frame.
Carrier = tuple[int, Pose]


@dataclass(frozen=True)
class LinkBody:
    """The rigid body moved by one chain joint: its mass (kg) and centre of mass in the joint's
    (child link's) frame, summed over the links rigidly attached to it."""

    mass: float
    com: Vec3


def carriers(
    links: Iterable[str], parent_joint: dict[str, Joint], moving: list[Joint]
) -> dict[str, Carrier]:
    """The carrier of every link: up the tree through fixed joints (composing their origins)
    to the first moving joint, or to the root (the world)."""
    index = {j.name: i for i, j in enumerate(moving)}
    carried: dict[str, Carrier] = {}

    def carrier(ln: str) -> Carrier:
        """The carrier of ``ln``, memoised in ``carried``."""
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

    for ln in links:
        carrier(ln)
    return carried


class _Inertial(NamedTuple):
    """A link's ``<inertial>`` as written: the mass (nan if absent) and its text (for
    messages), the centre of mass in the link's frame and the inertia's diagonal ixx, iyy, izz
    (zeros without an ``<inertia>``)."""

    mass: float
    given: str | None
    com: Vec3
    diag: list[float]


def _read_inertial(inertial: ET.Element) -> _Inertial:
    """The numbers of an ``<inertial>`` element; ValueError if one is not a number."""
    mass_el = inertial.find("mass")
    m = float(mass_el.get("value", "nan")) if mass_el is not None else math.nan
    com_local = parse_origin(inertial.find("origin"))[1]
    inertia_el = inertial.find("inertia")
    diag = [
        float(inertia_el.get(key, "nan")) if inertia_el is not None else 0.0
        for key in ("ixx", "iyy", "izz")
    ]
    given = mass_el.get("value") if mass_el is not None else "none"
    return _Inertial(m, given, com_local, diag)


def _check_inertial(
    values: _Inertial, ln: str, joint: str, name: str, problems: list[Problem]
) -> bool:
    """Whether a moving link's mass is finite and >= 0 (a massless frame link, such as a tool
    frame, is fine) and its inertia's diagonal finite and >= 0 (a problem for the first that is
    not)."""
    if not math.isfinite(values.mass) or values.mass < 0.0:
        problems.append(
            Problem(
                URDF_FIELD,
                f"{name}: link {ln!r} (moved by joint {joint!r}): mass must be "
                f"finite and >= 0, got {values.given}",
            )
        )
        return False
    if not all(math.isfinite(d) and d >= 0.0 for d in values.diag):
        problems.append(
            Problem(
                URDF_FIELD,
                f"{name}: link {ln!r}: inertia ixx, iyy, izz must be finite and >= 0, got "
                f"{values.diag}",
            )
        )
        return False
    return True


def moved_bodies(
    links: dict[str, ET.Element],
    carried: dict[str, Carrier],
    moving: list[Joint],
    name: str,
    problems: list[Problem],
) -> tuple[LinkBody, ...] | None:
    """Per moving joint, the links it carries as one body: ``m = sum m_b`` and ``com = sum m_b
    c_b / m`` (a lone body's centre kept exact), ``c_b`` in the joint's frame. None (with
    problems) if an inertial is bad or a joint moves no mass (its inertia would be zero)."""
    start = len(problems)
    masses = [0.0] * len(moving)
    moments = [[0.0, 0.0, 0.0] for _ in moving]
    single: list[list[Vec3]] = [[] for _ in moving]  # a lone body's centre, kept exact
    for ln, el in links.items():
        k, pose = carried[ln]
        inertial = el.find("inertial")
        if inertial is None:
            continue
        try:
            values = _read_inertial(inertial)
        except ValueError as err:
            problems.append(Problem(URDF_FIELD, f"{name}: link {ln!r}: {err}"))
            continue
        if k < 0 or not _check_inertial(values, ln, moving[k].name, name, problems):
            continue
        m = values.mass
        cw = rotate(pose[0], values.com)
        cw = (cw[0] + pose[1][0], cw[1] + pose[1][1], cw[2] + pose[1][2])
        masses[k] += m
        single[k].append(cw)
        for a in range(3):
            moments[k][a] += m * cw[a]
    beyond = 0.0  # what joint k moves: its own body and every body beyond it
    for k in reversed(range(len(moving))):
        beyond += masses[k]
        if beyond <= 0.0 and not any(p.path == URDF_FIELD for p in problems[start:]):
            j = moving[k]
            problems.append(
                Problem(
                    URDF_FIELD,
                    f"{name}: nothing moved by joint {j.name!r} has mass (link {j.child!r} and "
                    "every link beyond it): the joint would move no inertia",
                )
            )
            break
    if len(problems) > start:
        return None
    return tuple(
        LinkBody(m, _centre(m, mo, one)) for m, mo, one in zip(masses, moments, single, strict=True)
    )


def _centre(m: float, moment: list[float], single: list[Vec3]) -> Vec3:
    """``sum m_b c_b / m``; a lone body's centre exact; the joint's origin for a massless one."""
    if len(single) == 1:
        return single[0]
    if m <= 0.0:
        return (0.0, 0.0, 0.0)
    return (moment[0] / m, moment[1] / m, moment[2] / m)


def segments(moving: list[Joint], carried: dict[str, Carrier], tip: str) -> tuple[Vec3, ...]:
    """Per moving joint, the vector in its frame from its origin to the next one's (to the tip
    link's origin for the last). It may be zero (a tip link at the last joint's origin):
    payloads on such a link are placed by an offset (``urdf_checks``)."""
    out: list[Vec3] = []
    for k in range(len(moving)):
        end = moving[k + 1].parent if k + 1 < len(moving) else tip
        kk, pose = carried[end]
        if k + 1 < len(moving):
            pose = compose(pose, moving[k + 1].origin)
        assert kk == k
        out.append(pose[1])
    return tuple(out)
