"""The one rewrite of a URDF's text that the dynamics engines (adam-robotics, MuJoCo) see.

Public robot descriptions carry more than the rigid-body model: ``<transmission>``,
``<gazebo>``, custom ``<dynamics>`` attributes, meshes behind ``package://`` URIs, and movable
joints outside the arm's chain (grippers). ``engine_text`` turns such a file into the model the
SEA plant means, in one place:

* **only the rigid-body elements are kept** (``KEPT``: links with their inertials, joints with
  origin, parent, child, axis and limit; geometry only on request); every other element and
  attribute is dropped, so adam's parser prints no ``Unknown tag``/``Unknown attribute`` lines
  (it writes them to stdout, in the middle of a command's output); a ``<limit>`` without
  ``effort`` or ``velocity`` gets 0 (adam's parser refuses it otherwise; the SEA plant uses
  neither);
* **every movable joint outside the chain becomes ``type="fixed"``**, at zero or at its
  ``robot.locked_joints`` position ``s``: the joint's origin ``(R, t)`` becomes ``(R, t + s R a)``
  for a prismatic joint of unit axis ``a`` and ``(R Rot(a, s), t)`` for a revolute one. This is
  what the dynamics mean by a joint the SEAs do not drive, and it avoids adam-robotics 0.5.0's
  failure on movable joints left out of its joint list (``mass_matrix``: "Matrix product with
  incompatible dimensions"; ``tests/test_public_robots.py`` pins it);
* the masses and inertias of the bodies each chain joint moves are scaled, and joint axes
  normalised (as before: ``UrdfRobot.scaled_text``);
* ``<visual>``/``<collision>`` geometry is dropped for adam (dynamics never need it); for MuJoCo
  (given ``robot.package_dirs``) it is kept where every mesh it names resolves to a file MuJoCo
  reads (``urdf_package.resolve_uri``, ``MESH_FORMATS``), the URI rewritten to that file's
  absolute path, and dropped otherwise.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from pathlib import Path

from seadesign.spec.urdf_frames import Mat3, matmul, parse_origin, parse_vec3, rotate

_GEOMETRY = {"box", "cylinder", "sphere", "mesh"}

#: Per element: the attributes and child elements kept (everything else is dropped).
KEPT: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    k: (frozenset(a), frozenset(c))
    for k, (a, c) in {
        "robot": ({"name"}, {"link", "joint", "material"}),
        "link": ({"name"}, {"inertial", "visual", "collision"}),
        "inertial": ((), {"origin", "mass", "inertia"}),
        "origin": ({"xyz", "rpy"}, ()),
        "mass": ({"value"}, ()),
        "inertia": ({"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}, ()),
        "joint": ({"name", "type"}, {"origin", "parent", "child", "axis", "limit"}),
        "parent": ({"link"}, ()),
        "child": ({"link"}, ()),
        "axis": ({"xyz"}, ()),
        "limit": ({"lower", "upper", "effort", "velocity"}, ()),
        "visual": ({"name"}, {"origin", "geometry", "material"}),
        "collision": ({"name"}, {"origin", "geometry"}),
        "geometry": ((), _GEOMETRY),
        "box": ({"size"}, ()),
        "cylinder": ({"radius", "length"}, ()),
        "sphere": ({"radius"}, ()),
        "mesh": ({"filename", "scale"}, ()),
        "material": ({"name"}, {"color"}),
        "color": ({"rgba"}, ()),
    }.items()
}

#: Mesh files MuJoCo reads (a COLLADA ``.dae``, common for visuals, it does not).
MESH_FORMATS = (".stl", ".obj", ".msh")

#: Joint types that move (everything but ``fixed``); outside the chain they are locked.
MOVABLE = ("revolute", "continuous", "prismatic", "floating", "planar")


def prune(el: ET.Element) -> None:
    """Drop, recursively, every attribute and child element of ``el`` that ``KEPT`` does not
    list for its tag."""
    attrs, children = KEPT.get(el.tag, (frozenset(), frozenset()))
    for key in [k for k in el.attrib if k not in attrs]:
        del el.attrib[key]
    for child in list(el):
        if child.tag in children:
            prune(child)
        else:
            el.remove(child)


def axis_rotation(a: tuple[float, float, float], s: float) -> Mat3:
    """Rodrigues: the rotation by ``s`` about the unit axis ``a``,
    ``R = I cos s + sin s [a]x + (1 - cos s) a a^T``."""
    c, sn, x, y, z = math.cos(s), math.sin(s), a[0], a[1], a[2]
    C = 1.0 - c
    return (
        (c + x * x * C, x * y * C - z * sn, x * z * C + y * sn),
        (y * x * C + z * sn, c + y * y * C, y * z * C - x * sn),
        (z * x * C - y * sn, z * y * C + x * sn, c + z * z * C),
    )


def matrix_rpy(R: Mat3) -> tuple[float, float, float]:
    """URDF's roll-pitch-yaw of ``R = Rz(y) Ry(p) Rx(r)`` (the inverse of
    ``urdf_frames.rpy_matrix``; at the singularity |p| = pi/2 the roll is taken as 0)."""
    p = math.asin(max(-1.0, min(1.0, -R[2][0])))
    if abs(R[2][0]) < 1.0 - 1e-12:
        return (math.atan2(R[2][1], R[2][2]), p, math.atan2(R[1][0], R[0][0]))
    return (0.0, p, math.atan2(-R[0][1], R[1][1]))


def lock_joint(joint: ET.Element, position: float) -> None:
    """Make ``joint`` fixed at ``position`` (m along a prismatic axis, rad about a revolute
    one): its origin moved as the module docstring says, its axis and limits dropped."""
    kind = joint.get("type", "")
    origin = joint.find("origin")
    axis_el = joint.find("axis")
    a = parse_vec3(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0))
    norm = math.sqrt(sum(c * c for c in a))
    a = (a[0] / norm, a[1] / norm, a[2] / norm) if norm > 0.0 else (1.0, 0.0, 0.0)
    R, t = parse_origin(origin)
    if position != 0.0 and kind == "prismatic":
        d = rotate(R, a)
        t = (t[0] + position * d[0], t[1] + position * d[1], t[2] + position * d[2])
    elif position != 0.0 and kind in ("revolute", "continuous"):
        R = matmul(R, axis_rotation(a, position))
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", " ".join(repr(float(c)) for c in t))
    origin.set("rpy", " ".join(repr(float(c)) for c in matrix_rpy(R)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit"):
        for el in joint.findall(tag):
            joint.remove(el)


def _normalise_axes(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        axis = joint.find("axis")
        if axis is not None:
            a = parse_vec3(axis.get("xyz"), (1.0, 0.0, 0.0))
            norm = math.sqrt(sum(c * c for c in a))
            axis.set("xyz", " ".join(repr(float(c / norm)) for c in a))


def _geometry(root: ET.Element, resolve: Callable[[str], Path | None] | None) -> None:
    """Drop every visual and collision (``resolve`` None), or those naming a mesh that does not
    resolve (the others' mesh file names made absolute)."""
    for link in root.findall("link"):
        for el in [e for e in link if e.tag in ("visual", "collision")]:
            meshes = el.findall("geometry/mesh")
            found = [resolve(m.get("filename", "")) for m in meshes] if resolve else None
            if (
                found is None
                or el.find("geometry") is None
                or any(f is None or f.suffix.lower() not in MESH_FORMATS for f in found)
            ):
                link.remove(el)
                continue
            for m, f in zip(meshes, found, strict=True):
                m.set("filename", str(f))


def engine_text(
    text: str,
    chain: tuple[str, ...],
    locked: Mapping[str, float],
    scale: Callable[[str], tuple[float, float]],
    resolve: Callable[[str], Path | None] | None = None,
) -> str:
    """The text of the module docstring from the URDF ``text``: ``chain`` the joints the SEAs
    drive, ``locked`` the positions of joints outside it (default 0), ``scale(link)`` a link's
    (mass, inertia) factors, ``resolve`` (MuJoCo) a mesh URI's file or None (None: no
    geometry at all)."""
    root = ET.fromstring(text)
    prune(root)
    for link in root.findall("link"):
        ms, js = scale(link.get("name", ""))
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        if mass is not None and ms != 1.0:
            mass.set("value", repr(float(mass.get("value", "0")) * float(ms)))
        inertia = inertial.find("inertia")
        if inertia is not None and js != 1.0:
            for key in KEPT["inertia"][0]:
                inertia.set(key, repr(float(inertia.get(key, "0")) * float(js)))
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if name not in chain and joint.get("type", "") in MOVABLE:
            lock_joint(joint, float(locked.get(name, 0.0)))
    for limit in root.findall("joint/limit"):  # urdf_parser_py requires both (not the spec)
        for key in ("effort", "velocity"):
            limit.set(key, limit.get(key, "0"))
    _normalise_axes(root)
    _geometry(root, resolve)
    return ET.tostring(root, encoding="unicode")
