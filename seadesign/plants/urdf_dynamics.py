"""The link side of a URDF arm from adam-robotics (CasADi backend, SX): M(q), C(q, q') q', g(q),
forward kinematics and Jacobians (``frame_jacobian``: not adam's), plus the point-mass payloads
and the contact's loads.

adam's ``KinDynComputations`` is floating-base: every quantity has the 6 base coordinates first.
The base is fixed here (its pose the identity: the URDF's root frame is the world), so the joint
block ``[6:, 6:]`` (``[6:]`` of vectors) is the fixed-base model. adam's ``coriolis_term`` is the
vector ``C(q, q') q'`` and ``bias_force`` is ``C q' + g``, with gravity ``kd.g = [0, 0, -g, 0,
0, 0]`` (the world's -z). Jacobians are in adam's default mixed representation: the linear rows
are the world velocity of the frame's origin, the angular rows its world angular velocity.

The plane of contact is the world's x-z plane (``seadesign.spec.urdf``): a point's plane
coordinates are ``(x, z)``, an in-plane force ``(F_x, F_z)`` acts as ``(F_x, 0, F_z)``, and the
in-plane rotation rate of the tip link is ``-omega_y`` (about -y).

A payload of mass ``w`` in slot ``(i, d, offset)`` sits in the frame of joint i's child link at
``d u_i + offset``, ``u_i`` the unit vector of the link's segment (joint i to joint i+1, or to
the tip). Its loads are those of a point mass: ``M += w J^T J``, ``h += J^T w (J' q' + g e_z)``,
``J = dp/dq`` (the derivative by CasADi's automatic differentiation of adam's kinematics).

adam is imported only here, when a URDF arm is built (its import takes ~0.3-0.8 s).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from seadesign.plants.parameters import ArmParameters
    from seadesign.spec.urdf import UrdfRobot

Vec = tuple[ca.SX, ca.SX]


@lru_cache(maxsize=16)
def kindyn(robot: UrdfRobot, gravity: float) -> Any:
    """adam's model of the (scaled) URDF with the chain's joints in order and gravity ``g``."""
    from adam.casadi import KinDynComputations

    kd = KinDynComputations(robot.scaled_text(), list(robot.joints))
    kd.g = np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0])
    return kd


def _base() -> ca.SX:
    return ca.SX.eye(4)


def frame_jacobian(robot: UrdfRobot, kd: Any, link: str, q: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(T, J)``: the 4x4 world pose of ``link`` from adam's forward kinematics and its 6 x n
    Jacobian in adam's mixed representation, computed here for every n (adam-robotics 0.5.0's
    own ``jacobian`` fails for exactly two joints: "vertcat: Mismatching number of columns").
    The linear rows are CasADi's ``jacobian`` of the frame's world position ``p(q)``; the
    angular rows are the joints' world axes, ``omega = sum_i z_i(q) q_i'`` over the chain joints
    ``i`` at or above the link's carrier (``z_i = R_i(q) a_i``, ``R_i`` the world rotation of
    joint i's child link, ``a_i`` the unit axis in it: a revolute joint's frame turns about its
    own axis, so ``z_i`` is its world axis)."""
    T = kd.forward_kinematics(link, _base(), q)
    Jv = ca.jacobian(T[0:3, 3], q)
    carrier = dict(robot.owner).get(link, -1)
    Jw = ca.SX.zeros(3, robot.n)
    for i in range(carrier + 1):
        R = kd.forward_kinematics(robot.child_links[i], _base(), q)[0:3, 0:3]
        Jw[:, i] = R @ ca.DM(list(robot.axes[i]))
    return T, ca.vertcat(Jv, Jw)


@lru_cache(maxsize=64)
def _functions(robot: UrdfRobot, gravity: float, link: str) -> ca.Function:
    """``q -> (T, J)``: the 4x4 world pose of ``link`` and its 6 x n Jacobian
    (``frame_jacobian``), the graph built once per link (building it is Python-level work, ~4 ms
    a call; the arm's Functions ask for the same frames many times) and then expanded at each
    use."""
    kd = kindyn(robot, gravity)
    q = ca.SX.sym("q", robot.n)
    T, J = frame_jacobian(robot, kd, link, q)
    return ca.Function("urdf_frame", [q], [T, J])


def _kinematic(robot: UrdfRobot) -> UrdfRobot:
    """The robot without its mass and inertia scales: its kinematics, shared by every scaled
    copy (a drawn plant, the energy certificate's massless arm)."""
    if not robot.mass_scale and not robot.inertia_scale:
        return robot
    return dataclasses.replace(robot, mass_scale=(), inertia_scale=())


def frame(p: ArmParameters, link: str, q: ca.SX) -> ca.SX:
    """The 4x4 world pose of ``link`` at ``q``."""
    assert p.urdf is not None
    T: ca.SX = _functions(_kinematic(p.urdf), p.gravity, link)(q)[0]
    return T


