"""The link side of the arm, symbolically (CasADi SX): its pose at ``(q, v)`` (joint points,
link directions, absolute rates, tip velocity), Lagrange's equations ``M q'' + h = tau`` of the
chain and its gravity potential, with the kinematics, bodies and recursions of
``seadesign.plants.symbolic``'s module docstring. A planar chain's are evaluated here; a URDF
arm's come from adam-robotics (``seadesign.plants.urdf_dynamics``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from seadesign.plants import urdf_dynamics
from seadesign.plants.parameters import ArmParameters

Vec = tuple[ca.SX, ca.SX]


@dataclass(frozen=True)
class _Body:
    """A point mass with rotational inertia ``inertia`` about itself, fixed on link ``link`` at
    ``distance`` from its joint; ``mass`` is a number (link) or a symbol (payload). Numbers stay
    Python floats so that sums of constants fold before they reach the expression graph."""

    mass: ca.SX | float
    link: int
    distance: float
    inertia: float


def _bodies(p: ArmParameters, w: ca.SX) -> list[_Body]:
    """The links' centres of mass, then the payload slots (masses ``w``)."""
    out: list[_Body] = [_Body(lk.mass, i, lk.com, lk.inertia) for i, lk in enumerate(p.links)]
    out += [_Body(w[s], sl.link, sl.distance, 0.0) for s, sl in enumerate(p.payload_slots)]
    return out


def _cross(a: Vec, b: Vec) -> ca.SX:
    """Planar cross product ``a_x b_y - a_y b_x``."""
    return a[0] * b[1] - a[1] * b[0]


@dataclass(frozen=True)
class Pose:
    """Directions ``e_i``, absolute rates ``theta_i'``, joint points ``o_0..o_n`` (base to
    tip) and the tip velocity, at ``(q, v)``."""

    directions: list[Vec]
    rates: list[ca.SX]
    points: list[Vec]
    tip_velocity: Vec
    q: ca.SX | None = None  # URDF arms: the coordinates (their kinematics are adam's)
    v: ca.SX | None = None


def pose(p: ArmParameters, q: ca.SX, v: ca.SX) -> Pose:
    """The chain at ``(q, v)``: ``theta_i = q_0 + ... + q_i``, ``o_{i+1} = o_i + l_i e_i``."""
    if p.urdf is not None:
        corners, rate, tip_velocity = urdf_dynamics.pose(p, q, v)
        return Pose([], [rate], corners, tip_velocity, q, v)
    zero = ca.SX(0.0)
    theta, rates = [q[0]], [v[0]]
    for i in range(1, p.n_joints):
        theta.append(theta[-1] + q[i])
        rates.append(rates[-1] + v[i])
    e = [(ca.cos(t), ca.sin(t)) for t in theta]
    points: list[Vec] = [(zero, zero)]
    vel: Vec = (zero, zero)
    for i, link in enumerate(p.links):
        (c, s), o = e[i], points[-1]
        points.append((o[0] + link.length * c, o[1] + link.length * s))
        r = rates[i] * link.length
        vel = (vel[0] - r * s, vel[1] + r * c)
    return Pose(e, rates, points, vel)


def chain(
    p: ArmParameters,
    pose: Pose,
    w: ca.SX,
    tip_force: Vec,
    tip_moment: ca.SX | None = None,
) -> tuple[ca.SX, ca.SX]:
    """``(M, h)`` with ``M q'' + h = tau``: Lagrange's equations of the chain by O(n) recursions.

    ``tip_moment`` (optional) is a moment on the last link (absolute, about any point): it
    enters every joint's ``h_i`` as ``-tip_moment``.

    For point masses ``m_b`` at ``p_b`` and link rotations ``theta_i`` (a scalar in the plane,
    so there is no gyroscopic term), Lagrange's equations with the T and V of ``symbolic``'s
    module docstring are ``M q'' + h = tau`` with

        M = sum_b m_b Jv_b^T Jv_b + sum_i I_i Jw_i^T Jw_i,
        h = C q' + g - J_tip^T F_tip = sum_b Jv_b^T f_b - J_tip^T F_tip,
        f_b = m_b (a_b + g e_y),

    where ``a_b = Jv_b' q'`` is the velocity-product acceleration, for a planar chain ``a_b =
    -sum_{j < i} theta_j'^2 l_j e_j - theta_i'^2 d_b e_i``, and column j of ``Jv_b`` is
    ``perp(p_b - o_j)``, so ``Jv_bj . f = (p_b - o_j) x f``. Backward over the links, with the
    force ``F_i`` acting beyond joint i (``F_n = -F_tip`` at the tip) and, about joint i, the
    mass ``S_i``, first moment ``R_i = sum m_b (p_b - o_i)`` and inertia ``Q_i = sum m_b |p_b -
    o_i|^2 + sum_{j >= i} I_j`` of everything beyond it:

        h_i = h_{i+1} + e_i x (l_i F_{i+1} + sum_{b on i} d_b f_b),  F_i = F_{i+1} + sum f_b,
        Q_i = Q_{i+1} + 2 l_i e_i . R_{i+1} + l_i^2 S_{i+1} + sum_{b on i} (m_b d_b^2 + I_b),
        R_i = R_{i+1} + (S_{i+1} l_i + sum_{b on i} m_b d_b) e_i,   S_i = S_{i+1} + sum m_b,
        M_ii = Q_i,   M_ji = M_ij = Q_i + (o_i - o_j) . R_i   (j < i).

    A URDF arm's ``(M, h)`` are adam-robotics' (``urdf_dynamics.chain``). The steps:
    ``_body_forces`` (forward), ``_backward`` and ``_mass_matrix``.
    """
    if p.urdf is not None:
        assert pose.q is not None and pose.v is not None
        return urdf_dynamics.chain(p, pose.q, pose.v, w, tip_force, tip_moment)
    bodies = _bodies(p, w)
    on_link = [[b for b in bodies if b.link == i] for i in range(p.n_joints)]
    forces = _body_forces(p, pose, on_link)
    beyond = _backward(p, pose.directions, on_link, forces, tip_force, tip_moment)
    return _mass_matrix(p, pose.directions, beyond), ca.vertcat(*beyond.h)


