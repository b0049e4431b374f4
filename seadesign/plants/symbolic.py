"""The arm's equations of motion, derived once symbolically with CasADi (SX) for any n.

Kinematics (relative angles, gravity along -y, base joint at the origin): with absolute link
angles ``theta_i = qm_0 + ... + qm_i`` and ``e_i = [cos theta_i, sin theta_i]``,

    o_0 = 0,   o_{i+1} = o_i + l_i e_i,   com_i = o_i + c_i e_i,   tip = o_n,

and a payload of mass ``w_s`` in slot ``s = (i, d)`` sits at ``o_i + d e_i``.

Lagrange (link side): ``T = 1/2 sum_b m_b |p_b'|^2 + 1/2 sum_i I_i theta_i'^2 = 1/2 qm'^T M qm'``
over the bodies b (link centres of mass and payloads) and ``V = g sum_b m_b y_b`` give

    M qm'' + C qm' + g(qm) = tau_s - bm qm' - f_link(qm') + J_tip^T F,

which ``seadesign.plants.link_side.chain`` evaluates by O(n) recursions (see there;
``tests/test_plants.py`` holds the literal derivation by automatic differentiation of T and V,
kept to check it). M is positive definite and solved by an unrolled Cholesky factorisation.
Motor side, spring and gearbox:

    J qJ'' = u - tau_s - bJ qJ' - f_motor(qJ') - tau_h,   tau_s = k (qJ - qm),
    tau_h' = sigma (qJ' - |qJ'| tau_h / tau_h_max)                           (Dahl; 0 if none).

Contact with the ball (centre c, radius R; tip radius r): ``d = tip - c``, ``n = d / |d|``,
``delta = R + r - |d|``, ``delta' = -n . tip'`` and, while ``delta > 0``,
``F_n = max(0, K delta + D delta')`` along ``n`` (pushes only; zero when not touching). With
friction (coefficient mu, slip velocity v_eps), regularised Coulomb along the tangent
``t = (-n_y, n_x)``:

    F_t = -mu F_n tanh(v_s / v_eps),   v_s = t . tip' - r theta_n',   F = F_n n + F_t t,

where ``v_s`` is the velocity of the tip's material point at the contact (``tip - r n``, on the
last link, which turns at the absolute rate ``theta_n'``); ``F_t`` acts there, so besides
``J_tip^T F`` it loads the last link with the moment ``-r F_t`` about the tip's centre (every
joint sees it: ``J_omega = [1, ..., 1]``). Its power ``F_t v_s`` is never positive. Kelvin-Voigt
normal force plus regularised Coulomb friction is the compliant point contact of Drake's
continuous ``MultibodyPlant`` (Stribeck friction with a stiction tolerance) and of MuJoCo-style
soft contact models; a tanh regularisation keeps the right-hand side smooth for fixed-step
RK4 (no event detection, no stick/slip switching), at the price of creep below ``v_eps``.

State ``x = [qJ, qJ', qm, qm', tau_h]`` (n each), input ``u`` (n motor torques), payload masses
``w`` (one per slot). Parameters are numbers baked into the expressions, so absent effects (zero
friction, no hysteresis, no ball) cost no operations in the simulation's hot path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from seadesign.plants import link_side, urdf_dynamics
from seadesign.plants.link_side import Pose, Vec
from seadesign.plants.parameters import ArmParameters, Friction

#: Smallest tip-to-centre distance used to form the contact normal, m. Only reached with the tip
#: at the ball's centre (a penetration of R + r, physically meaningless); it keeps n finite.
NORMAL_MIN_DISTANCE = 1e-12


@dataclass(frozen=True)
class ArmSymbolic:
    """Compiled CasADi Functions of one parameter set (n joints, P payload slots).

    * ``ode(x, u, w) -> x'`` (5n);
    * ``outputs(x, u, w) -> qJ'', qm'', tau_s, points (n+1, 2), tip_velocity (2), force (2),
      energy (1), tau_h (n)``;
    * ``mass_matrix(q, w) -> M`` (n, n); ``gravity(q, w) -> g`` (n); ``kinematics(q) -> points
      (n+1, 2), J_tip (2, n)``;
    * ``static_load(q, w) -> g(q) - J_tip^T F(q, 0)``: the spring torque that holds the arm at
      rest at ``q`` (contact included);
    * ``linearisation(q) -> A`` (5n, 5n): d x'/d x of the contact-free ODE at its static
      equilibrium at ``q`` (no payload, zero velocities, spring deflection holding gravity);
    * ``coriolis(q, v, w) -> C(q, v) v`` (n): the Coriolis and centrifugal torques, ``h - g``
      of ``link_side.chain`` at velocity ``v``;
    * ``gravity_stiffness(q, w) -> dg/dq`` (n, n): symmetric, the stiffness gravity adds to the
      linearised link side (``M dq'' + G dq = ...``; negative definite directions destabilise).
    """

    n: int
    n_payloads: int
    ode: ca.Function
    outputs: ca.Function
    mass_matrix: ca.Function
    gravity: ca.Function
    kinematics: ca.Function
    static_load: ca.Function
    linearisation: ca.Function
    coriolis: ca.Function
    gravity_stiffness: ca.Function


def friction_torque(f: Friction, v: ca.SX) -> ca.SX:
    """``(Fc + (Fs - Fc) exp(-(v / vs)^2)) tanh(v / v_eps)``; 0 without friction."""
    if not f.active:
        return ca.SX(0.0)
    # Reciprocals of the parameters are folded into constants (multiplies, not divides).
    level = ca.SX(f.coulomb)
    if f.static != f.coulomb:
        level = level + (f.static - f.coulomb) * ca.exp(v**2 * (-1.0 / f.stribeck_velocity**2))
    return level * ca.tanh(v * (1.0 / f.smoothing_velocity))


def cholesky_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``M z = b`` for symmetric positive definite ``M`` by an unrolled Cholesky
    factorisation ``M = L L^T`` (forward then back substitution)."""
    n = M.size1()
    zero = ca.SX(0.0)
    L = [[zero] * n for _ in range(n)]
    for j in range(n):
        L[j][j] = ca.sqrt(M[j, j] - sum((L[j][k] ** 2 for k in range(j)), zero))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), zero)) / L[j][j]
    y = [zero] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), zero)) / L[i][i]
    z = [zero] * n
    for i in reversed(range(n)):
        z[i] = (y[i] - sum((L[k][i] * z[k] for k in range(i + 1, n)), zero)) / L[i][i]
    return ca.vertcat(*z)


