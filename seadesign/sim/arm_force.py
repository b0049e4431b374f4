"""Arm-level contact-force control (``robot.control.mode: collocated``, force scenarios): the
paper's force law per joint as the inner spring-torque loop, its reference shaped by an outer
map from the nominal arm.

With ``q0``, ``tau0`` the link angles and the springs' torques at the reset, ``a(q) = J(q)^T
n(q)`` (``J`` the tip Jacobian, ``n`` the contact's outward normal at the tip, both of the
nominal arm) and ``a0 = a(q0)``:

    f^(i)      = -a0 . (r^(i) - [i = 0] tau0) / (a0 . a0)          i = 0, 1, 2
    tau_ref    = tau0 - a(q) f + N^T K N (q0 - q) - N^T D N q' + g0(q) - g0(q0)
    tau_ref^(i) = -a(q) f^(i)                                       i = 1, 2
    N          = I - M0^-1 a (a^T M0^-1 a)^-1 a^T,   K = w^2 M0(q0),   D = 2 zeta w M0(q0)

* ``f`` is the normal contact force the joint-torque references ask for (they are ``-a0 f``
  in a force scenario); their components off ``a0`` are not force and are dropped.
* The torque ``-a(q) f`` turns with the contact point, cancelling the negative stiffness of
  pressing on a convex surface (``F_n / rho``, ``arm_loop.contact_stiffness``).
* ``N`` is the dynamically consistent null-space projector of the contact constraint (Khatib,
  IEEE J. Robotics and Automation 3(1), 1987): the posture impedance acts only in the
  directions the contact leaves free, with gains shaped by the nominal inertia, so it neither
  fights the contact force nor excites the arm's light direction. Under torque control alone
  those directions have no stiffness, and gravity's is negative there: the per-joint force
  law's coupled check found a real mode at +3.2 1/s on planar3.
* ``w``, ``zeta``: the joints' smallest ``design.decay_rate`` and ``design.min_damping``.

The outer map is static (no state of its own) and one CasADi Function (with its reset), as the
position law is (``arm_control``); its linearisation composes with the inner law's matrices.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import ProposedController, discretise
from seadesign.design.pipeline import Design
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]


def force_maps(spec: Spec) -> tuple[ca.Function, ca.Function]:
    """``(init, outer)``: ``init(y0, c) -> p`` (the reset's parameters ``[q0, tau0, g0(q0),
    a0, K, D, c]``; ``c`` the contact surface's centre of curvature in the plane, m) and
    ``outer(y, r, p) -> r_inner`` (the inner law's reference jets, 5 per joint)."""
    from seadesign.sim.arm_control import nominal_arm
    from seadesign.sim.plants.symbolic import build_arm

    n = len(spec.joints)
    params = dataclasses.replace(nominal_arm(spec), payload_slots=())
    sym = build_arm(params)
    w = ca.SX.zeros(0)
    k = ca.DM([j.nominal.stiffness for j in spec.joints])
    wn = min(j.design.decay_rate for j in spec.joints)
    zeta = min(j.design.min_damping for j in spec.joints)

    def contact(q: ca.SX, c: ca.SX) -> ca.SX:
        points, J = sym.kinematics(q)
        d = points[-1, :].T - c
        return J.T @ (d / ca.norm_2(d))

    y, c = ca.SX.sym("y", 4 * n), ca.SX.sym("c", 2)
    q, v = y[2::4], y[3::4]
    M0 = sym.mass_matrix(q, w)
    p = ca.vertcat(
        q,
        k * (y[0::4] - q),
        sym.gravity(q, w),
        contact(q, c),
        ca.vec(wn**2 * M0),
        ca.vec(2 * zeta * wn * M0),
        c,
    )
    init = ca.Function("force_init", [y, c], [p], ["y", "c"], ["p"])

    r, pp = ca.SX.sym("r", 5 * n), ca.SX.sym("p", p.numel())
    q0, tau0, g00, a0s = (pp[i * n : (i + 1) * n] for i in range(4))
    K = ca.reshape(pp[4 * n : 4 * n + n * n], n, n)
    D = ca.reshape(pp[4 * n + n * n : 4 * n + 2 * n * n], n, n)
    a = contact(q, pp[4 * n + 2 * n * n :])
    Ma = ca.solve(sym.mass_matrix(q, w), a)
    Np = ca.SX.eye(n) - (Ma @ a.T) / ca.dot(a, Ma)
    tau_imp = Np.T @ K @ Np @ (q0 - q) - Np.T @ D @ Np @ v + sym.gravity(q, w) - g00
    aa = ca.dot(a0s, a0s)
    f = [-ca.dot(a0s, r[i::5] - (tau0 if i == 0 else 0)) / aa for i in range(3)]
    out = ca.SX.zeros(5 * n)
    out[0::5] = tau0 - a * f[0] + tau_imp
    out[1::5] = -a * f[1]
    out[2::5] = -a * f[2]
    outer = ca.Function("force_outer", [y, r, pp], [out], ["y", "r", "p"], ["r_inner"])
    return init, outer


class ArmForceController:
    """The module's law as a ``results.Controller`` (``d``: the joints designed in force mode;
    ``centre``: the contact surface's centre of curvature, the scenario's ball)."""

    name = "arm"

    def __reduce__(self) -> tuple[Any, ...]:
        raise TypeError("ArmForceController holds CasADi buffers; build one per process")

    def __init__(self, spec: Spec, d: Design, centre: tuple[float, float]) -> None:
        from seadesign.sim.plants.compiled import compiled

        T = spec.sample_time
        self.n_joints = len(spec.joints)
        self.sample_time = T
        self.joints = [discretise(jd, T, jd.spec.torque_limit) for jd in d.joints]
        self.inner = ProposedController(self.joints)
        self._init, outer = force_maps(spec)
        self._centre = np.array(centre, dtype=np.float64)
        self._outer_sym = outer
        # Evaluated through a buffer over preallocated arrays (a call with numpy arguments
        # costs ~40 us of conversions; this ~2 us), as ``Arm`` steps its plant.
        self._y_in, self._r_in = np.zeros(4 * self.n_joints), np.zeros(5 * self.n_joints)
        self._p_in, self._ref = np.zeros(outer.size1_in(2)), np.zeros(5 * self.n_joints)
        buffer: Any
        buffer, self._eval = compiled(outer).buffer()
        for i, arr in enumerate((self._y_in, self._r_in, self._p_in)):
            buffer.set_arg(i, arr.data)
        buffer.set_res(0, self._ref.data)
        self._buffer = buffer
        self._p = np.zeros(self._init.size1_out(0))
        self.flags = self.inner.flags
        self._shown: dict[str, Array] = {}
        self._jacobian: ca.Function | None = None

    def reset(self, y: Array) -> None:
        y = np.asarray(y, dtype=np.float64)
        self._p = np.asarray(self._init(y, self._centre), dtype=np.float64).ravel()
        self._p_in[:] = self._p
        self.inner.reset(y)
        self.flags = self.inner.flags

    def reference(self, y: Array, r: Array) -> Array:
        """The inner law's reference jets for measurement ``y`` and references ``r``."""
        self._y_in[:] = y
        self._r_in[:] = r
        self._eval()
        return self._ref.copy()

    def step(self, y: Array, r: Array) -> Array:
        y, r = np.asarray(y, dtype=np.float64), np.asarray(r, dtype=np.float64)
        ref = self.reference(y, r) if np.isfinite(y).all() and np.isfinite(r).all() else r
        u = self.inner.step(y, ref)
        self.flags = self.inner.flags
        self._shown = {"spring_torque_reference": ref[0::5].copy()}
        return u

    def estimates(self) -> Array:
        return self.inner.estimates()

    def internals(self) -> dict[str, Array]:
        """The spring-torque reference the outer map gives the inner law (N m)."""
        return {**self.inner.internals(), **self._shown}

    def linear_map(self, y0: Array, r0: Array) -> tuple[Array, Array, Array, Array]:
        """The loop's controller linearised at ``(y0, r0)`` after a reset at ``y0``: the inner
        law's matrices with its reference ``r = outer(y)`` differentiated (``dr = G dy``)."""
        self.reset(y0)
        if self._jacobian is None:
            y, r, p = (ca.SX.sym(v, self._outer_sym.size1_in(i)) for i, v in enumerate("yrp"))
            dr = ca.jacobian(self._outer_sym(y, r, p), y)
            self._jacobian = ca.Function("force_outer_jacobian", [y, r, p], [dr])
        G = np.array(self._jacobian(y0, r0, self._p), dtype=np.float64)
        Ac, Bc, Rc, Cc, Dc, Ec = self.inner.linear_map()
        return Ac, Bc + Rc @ G, Cc, Dc + Ec @ G


def arm_force_linear_map(ctrl: ArmForceController, arm: Any, p: Any) -> Any:
    """``ctrl`` linearised at posture ``p`` (the arm at rest there, pressed with ``p``'s
    normal force: the references of a scenario asking for it, the springs holding gravity)."""
    from seadesign.sim.arm_loop import LinearController, without_idle_states

    w = p.payload if arm.n_payloads else None
    y0 = arm.measurement(arm.rest_state(p.q, w))
    n = len(p.q)
    ctrl.reset(y0)
    tau0, a0 = ctrl._p[n : 2 * n], ctrl._p[3 * n : 4 * n]
    r0 = np.zeros(5 * n)
    r0[0::5] = tau0 - a0 * (p.normal_force or 0.0)  # the references ask for that force
    return without_idle_states(LinearController(*ctrl.linear_map(y0, r0)))