def _body_forces(p: ArmParameters, pose: Pose, on_link: list[list[_Body]]) -> list[list[Vec]]:
    """Forward, base to tip: the velocity-product acceleration of the joints, ``a_{o,i+1} =
    a_{o,i} - theta_i'^2 l_i e_i``, and per link the forces of its bodies, ``f_b = m_b (a_{o,i}
    - theta_i'^2 d_b e_i + g e_y)``."""
    e, rates = pose.directions, pose.rates
    zero = ca.SX(0.0)
    ao: Vec = (zero, zero)
    forces: list[list[Vec]] = []
    for i, link in enumerate(p.links):
        w2 = rates[i] ** 2
        fs = []
        for b in on_link[i]:
            c = w2 * b.distance
            fs.append((b.mass * (ao[0] - c * e[i][0]), b.mass * (ao[1] - c * e[i][1] + p.gravity)))
        forces.append(fs)
        c = w2 * link.length
        ao = (ao[0] - c * e[i][0], ao[1] - c * e[i][1])
    return forces


class _Beyond(NamedTuple):
    """Per joint i, of everything beyond it: the bias torque ``h_i``, the inertia ``Q_i`` and
    the first moment ``R_i`` about joint i."""

    h: list[ca.SX]
    Q: list[ca.SX]
    R: list[Vec]


def _backward(
    p: ArmParameters,
    e: list[Vec],
    on_link: list[list[_Body]],
    forces: list[list[Vec]],
    tip_force: Vec,
    tip_moment: ca.SX | None,
) -> _Beyond:
    """Backward, tip to base: the bias torques and the composite-inertia terms by the
    recursions for ``h_i``, ``F_i``, ``Q_i``, ``R_i`` and ``S_i`` of ``chain``'s docstring."""
    n = p.n_joints
    zero = ca.SX(0.0)
    F: Vec = (-tip_force[0], -tip_force[1])
    h: list[ca.SX] = [zero] * n
    Q: list[ca.SX] = [zero] * n
    R: list[Vec] = [(zero, zero)] * n
    h_next, Q_next, R_next = zero, zero, (zero, zero)
    if tip_moment is not None:
        h_next = -tip_moment
    S: ca.SX | float = 0.0
    for i in reversed(range(n)):
        link, ei = p.links[i], e[i]
        lever = (link.length * F[0], link.length * F[1])
        for b, f in zip(on_link[i], forces[i], strict=True):
            lever = (lever[0] + b.distance * f[0], lever[1] + b.distance * f[1])
            F = (F[0] + f[0], F[1] + f[1])
        h[i] = h_next + _cross(ei, lever)
        own_inertia = sum((b.mass * b.distance**2 + b.inertia for b in on_link[i]), 0.0)
        Q[i] = (
            Q_next
            + 2.0 * link.length * (ei[0] * R_next[0] + ei[1] * R_next[1])
            + (link.length**2 * S + own_inertia)
        )
        coeff = S * link.length + sum((b.mass * b.distance for b in on_link[i]), 0.0)
        R[i] = (R_next[0] + coeff * ei[0], R_next[1] + coeff * ei[1])
        S = S + sum((b.mass for b in on_link[i]), 0.0)
        h_next, Q_next, R_next = h[i], Q[i], R[i]
    return _Beyond(h, Q, R)


def _mass_matrix(p: ArmParameters, e: list[Vec], beyond: _Beyond) -> ca.SX:
    """``M_ii = Q_i``, ``M_ji = M_ij = Q_i + (o_i - o_j) . R_i`` (j < i)."""
    n = p.n_joints
    Q, R = beyond.Q, beyond.R
    zero = ca.SX(0.0)
    M = ca.SX.zeros(n, n)
    for i in range(n):
        M[i, i] = Q[i]
        d: Vec = (zero, zero)  # o_i - o_j, grown for j = i-1 down to 0
        for j in reversed(range(i)):
            lj = p.links[j].length
            d = (d[0] + lj * e[j][0], d[1] + lj * e[j][1])
            M[j, i] = Q[i] + d[0] * R[i][0] + d[1] * R[i][1]
            M[i, j] = M[j, i]
    return M


def potential(p: ArmParameters, pose: Pose, w: ca.SX) -> ca.SX:
    """Gravity potential ``g sum_b m_b y_b`` (zero at the base height)."""
    if p.urdf is not None:
        assert pose.q is not None
        return urdf_dynamics.potential(p, pose.q, w)
    return p.gravity * sum(
        (
            b.mass * (pose.points[b.link][1] + b.distance * pose.directions[b.link][1])
            for b in _bodies(p, w)
        ),
        ca.SX(0.0),
    )