def plane(x: ca.SX) -> Vec:
    """Plane-of-contact coordinates ``(x, z)`` of a world point."""
    return (x[0], x[2])


def pose(p: ArmParameters, q: ca.SX, v: ca.SX) -> tuple[list[Vec], ca.SX, Vec]:
    """``(points, rate, tip_velocity)``: the joints' origins and the tip (plane coordinates, base
    to tip), the tip link's in-plane rotation rate and the tip's in-plane velocity."""
    assert p.urdf is not None
    points = [plane(frame(p, link, q)[0:3, 3]) for link in p.urdf.child_links]
    points.append(plane(frame(p, p.urdf.tip_link, q)[0:3, 3]))
    J = tip_jacobian(p, q)
    return points, -J[4, :] @ v, (J[0, :] @ v, J[2, :] @ v)


def tip_jacobian(p: ArmParameters, q: ca.SX) -> ca.SX:
    """The tip link's 6 x n Jacobian (linear world velocity, then angular)."""
    assert p.urdf is not None
    J: ca.SX = _functions(_kinematic(p.urdf), p.gravity, p.urdf.tip_link)(q)[1]
    return J


def slot_point(
    p: ArmParameters, link: int, distance: float, offset: tuple[float, ...]
) -> list[float]:
    """A payload slot's point in the frame of joint ``link``'s child link: ``distance`` along
    the link's segment plus ``offset``."""
    from seadesign.plants.parameters import PayloadSlot

    assert p.urdf is not None
    slot = PayloadSlot(link, distance, (float(offset[0]), float(offset[1]), float(offset[2])))
    point: list[float] = slot.point(p.urdf.segments[link])
    return point


def _world(p: ArmParameters, link: int, local: list[float], q: ca.SX) -> ca.SX:
    assert p.urdf is not None
    T = frame(p, p.urdf.child_links[link], q)
    return T[0:3, 0:3] @ ca.DM(local) + T[0:3, 3]


def chain(
    p: ArmParameters,
    q: ca.SX,
    v: ca.SX,
    w: ca.SX,
    tip_force: Vec,
    tip_moment: ca.SX | None,
) -> tuple[ca.SX, ca.SX]:
    """``(M, h)`` with ``M q'' + h = tau``: ``h = C q' + g`` of adam, the payloads' terms, less
    the tip force's and moment's joint torques."""
    assert p.urdf is not None
    kd = kindyn(p.urdf, p.gravity)
    n, H = p.n_joints, _base()
    M = kd.mass_matrix(H, q)[6:, 6:]
    h = kd.bias_force(H, q, ca.SX.zeros(6), v)[6:]
    if p.payload_slots:
        # Differentiated with respect to symbols, then evaluated at (q, v), which may be
        # expressions (a reference jet's Taylor polynomial).
        qs, vs = ca.SX.sym("q", n), ca.SX.sym("v", n)
        up = ca.DM([0.0, 0.0, p.gravity])
        Mp, hp = ca.SX.zeros(n, n), ca.SX.zeros(n)
        for s, slot in enumerate(p.payload_slots):
            pos = _world(p, slot.link, slot_point(p, slot.link, slot.distance, slot.offset), qs)
            Jb = ca.jacobian(pos, qs)
            acc = ca.jtimes(Jb @ vs, qs, vs)
            Mp = Mp + w[s] * (Jb.T @ Jb)
            hp = hp + Jb.T @ (w[s] * (acc + up))
        Mp, hp = ca.substitute([Mp, hp], [qs, vs], [q, v])
        M, h = M + Mp, h + hp
    if not (_is_zero(tip_force[0]) and _is_zero(tip_force[1])) or tip_moment is not None:
        J = tip_jacobian(p, q)
        h = h - J[0, :].T * tip_force[0] - J[2, :].T * tip_force[1]
        if tip_moment is not None:
            h = h + J[4, :].T * tip_moment  # the rate about -y is -omega_y
    assert M.shape == (n, n)
    return M, h


def _is_zero(x: ca.SX) -> bool:
    return bool(x.is_zero())


def potential(p: ArmParameters, q: ca.SX, w: ca.SX) -> ca.SX:
    """``g sum_b m_b z_b`` over the moving bodies (scaled masses) and the payloads; zero at the
    world's z = 0 (what is fixed to the world is left out: a constant)."""
    assert p.urdf is not None
    ms, _ = p.urdf.scales()
    V = ca.SX(0.0)
    for i, body in enumerate(p.urdf.bodies):
        V = V + body.mass * ms[i] * _world(p, i, list(body.com), q)[2]
    for s, slot in enumerate(p.payload_slots):
        V = (
            V
            + w[s]
            * _world(p, slot.link, slot_point(p, slot.link, slot.distance, slot.offset), q)[2]
        )
    return p.gravity * V
