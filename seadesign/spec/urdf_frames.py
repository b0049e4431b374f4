"""The geometry of a URDF's ``<origin>`` elements, in plain floats: 3-vectors, URDF's
fixed-axis roll-pitch-yaw rotations and rigid poses (rotation, translation) with their
composition; ``seadesign.spec.urdf`` walks the chain's frames with them."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def parse_vec3(text: str | None, default: Vec3) -> Vec3:
    """The three finite numbers of an ``xyz`` or ``rpy`` attribute (``default`` if absent);
    ValueError otherwise."""
    if text is None:
        return default
    parts = [float(x) for x in text.split()]
    if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
        raise ValueError(f"expected three finite numbers, got {text!r}")
    return (parts[0], parts[1], parts[2])


def unit(a: Vec3) -> Vec3:
    """``a / |a|``."""
    norm = math.sqrt(sum(c * c for c in a))
    return (a[0] / norm, a[1] / norm, a[2] / norm)


def rpy_matrix(r: float, p: float, y: float) -> Mat3:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def rotate(R: Mat3, v: Vec3) -> Vec3:
    """``R v``."""
    return (
        R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
        R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
        R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2],
    )


def matmul(A: Mat3, B: Mat3) -> Mat3:
    """``A B``."""
    rows = [tuple(sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)) for i in range(3)]
    return (rows[0], rows[1], rows[2])  # type: ignore[return-value]


IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

#: A rigid transform (rotation, translation): x_parent = R x_child + t.
Pose = tuple[Mat3, Vec3]


def compose(a: Pose, b: Pose) -> Pose:
    """``a`` after ``b``: ``(R_a R_b, R_a t_b + t_a)``."""
    return (matmul(a[0], b[0]), tuple(x + y for x, y in zip(rotate(a[0], b[1]), a[1], strict=True)))  # type: ignore[return-value]


def parse_origin(el: ET.Element | None) -> Pose:
    """An ``<origin xyz rpy>`` element as a pose (the identity if absent); ValueError if its
    numbers are bad."""
    if el is None:
        return (IDENTITY, (0.0, 0.0, 0.0))
    xyz = parse_vec3(el.get("xyz"), (0.0, 0.0, 0.0))
    rpy = parse_vec3(el.get("rpy"), (0.0, 0.0, 0.0))
    return (rpy_matrix(*rpy), xyz)