@lru_cache(maxsize=16)
def gravity_stiffness(p: ArmParameters) -> ca.Function:
    """``(q, w) -> dg/dq``, the Hessian of the potential, alone: what the energy certificate
    evaluates on a grid, without deriving the arm's other Functions (``build_arm``)."""
    q, w = ca.SX.sym("q", p.n_joints), ca.SX.sym("w", p.n_payloads)
    V = link_side.potential(p, link_side.pose(p, q, ca.SX.zeros(p.n_joints)), w)
    return ca.Function("arm_G", [q, w], [ca.hessian(V, q)[0]], ["q", "w"], ["G"])


def first_axis_tilt(p: ArmParameters) -> float:
    """``|e x w_0|``, the sine of the first joint axis's angle to the vertical ``e`` (the axis
    is fixed with the base): what bounds how much that joint's rotation moves masses up or down
    (the energy certificate's ``gravity_bounds``). A planar chain's axes are horizontal (1); a
    URDF's is its first joint's world frame at q = 0 applied to its axis (the rotation about
    the axis keeps it), gravity along the world's -z."""
    if p.urdf is None:
        return 1.0
    T = ca.evalf(urdf_dynamics.frame(p, p.urdf.child_links[0], ca.SX.zeros(p.n_joints)))
    w = np.array(T)[:3, :3] @ np.asarray(p.urdf.axes[0], dtype=np.float64)
    w = w / np.linalg.norm(w)
    return float(math.sqrt(max(0.0, 1.0 - float(w[2]) ** 2)))


