"""The loop that runs on the coupled arm: the exact discrete closed loop of all joints, any
linear controller, at a frozen posture, with gravity's stiffness, sampling, actuation delay and
the velocity estimators.

The arm linearised at rest at link angles ``q0`` (payload masses attached), the springs holding
gravity, state per joint ``x_i = [qJ, qJ', qm, qm']`` (joint-major, the layout of ``y``):

    J qJ'' = u - bJ qJ' - k (qJ - qm),
    M(q0) qm'' = k (qJ - qm) - bm qm' - G(q0) qm,       G = dg/dq (``Arm.gravity_stiffness``),

(Coriolis terms are quadratic in the velocities and vanish at rest; the joints' friction and
hysteresis are left out: they dissipate, and linearised at rest their steep regions would read
as strong viscous damping that a moving joint does not have). A tip pressed on a ball adds the
contact's stiffness and damping to ``G`` and the link damping (``contact_stiffness``).
Gravity's stiffness matters: with it left out, a slow instability of the link side under a
heavy payload does not show (arm-coupling note: +2.3 +/- 2.0j 1/s with it, stable without,
matching the divergence seen in simulation).

Per sample ``T`` the torque computed at ``t_k`` reaches the motors at ``t_k + d``, ``d = m T +
delta`` (``design.sampled.split_delay``), so ``x_{k+1} = Phi x_k + G_old u_{k-m-1} + G_new
u_{k-m}`` (the fractional-delay hold of ``design.sampled``, here with one input per joint); the
measured velocities are the plant's or each joint's differenced, filtered estimate
``v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / T``; the controller is a discrete linear map
``s_{k+1} = Ac s_k + Bc y_k``, ``u_k = Cc s_k + Dc y_k`` (``LinearController``: for the paper's
law the matrix its exported step multiplies; for any other controller its linearisation at the
posture). Quantisation and noise enter a linear loop as bounded inputs and do not change its
modes; saturation is not modelled.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.sampled import EXEMPT_TOL, delayed_hold, split_delay
from seadesign.plants.parameters import Actuator

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearController:
    """``s_{k+1} = A s_k + B y_k``, ``u_k = C s_k + D y_k``: ``y`` the 4n measurements
    (joint-major ``[qJ, qJ', qm, qm']``), ``u`` the n motor torques, deviations from the
    operating point."""

    A: Array
    B: Array
    C: Array
    D: Array
    #: Eigenvalues at z = 1 that are reference modes by construction; None: what the spec's
    #: joints imply for the paper's law (``sampled_scan.marginal_modes``).
    marginal: int | None = None

    def __post_init__(self) -> None:
        ns, ny = self.B.shape
        nu = self.C.shape[0]
        if self.A.shape != (ns, ns) or self.C.shape != (nu, ns) or self.D.shape != (nu, ny):
            raise ValueError(
                f"inconsistent controller shapes A {self.A.shape}, B {self.B.shape}, "
                f"C {self.C.shape}, D {self.D.shape}"
            )
        if ny != 4 * nu:
            raise ValueError(f"{nu} torques need {4 * nu} measurements, B has {ny} columns")


def without_idle_states(c: LinearController) -> LinearController:
    """``c`` without the states nothing drives (``s_j+ = s_j``: no measurement and no other
    state enters their update). A feature switched off leaves such states (a zero integral
    rate: a constant link torque; no payload estimate: a constant payload): they are constants
    of the loop, not modes - a deviation in them stays a constant offset - and their
    eigenvalue 1 says nothing about stability. What remains is judged with no exemption
    (``marginal = 0``)."""
    n = c.A.shape[0]
    idle = [
        j
        for j in range(n)
        if c.A[j, j] == 1.0 and np.count_nonzero(c.A[j]) == 1 and not c.B[j].any()
    ]
    keep = np.setdiff1d(np.arange(n), idle)
    return LinearController(c.A[np.ix_(keep, keep)], c.B[keep], c.C[:, keep], c.D, marginal=0)


def linearised_arm(
    actuators: Sequence[Actuator], M: Array, G: Array, D: Array | None = None
) -> tuple[Array, Array]:
    """``(A, B)`` of the arm linearised at rest (module docstring), joint-major state; ``G``
    the link side's stiffness besides the springs (gravity's, a contact's), ``D`` its damping
    besides the links' own (a contact's)."""
    n = len(actuators)
    J = np.array([a.motor_inertia for a in actuators])
    bJ = np.array([a.motor_damping for a in actuators])
    k = np.array([a.stiffness for a in actuators])
    bm = np.array([a.link_damping for a in actuators])
    Mi = np.linalg.inv(M)
    A = np.zeros((4 * n, 4 * n))
    B = np.zeros((4 * n, n))
    qJ, vJ, qm, vm = (4 * np.arange(n) + c for c in range(4))
    A[qJ, vJ] = 1.0
    A[vJ, qJ] = -k / J
    A[vJ, vJ] = -bJ / J
    A[vJ, qm] = k / J
    B[vJ, np.arange(n)] = 1.0 / J
    A[qm, vm] = 1.0
    # M qm'' = k (qJ - qm) - bm qm' - G qm
    A[np.ix_(vm, qJ)] = Mi * k[None, :]
    A[np.ix_(vm, qm)] = -Mi * k[None, :] - Mi @ G
    A[np.ix_(vm, vm)] = -Mi * bm[None, :] - (0.0 if D is None else Mi @ D)
    return A, B


def contact_stiffness(
    J: Array,
    tip: Array,
    centre: Array,
    stiffness: float,
    damping: float,
    normal_force: float,
    friction_slope: float,
    tip_radius: float,
) -> tuple[Array, Array]:
    """``(Kc, Dc)``: the stiffness and damping a pressed point contact adds to the link side,
    ``tau_c ~ -Kc dq - Dc dq'`` about a posture where the tip (Jacobian ``J``, 2 x n) pushes
    on a ball at ``centre`` with ``normal_force`` (``symbolic._contact_force`` linearised):

    * the normal spring and damper along the outward normal ``n``: ``K J^T n n^T J``;
    * the normal's rotation as the tip moves along the surface at distance ``rho``: the force
      ``F_n n`` turns with it, ``-F_n J^T (I - n n^T) J / rho`` (a negative stiffness);
    * the friction's steep region (the tip sticks while its slip is below v_eps), slope
      ``friction_slope = mu F_n / v_eps`` along the slip ``s = t^T J dq' - r sum(dq')`` (the
      tip's rotation is the sum of the joint rates; its moment acts on every joint).

    The variation of ``J`` itself times the force (``dJ^T/dq F``) is left out: it is of the
    order of ``F_n`` times the link length, against ``K`` times its square (planar3:
    20 N m against 5e4-1e6 N m)."""
    d = tip - centre
    rho = float(np.hypot(*d))
    nvec = d / rho
    t = np.array([-nvec[1], nvec[0]])
    Jn, Jt = nvec @ J, t @ J
    Kc = stiffness * np.outer(Jn, Jn) - normal_force / rho * np.outer(Jt, Jt)
    slip = Jt - tip_radius  # the tip's own rotation: the sum of every joint's rate
    Dc = damping * np.outer(Jn, Jn) + friction_slope * np.outer(slip, slip)
    return Kc, Dc


@dataclass(frozen=True)
class CoupledLoop:
    """The closed loop ``z_{k+1} = A z_k + noise n_k`` of ``coupled_loop``: ``n`` the angle
    measurements' errors, joint-major ``[motor_i, link_i]`` (what ``y``'s angles read besides
    the plant's), and ``torque`` the state rows that hold the torque ``u_k`` commanded at
    sample k (``u_k = A[torque] z_k + noise[torque] n_k``)."""

    A: Array
    noise: Array
    torque: slice


def coupled_loop(
    A: Array,
    B: Array,
    T: float,
    delay: float,
    ctrl: LinearController,
    velocity_filter: Sequence[float | None],
    hold: tuple[Array, Array, Array] | None = None,
) -> CoupledLoop:
    """The closed loop over ``[x, u_{k-1}, ..., u_{k-m-1}, (q_prev, v_prev), s]``;
    ``velocity_filter[i]`` the filter of joint i's differenced velocities (rad/s), None for a
    measured velocity; ``hold``: ``delayed_hold(A, B, T, delta)`` when already computed (it
    depends on the arm and the delay only, not on the controller). The measured angles' errors
    ``n`` enter ``y`` as ``Yn n`` (the differenced velocities difference them too)."""
    nx, n = B.shape
    m, delta = split_delay(delay, T)
    Phi, G_new, G_old = delayed_hold(A, B, T, delta) if hold is None else hold
    nd = m + 1
    diff = [i for i, f in enumerate(velocity_filter) if f is not None]
    ne = 4 * len(diff)  # per differenced joint: both previous angles and both estimates
    ns = ctrl.A.shape[0]
    N = nx + n * nd + ne + ns
    iW, iE, iS = nx, nx + n * nd, nx + n * nd + ne
    eye = np.eye(N)
    # y_k = Y z_k + Yn n_k: the angles from the plant, the velocities measured or estimated.
    Y = eye[:nx].copy()
    Yn = np.zeros((nx, 2 * n))
    Yn[4 * np.arange(n), 2 * np.arange(n)] = 1.0  # motor angles
    Yn[4 * np.arange(n) + 2, 2 * np.arange(n) + 1] = 1.0  # link angles
    keep: dict[int, int] = {}  # estimator state -> the row of y it stores
    for slot, i in enumerate(diff):
        f = velocity_filter[i]
        assert f is not None
        a = math.exp(-f * T)
        for c in range(2):  # c = 0 motor, 1 link
            angle, rate = 4 * i + 2 * c, 4 * i + 2 * c + 1
            prev_q, prev_v = iE + 4 * slot + c, iE + 4 * slot + 2 + c
            Y[rate] = a * eye[prev_v] + (1.0 - a) / T * (eye[angle] - eye[prev_q])
            Yn[rate] = (1.0 - a) / T * Yn[angle]
            keep[prev_q], keep[prev_v] = angle, rate
    U, Un = ctrl.C @ eye[iS:] + ctrl.D @ Y, ctrl.D @ Yn  # u_k
    Acl, Bn = np.zeros((N, N)), np.zeros((N, 2 * n))
    old = eye[iW + n * m : iW + n * (m + 1)]  # u_{k-m-1}
    new = U if m == 0 else eye[iW + n * (m - 1) : iW + n * m]  # u_{k-m}
    Acl[:nx] = Phi @ eye[:nx] + G_old @ old + G_new @ new
    if m == 0:
        Bn[:nx] = G_new @ Un
    Acl[iW : iW + n], Bn[iW : iW + n] = U, Un
    for j in range(1, nd):
        Acl[iW + n * j : iW + n * (j + 1)] = eye[iW + n * (j - 1) : iW + n * j]
    for target, source in keep.items():  # the estimators keep this sample's values
        Acl[target], Bn[target] = Y[source], Yn[source]
    Acl[iS:], Bn[iS:] = ctrl.A @ eye[iS:] + ctrl.B @ Y, ctrl.B @ Yn
    return CoupledLoop(Acl, Bn, slice(iW, iW + n))


def spectrum(Acl: Array, T: float, exempt: int = 0) -> tuple[NDArray[np.complex128], int]:
    """The loop's eigenvalues ``z`` without up to ``exempt`` within ``EXEMPT_TOL`` of z = 1
    (reference modes, marginal by construction; one further from 1 is kept and judged), and how
    many were left out."""
    z = np.linalg.eigvals(Acl)
    order = np.argsort(np.abs(z - 1.0))
    out_idx = [i for i in order[:exempt] if abs(z[i] - 1.0) <= EXEMPT_TOL]
    return np.delete(z, out_idx).astype(np.complex128), len(out_idx)


def _log(z: NDArray[np.complex128], T: float) -> NDArray[np.complex128]:
    """``s = ln(z) / T``, ``-inf`` for z = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out: NDArray[np.complex128] = np.where(
            z != 0, np.log(np.where(z != 0, z, 1.0)) / T, complex(-math.inf, 0.0)
        )
    return out


def continuous(z: NDArray[np.complex128], T: float) -> tuple[NDArray[np.complex128], Array]:
    """``s = ln(z) / T`` and each mode's damping ratio ``-Re(s) / |s|`` (1 for a real stable
    mode and for z = 0), slowest decay first."""
    s = _log(z, T)
    damping = _damping(s)
    order = np.argsort(-s.real, kind="stable")
    return s[order], damping[order]


def damping_ratios(z: NDArray[np.complex128], T: float) -> Array:
    """Each mode's damping ratio ``-Re(s) / |s|`` as ``continuous`` gives it, in ``z``'s order."""
    return _damping(_log(z, T))


def _damping(s: NDArray[np.complex128]) -> Array:
    """``-Re(s) / |s|``; 1 for ``s = 0`` and for a mode at ``-inf`` (z = 0)."""
    mag = np.abs(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: Array = np.where(
            (s == 0) | ~np.isfinite(mag), 1.0, -s.real / np.where(mag > 0, mag, 1)
        )
    return out
