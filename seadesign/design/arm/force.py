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
In the loop, the outer map and the inner law's ``StepMap`` run as one compiled Function
(``force_step``); the first step after a reset and a step with non-finite input go through
``ProposedController`` itself, the reference implementation, whose state they share.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import FLAG_SATURATED, ProposedController, StepMap
from seadesign.design.pipeline import Design, discretise
from seadesign.spec.modes import ARM_CONTACT
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]


def force_maps(spec: Spec) -> tuple[ca.Function, ca.Function]:
    """``(init, outer)``: ``init(y0, c) -> p`` (the reset's parameters ``[q0, tau0, g0(q0),
    a0, K, D, c]``; ``c`` the contact surface's centre of curvature in the plane, m) and
    ``outer(y, r, p) -> r_inner`` (the inner law's reference jets, 5 per joint)."""
    from seadesign.plants.nominal import nominal_arm
    from seadesign.plants.symbolic import build_arm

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


def force_step(outer: ca.Function, law: StepMap) -> ca.Function:
    """``(S, y, r, p) -> (u, S', u_raw, tau_ref, dhat, flags, check)``: ``outer`` and then the
    inner law's step ``law`` (see ``StepMap``) on its reference jets ``r_inner = outer(y, r,
    p)``, one Function: ``tau_ref = r_inner[0::5]`` (what ``internals`` shows), ``flags`` the
    joints' FLAG_SATURATED as numbers. ``check = sum(y) + sum(r) + sum(u_raw)`` is finite only
    if all of them are: otherwise the outputs are not the law's (C's fmin/fmax drop a NaN that
    numpy's clip keeps) and the caller must not use them."""
    n = law.torque_limit.size
    S = ca.SX.sym("S", law.M.shape[1] - 9 * n)
    y, r, p = ca.SX.sym("y", 4 * n), ca.SX.sym("r", 5 * n), ca.SX.sym("p", outer.size1_in(2))
    ref = outer(y, r, p)
    out = ca.sparsify(ca.DM(law.M)) @ ca.vertcat(S, y, ref)
    zg, raw = out[: law.integrated], out[law.integrated :]
    u = ca.vertcat(
        *[
            ca.fmin(ca.fmax(raw[i], -lim), lim) if math.isfinite(lim) else raw[i]
            for i, lim in enumerate(law.torque_limit)
        ]
    )
    nz = law.observers
    dhat = ca.DM(law.scale) * (zg[:nz] - ca.sparsify(ca.DM(law.Lx)) @ y)
    flags = FLAG_SATURATED * (u != raw)
    check = ca.sum1(y) + ca.sum1(r) + ca.sum1(raw)
    return ca.Function(
        "force_step",
        [S, y, r, p],
        [u, ca.vertcat(zg, y, u, ref), raw, ref[0::5], dhat, flags, check],
        ["S", "y", "r", "p"],
        ["u", "S_next", "raw", "tau_ref", "dhat", "flags", "check"],
    )


class ArmForceController:
    """The module's law as a ``results.Controller`` (``d``: the joints designed in force mode;
    ``centre``: the contact surface's centre of curvature, the scenario's ball)."""

    name = ARM_CONTACT

    def __reduce__(self) -> tuple[Any, ...]:
        raise TypeError("ArmForceController holds CasADi buffers; build one per process")

    def __init__(self, spec: Spec, d: Design, centre: tuple[float, float]) -> None:
        from seadesign.plants.compiled import compiled

        T = spec.sample_time
        n = self.n_joints = len(spec.joints)
        self.sample_time = T
        self.joints = [discretise(jd, T, jd.spec.torque_limit) for jd in d.joints]
        self.inner = ProposedController(self.joints)
        self._init, outer = force_maps(spec)
        self._centre = np.array(centre, dtype=np.float64)
        self._outer_sym = outer
        self._outer = compiled(outer)
        step = compiled(force_step(outer, self.inner.step_map()))
        # Evaluated through a buffer over preallocated arrays (a call with numpy arguments
        # costs ~40 us of conversions; this ~2 us), as ``Arm`` steps its plant. The state S
        # and the outer map's parameters p live in the argument arrays between steps.
        self._S, self._y_in, self._r_in = (
            np.zeros(step.size1_in(0)),
            np.zeros(4 * n),
            np.zeros(5 * n),
        )
        self._p = np.zeros(outer.size1_in(2))
        self._u, self._S_out, self._raw = np.zeros(n), np.zeros(self._S.size), np.zeros(n)
        self._tau_ref, self._dhat = np.zeros(n), np.zeros(step.size1_out(4))
        self._flags, self._check = np.zeros(n), np.zeros(1)
        buffer: Any
        buffer, self._eval = step.buffer()
        for i, arr in enumerate((self._S, self._y_in, self._r_in, self._p)):
            buffer.set_arg(i, arr.data)
        outs = (self._u, self._S_out, self._raw, self._tau_ref, self._dhat, self._flags)
        for i, arr in enumerate((*outs, self._check)):
            buffer.set_res(i, arr.data)
        self._buffer = buffer
        self._first = True
        self.flags = self.inner.flags
        self._jacobian: ca.Function | None = None

    def reset(self, y: Array) -> None:
        y = np.asarray(y, dtype=np.float64)
        self._p[:] = np.asarray(self._init(y, self._centre), dtype=np.float64).ravel()
        self.inner.reset(y)
        self._S[:] = self.inner.state
        self._first = True
        self.flags = self.inner.flags

    def reference(self, y: Array, r: Array) -> Array:
        """The inner law's reference jets for measurement ``y`` and references ``r``."""
        return np.asarray(self._outer(y, r, self._p), dtype=np.float64).ravel()

    def step(self, y: Array, r: Array) -> Array:
        self._y_in[:] = y
        self._r_in[:] = r
        if self._first:
            return self._step_reference(self._y_in, self._r_in)
        self._eval()
        if not math.isfinite(self._check[0]):
            return self._step_reference(self._y_in, self._r_in)
        self._S[:] = self._S_out
        self.flags = self._flags.astype(np.int32)
        return self._u.copy()

    def _step_reference(self, y: Array, r: Array) -> Array:
        """The step through ``ProposedController`` (the first after a reset, or non-finite
        input: the inner law's guard keeps the affected joints' state and output)."""
        finite = np.isfinite(y).all() and np.isfinite(r).all()
        ref = self.reference(y, r) if finite else r
        self.inner.state = self._S
        u = self.inner.step(y, ref)
        self._S[:] = self.inner.state
        self._first = False
        self.flags = self.inner.flags
        self._raw[:] = self.inner.internals()["commanded_torque"]
        self._tau_ref[:] = ref[0::5]
        self._dhat[:] = self.inner.estimates()
        return u

    def estimates(self) -> Array:
        return self._dhat.copy()

    def internals(self) -> dict[str, Array]:
        """The law's torque before the clip (N m) and the spring-torque reference the outer
        map gives the inner law (N m)."""
        return {
            "commanded_torque": self._raw.copy(),
            "spring_torque_reference": self._tau_ref.copy(),
        }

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
    from seadesign.design.arm.loop import LinearController, without_idle_states

    w = p.payload if arm.n_payloads else None
    y0 = arm.measurement(arm.rest_state(p.q, w))
    n = len(p.q)
    ctrl.reset(y0)
    tau0, a0 = ctrl._p[n : 2 * n], ctrl._p[3 * n : 4 * n]
    r0 = np.zeros(5 * n)
    r0[0::5] = tau0 - a0 * (p.normal_force or 0.0)  # the references ask for that force
    return without_idle_states(LinearController(*ctrl.linear_map(y0, r0)))