def _contact_force(p: ArmParameters, pose: Pose) -> tuple[Vec, ca.SX | None]:
    """Force of the ball on the tip (Kelvin-Voigt along the outward normal, pushing only, plus
    regularised Coulomb friction along the tangent) and the friction's moment on the last link
    about the tip's centre (None without friction or without a tip radius)."""
    zero = ca.SX(0.0)
    if p.ball is None:
        return (zero, zero), None
    b = p.ball
    tip, tip_velocity = pose.points[-1], pose.tip_velocity
    dx, dy = tip[0] - b.x, tip[1] - b.y
    dist = ca.fmax(ca.sqrt(dx**2 + dy**2), NORMAL_MIN_DISTANCE)
    nx, ny = dx / dist, dy / dist
    delta = b.radius + p.tip_radius - dist
    delta_rate = -(nx * tip_velocity[0] + ny * tip_velocity[1])
    magnitude = ca.if_else(
        delta > 0, ca.fmax(0.0, b.stiffness * delta + b.damping * delta_rate), 0.0
    )
    if not b.has_friction:
        return (magnitude * nx, magnitude * ny), None
    slip = -ny * tip_velocity[0] + nx * tip_velocity[1]  # t . tip', t = (-n_y, n_x)
    if p.tip_radius:
        slip = slip - p.tip_radius * pose.rates[-1]
    tangential = -b.friction * magnitude * ca.tanh(slip * (1.0 / b.slip_velocity))
    force = (magnitude * nx - tangential * ny, magnitude * ny + tangential * nx)
    moment = -p.tip_radius * tangential if p.tip_radius else None
    return force, moment


def _split(x: ca.SX, n: int) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    return x[0:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n : 4 * n], x[4 * n : 5 * n]


@dataclass(frozen=True)
class _Dynamics:
    xdot: ca.SX
    motor_acc: ca.SX
    link_acc: ca.SX
    tau_s: ca.SX
    pose: Pose
    M: ca.SX
    force: Vec


def _dynamics(p: ArmParameters, x: ca.SX, u: ca.SX, w: ca.SX, contact: bool) -> _Dynamics:
    n = p.n_joints
    qJ, vJ, qm, vm, th = _split(x, n)
    pose = link_side.pose(p, qm, vm)
    zero = ca.SX(0.0)
    force, moment = _contact_force(p, pose) if contact else ((zero, zero), None)
    M, h = link_side.chain(p, pose, w, force, moment)
    tau_s = [a.stiffness * (qJ[i] - qm[i]) for i, a in enumerate(p.actuators)]
    aJ, rhs, th_rate = [], [], []
    for i, a in enumerate(p.actuators):
        motor = u[i] - tau_s[i] - friction_torque(p.motor_friction[i], vJ[i])
        if a.motor_damping:
            motor = motor - a.motor_damping * vJ[i]
        hy = p.hysteresis[i]
        if hy.active:
            motor = motor - th[i]
            th_rate.append(hy.stiffness_sigma * (vJ[i] - ca.fabs(vJ[i]) * th[i] / hy.max_torque))
        else:
            th_rate.append(zero)
        aJ.append(motor * (1.0 / a.motor_inertia))
        link = tau_s[i] - h[i] - friction_torque(p.link_friction[i], vm[i])
        if a.link_damping:
            link = link - a.link_damping * vm[i]
        rhs.append(link)
    am = cholesky_solve(M, ca.vertcat(*rhs))
    motor_acc = ca.vertcat(*aJ)
    xdot = ca.vertcat(vJ, motor_acc, vm, am, ca.vertcat(*th_rate))
    return _Dynamics(xdot, motor_acc, am, ca.vertcat(*tau_s), pose, M, force)


def _matrix(points: list[Vec]) -> ca.SX:
    return ca.vertcat(*[ca.horzcat(x, y) for x, y in points])


def _maker(p: ArmParameters) -> Callable[..., Any]:
    """``ca.Function`` with the options of ``p``'s Functions: adam's graphs repeat
    subexpressions (each frame's kinematics is built anew), merged for a URDF arm."""
    opts = {"cse": True} if p.urdf is not None else {}

    make: Any = ca.Function

    def fn(*args: object) -> Any:
        """``ca.Function(*args, opts)``."""
        return make(*args, opts)

    return fn


def _state_functions(
    p: ArmParameters, fn: Callable[..., Any], x: ca.SX, u: ca.SX, w: ca.SX
) -> tuple[ca.Function, ca.Function]:
    """``ode`` and ``outputs`` of ``ArmSymbolic``, with contact; the energy is ``1/2 sum J
    qJ'^2 + 1/2 qm'^T M qm' + V + 1/2 sum k (qJ - qm)^2``."""
    n = p.n_joints
    xw = ["x", "u", "w"]
    dyn = _dynamics(p, x, u, w, contact=True)
    _, vJ, qm, vm, th = _split(x, n)
    spring = x[0:n] - qm
    energy = (
        0.5 * sum(a.motor_inertia * vJ[i] ** 2 for i, a in enumerate(p.actuators))
        + 0.5 * ca.dot(vm, dyn.M @ vm)
        + link_side.potential(p, dyn.pose, w)
        + 0.5 * sum(a.stiffness * spring[i] ** 2 for i, a in enumerate(p.actuators))
    )
    ode = fn("arm_ode", [x, u, w], [dyn.xdot], xw, ["xdot"])
    outputs = fn(
        "arm_outputs",
        [x, u, w],
        [
            dyn.motor_acc,
            dyn.link_acc,
            dyn.tau_s,
            _matrix(dyn.pose.points),
            ca.vertcat(*dyn.pose.tip_velocity),
            ca.vertcat(*dyn.force),
            energy,
            th,
        ],
        xw,
        ["motor_acc", "link_acc", "tau_s", "points", "tip_velocity", "force", "energy", "tau_h"],
    )
    return ode, outputs


class _AtRest(NamedTuple):
    """The link side at ``q`` at rest: its pose, ``M(q)``, ``g(q)`` and the static load ``g(q)
    - J_tip^T F(q, 0)`` (contact included; at rest the friction is zero, ``v_s = 0``)."""

    pose: Pose
    M: ca.SX
    g: ca.SX
    load: ca.SX


def _at_rest(p: ArmParameters, q: ca.SX, w: ca.SX) -> _AtRest:
    """The link side's terms at rest at ``q`` (payload masses ``w``)."""
    zeros = ca.SX.zeros(p.n_joints)
    pose = link_side.pose(p, q, zeros)
    no_force = (ca.SX(0.0), ca.SX(0.0))
    M, g = link_side.chain(p, pose, w, no_force)
    rest_force, rest_moment = _contact_force(p, pose)  # at rest: no friction (v_s = 0)
    _, load = link_side.chain(p, pose, w, rest_force, rest_moment)
    return _AtRest(pose, M, g, load)


def _linearisation(p: ArmParameters, x: ca.SX, u: ca.SX, q: ca.SX, w: ca.SX, g: ca.SX) -> ca.SX:
    """``A = d x'/d x`` of the contact-free ODE without payload at its static equilibrium at
    ``q``: zero velocities, ``u = g0(q)`` and the springs deflected by ``g0 / k``."""
    n, P = p.n_joints, p.n_payloads
    zeros = ca.SX.zeros(n)
    free = _dynamics(p, x, u, ca.SX.zeros(P), contact=False).xdot
    g0 = ca.substitute(g, w, ca.SX.zeros(P))
    k = ca.DM([a.stiffness for a in p.actuators])
    rest = ca.vertcat(q + g0 / k, zeros, q, zeros, zeros)
    return ca.substitute(ca.jacobian(free, x), ca.vertcat(x, u), ca.vertcat(rest, g0))


@lru_cache(maxsize=16)
def build_arm(p: ArmParameters) -> ArmSymbolic:
    """Derive and compile the Functions of ``p`` (cached per parameter set)."""
    n, P = p.n_joints, p.n_payloads
    x, u, w = ca.SX.sym("x", 5 * n), ca.SX.sym("u", n), ca.SX.sym("w", P)
    q = ca.SX.sym("q", n)
    fn = _maker(p)
    ode, outputs = _state_functions(p, fn, x, u, w)

    rest = _at_rest(p, q, w)
    tip = ca.vertcat(*rest.pose.points[-1])
    mass_matrix = fn("arm_M", [q, w], [rest.M], ["q", "w"], ["M"])
    gravity = fn("arm_g", [q, w], [rest.g], ["q", "w"], ["g"])
    kinematics = fn(
        "arm_kinematics",
        [q],
        [_matrix(rest.pose.points), ca.jacobian(tip, q)],
        ["q"],
        ["points", "J_tip"],
    )
    static_load = fn("arm_static_load", [q, w], [rest.load], ["q", "w"], ["tau"])

    A = _linearisation(p, x, u, q, w, rest.g)
    linearisation = fn("arm_linearisation", [q], [A], ["q"], ["A"])
    v = ca.SX.sym("v", n)
    no_force = (ca.SX(0.0), ca.SX(0.0))
    _, bias = link_side.chain(p, link_side.pose(p, q, v), w, no_force)
    coriolis = fn("arm_c", [q, v, w], [bias - rest.g], ["q", "v", "w"], ["c"])
    G = ca.jacobian(rest.g, q)
    gravity_stiffness = fn("arm_G", [q, w], [G], ["q", "w"], ["G"])
    return ArmSymbolic(
        n,
        P,
        ode,
        outputs,
        mass_matrix,
        gravity,
        kinematics,
        static_load,
        linearisation,
        coriolis,
        gravity_stiffness,
    )


def inverse_dynamics_jets(p: ArmParameters) -> ca.Function:
    """``(r, w) -> (tau, tau', tau'', g(q_r), dg/dw(q_r))`` of the link side along a reference
    jet: ``r`` holds, per joint, ``[q, q', q'', q''', q'''']`` (joint-major, 5n), ``tau = M(q)
    q'' + C(q, q') q' + g(q)`` (``link_side.chain``, no contact) and its first two time
    derivatives, exact (the jet as a Taylor polynomial in ``s``, differentiated at ``s = 0``),
    with payload masses ``w``. What an arm-level controller's feedforward needs
    (``seadesign.design.arm.law``)."""
    n, P = p.n_joints, p.n_payloads
    r, w, s = ca.SX.sym("r", 5 * n), ca.SX.sym("w", P), ca.SX.sym("s")
    jet = ca.reshape(r, 5, n).T  # n x 5
    q = sum((jet[:, i] * s**i / math.factorial(i) for i in range(5)), ca.SX.zeros(n))
    v = ca.jacobian(q, s)
    a = ca.jacobian(v, s)
    no_force = (ca.SX(0.0), ca.SX(0.0))
    M, h = link_side.chain(p, link_side.pose(p, q, v), w, no_force)
    tau = M @ a + h
    d1 = ca.jacobian(tau, s)
    d2 = ca.jacobian(d1, s)
    _, g = link_side.chain(p, link_side.pose(p, q, ca.SX.zeros(n)), w, no_force)
    outs = [ca.substitute(e, s, 0.0) for e in (tau, d1, d2, g, ca.jacobian(g, w))]
    return ca.Function(
        "arm_inverse_dynamics_jets",
        [r, w],
        outs,
        ["r", "w"],
        ["tau", "tau_d1", "tau_d2", "g", "dg_dw"],
        {"cse": True} if p.urdf is not None else {},
    )
