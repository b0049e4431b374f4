"""Arm-level position control through the motors (``robot.control.mode: collocated``).

Per joint (vectors over the joints; ``k``, ``J``, ``bJ`` the nominal spring and motor; the
nominal arm is the spec's links with the nominal actuators and one lumped tip mass ``m``):

    tau_d  = M0(q_d; m) q_d'' + C0(q_d, q_d'; m) q_d' + g0(q_d; m)     inverse dynamics along the
                                                                      reference (its jet r)
    tau_L  = tau_d + tau_I                                            what the springs must carry
    th_d   = q_d + tau_L / k,  th_d' = q_d' + tau_d' / k,  th_d'' = q_d'' + tau_d'' / k
    e      = th_d - th,   e_f+ = a e_f + (1 - a) e,  a = exp(-w_l T)        (the lag; e_f = e
                                                                      on the first step)
    u0     = tau_L + Kf e + (Kp - Kf) e_f+ + Kd (th_d' - th') + J / (1 + Kt) th_d'' + bJ th_d'
    u      = (1 + Kt) u0 - Kt k (th - q) + J dhat_m
             - J (alpha v + beta M0(q; m)^-1 (k v)),  v = th' - q' - (th_d' - q_d'),
                                                      clipped to the torque limit
    tau_I' = Ki (q_d - q)                          (held while the joint saturates)
    m'     = gamma phi^T rho_f / phi^T phi,  phi = dg0/dm (q),
    rho    = k (th - q) - (tau_d - g0(q_d) + g0(q)),  rho_f = rho low-passed at w_f

* A PD on the motor angle about ``th_d`` is the collocated law of Tomei (IEEE TAC 36(10), 1991),
  stable for every link inertia when the springs dominate gravity's stiffness; ``th_d`` carries
  the feedforward through the spring, so that at the reference the springs hold ``tau_d``.
* ``Kt`` is the torque feedback of Albu-Schaeffer, Ott and Hirzinger (IJRR 26(1), 2007): the
  motor's apparent inertia becomes ``J / (1 + Kt)``.
* ``dhat_m`` is the paper's matched-channel disturbance estimate (its second-order DOb, Eqs.
  10-11, FOH-discretised as the exported law does), fed with the torque that reached the motor
  over the last period (``max_delay`` rounded to whole samples): it cancels what the motor side
  meets besides its nominal model (friction, hysteresis, inertia error). The mismatched channel
  is not used: compensating the link side through a spring is what destabilised the
  decentralised law on the arm (engineering notes).
* The lag (``Kp`` at DC, ``Kf`` above ``w_l``) softens the PD at the slow coupled mode of
  spring and PD in series (a standard linear solid, ~20 rad/s on planar3), which a stiff PD
  leaves at damping 0.045, and keeps ``Kp`` against a payload's static load.
* ``alpha``/``beta`` inject Rayleigh damping into the links through the motors: above the motor
  modes the motor is a double integrator, so the torque ``-J D v`` (``v`` the springs'
  deflection rate ``tau_s' / k`` less the one the reference plans, ``tau_d' / k``: the
  feedforward's own winding of the springs is not damped, which on a drawn plant whose wrist
  clips at the last step cut the peak error from 21.6 to 18.3 mrad) moves
  it by ``D v / s^2`` and the springs press on the links with ``-k D (th' - q') / s^2``, which
  at a link mode acts as a joint-space damping ``alpha M0 + beta K``: damping ratio ``alpha /
  (2 w) + beta w / 2`` on every coupled link mode, whatever its shape (Rayleigh, Theory of
  Sound, 1877, for the proportional form). Without it the links ring on their springs with the
  motors effectively locked (``J w^2 >> k``: planar3's 420-640 rad/s modes at damping 0.003).
  ``beta M0^-1 K v`` is the links' jerk, estimated as ``M0^-1 tau_s'``.
* ``tau_I`` removes the static error the payloads' gravity leaves; ``m`` estimates a tip
  payload from the residual of the springs' torque against the model (inertial terms along the
  reference, gravity at the measured posture), its residual filtered below the coupled modes.

Gains: ``Kp = kappa k``, ``Kf = kappa_f k`` (``lag_stiffness``), ``Kd = 2 zeta sqrt((Kp + k) J /
(1 + Kt))`` (a critically damped motor
against spring and PD when the link is held), ``Ki = rate k Kp / (k + Kp)`` (the springs and PD
in series, per second), all from ``robot.control``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.design.discretisation import foh_discretise
from seadesign.design.model import models_of
from seadesign.design.observer import design_observer, stacked
from seadesign.plants.nominal import nominal_arm
from seadesign.spec.arm_control import ArmControl
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CollocatedGains:
    """The law's gains from ``robot.control`` (``of``); numbers, or CasADi symbols where
    ``design.arm.gains`` searches them (``of`` with symbolic settings: one Function of the
    gains serves every candidate). ``lag``, ``payload`` and ``rayleigh`` say which parts the
    law has; they are numbers in either case."""

    Kp: Any  # the motor PD's stiffness at DC
    Kd: Any
    Ki: Any
    Kt: Any
    payload_gain: Any
    payload_filter: Any
    observer: bool
    Kp_fast: Any  # its stiffness above the lag's corner (Kp without a lag)
    lag_frequency: Any  # rad/s; 0: no lag
    alpha: Any  # Rayleigh link damping injected through the motors (1/s)
    beta: Any  # (s)
    lag: bool = False
    payload: bool = False
    rayleigh: bool = False

    @classmethod
    def of(cls, spec: Spec, c: ArmControl, parts: LawParts | None = None) -> CollocatedGains:
        """From complete settings (``design.arm.gains.collocated_control``). ``parts``: which
        parts the law has, needed when a setting is a symbol (else read from the values)."""
        symbolic = any(isinstance(v, ca.SX) for v in vars(c).values())
        k: Any = np.array([j.nominal.stiffness for j in spec.joints])
        J: Any = np.array([j.nominal.motor_inertia for j in spec.joints])
        sqrt: Any = np.sqrt
        if symbolic:
            k, J, sqrt = ca.DM(k), ca.DM(J), ca.sqrt
        if parts is None:
            parts = LawParts.of(c)
        Kp = c.motor_stiffness * k
        Kd = 2.0 * c.damping * sqrt((Kp + k) * J / (1.0 + c.torque_feedback))
        Ki = c.integral_rate * k * Kp / (k + Kp)
        return cls(
            Kp,
            Kd,
            Ki,
            c.torque_feedback,
            c.payload_gain,
            c.payload_filter,
            c.disturbance_observer,
            c.lag_stiffness * k if parts.lag else Kp,
            c.lag_frequency,
            c.rayleigh_alpha,
            c.rayleigh_beta,
            parts.lag,
            parts.payload,
            parts.rayleigh,
        )


class LawParts(NamedTuple):
    """Which optional parts the law has: the lag on the motor error, the payload estimate, the
    Rayleigh damping injected through the motors."""

    lag: bool
    payload: bool
    rayleigh: bool

    @classmethod
    def of(cls, c: ArmControl) -> LawParts:
        return cls(
            c.lag_frequency > 0.0,
            c.payload_gain > 0.0,
            c.rayleigh_alpha > 0.0 or c.rayleigh_beta > 0.0,
        )


def _const(x: Any) -> Any:
    """A gain as a CasADi constant (``ca.DM``), or the symbol it is."""
    return x if isinstance(x, ca.SX) else ca.DM(x)


def _exp(x: Any) -> Any:
    return ca.exp(x) if isinstance(x, ca.SX) else math.exp(x)


@dataclass(frozen=True)
class CollocatedLaw:
    """``collocated_law``'s CasADi definition: one step, its state's layout and its reset."""

    step: ca.Function  # (s, y, r, first) -> (u, s_next, raw, shown, ahead)
    slices: dict[str, slice]  # the parts of the state s (``collocated_law``)
    reset: ca.Function  # y -> s
    #: With a preview, ``r -> slot`` of ``reference_delay`` (a reset fills the ring with the
    #: slot of the reference at rest); None without one.
    slot: ca.Function | None = None


def _state_layout(
    n: int, lag: int, lagged_error: bool, preview: int
) -> tuple[dict[str, slice], int]:
    """The slices of the law's state ``s`` (``tI, z, u, yp, m, rf``, with the lag ``ef``, with
    a preview the bang's and the motor identification's ``pv``, ``preview.STATE_PER_JOINT``
    per joint) and its size."""
    from seadesign.design.arm.preview import STATE_PER_JOINT

    sizes = {"tI": n, "z": 3 * n, "u": n * (lag + 1), "yp": 4 * n, "m": 1, "rf": n}
    if lagged_error:
        sizes["ef"] = n
    if preview:
        sizes["pv"] = STATE_PER_JOINT * n
    sl: dict[str, slice] = {}
    o = 0
    for key, size in sizes.items():
        sl[key] = slice(o, o + size)
        o += size
    return sl, o


class _Observers(NamedTuple):
    """The matched observers' part of the law: their next state, their reset map ``Lx`` (one
    3 x 4 block per joint) and the matched estimate ``dhat_m`` in torque units."""

    z_next: ca.SX
    z0: Array
    dm: ca.SX


def _measured(G: Array, yi: ca.SX) -> ca.SX:
    """``G y`` for one joint's ``y = [th, th', q, q']``; where ``G`` sees the link only through
    the spring (its ``q`` column exactly the negative of its ``th`` column, no ``q'``: the
    matched channel's model), as ``G_th (th - q) + G_th' th'``, one product per row fewer."""
    if np.array_equal(G[:, 2], -G[:, 0]) and not G[:, 3].any():
        spring: ca.SX = ca.DM(G[:, 0]) * (yi[0] - yi[2]) + ca.DM(G[:, 1]) * yi[1]
        return spring
    general: ca.SX = ca.DM(G) @ yi
    return general


def _matched_observers(
    spec: Spec, s: ca.SX, y: ca.SX, first: ca.SX, sl: dict[str, slice], lag: int, J: ca.DM
) -> _Observers:
    """Per joint ``z+ = Phi z + G0 y_prev + G1 y + Gu u_applied`` (FOH, the first three
    observer states: the matched channel), held on the first step; ``dhat_m = J (z - Lx y)_0``,
    ``u_applied`` the torque that reached the motor over the last period."""
    n = len(spec.joints)
    T = spec.sample_time
    parts, yp = [], s[sl["yp"]]
    z0 = np.zeros((3 * n, 4 * n))
    dm = ca.SX.zeros(n)
    applied = s[sl["u"]][lag * n : (lag + 1) * n]  # the torque that reached the motor
    for i, (j, md) in enumerate(zip(spec.joints, models_of(spec), strict=True)):
        om = stacked(design_observer(j.observer.poles), md.A, md.b)
        z0[3 * i : 3 * i + 3, 4 * i : 4 * i + 4] = om.Lx[:3]
        Phi, G0, G1, Gu = foh_discretise(om.Az[:3, :3], om.Bzx[:3], T, om.Bzu[:3, None])
        zi = s[sl["z"]][3 * i : 3 * i + 3]
        yi, ypi = y[4 * i : 4 * i + 4], yp[4 * i : 4 * i + 4]
        upd = ca.DM(Phi) @ zi + _measured(G0, ypi) + _measured(G1, yi)
        upd = upd + ca.DM(Gu[:, 0]) * applied[i]
        zi = ca.if_else(first > 0.5, zi, upd)
        parts.append(zi)
        dm[i] = (zi - ca.DM(om.Lx[:3]) @ yi)[0] * float(J[i])
    return _Observers(ca.vertcat(*parts), z0, dm)


def _rayleigh_damping(
    spec: Spec, y: ca.SX, q: ca.SX, m: ca.SX, dqd: ca.SX, dthd: ca.SX, g: CollocatedGains
) -> ca.SX:
    """``J (alpha v + beta M0(q; m)^-1 (k v))`` of the module docstring, ``v = th' - q' -
    (th_d' - q_d')``: what the motors subtract to damp the links."""
    from seadesign.design.arm.jets import mass_matrix
    from seadesign.plants.symbolic import cholesky_solve

    k = ca.DM([j.nominal.stiffness for j in spec.joints])
    J = ca.DM([j.nominal.motor_inertia for j in spec.joints])
    dth = y[1::4]
    # the springs' deflection rate, tau_s' / k, against the one the reference plans
    # (tau_d' / k): the feedforward's own winding of the springs is not damped
    v = dth - y[3::4] - (dthd - dqd)
    M0 = mass_matrix(nominal_arm(spec), q, m)
    damping: ca.SX = J * (g.alpha * v + g.beta * cholesky_solve(M0, k * v))
    return damping


def _clipped(raw: ca.SX, limits: list[float]) -> tuple[ca.SX, ca.SX]:
    """``(u, clipping)``: each joint's torque clipped to its limit and whether it clips (a joint
    without a limit is not clipped and never clips)."""
    u = ca.vertcat(
        *[
            ca.fmin(ca.fmax(raw[i], -lim), lim) if math.isfinite(lim) else raw[i]
            for i, lim in enumerate(limits)
        ]
    )
    clipping = ca.vertcat(
        *[ca.fabs(raw[i]) > lim if math.isfinite(lim) else 0 for i, lim in enumerate(limits)]
    )
    return u, clipping


def _reset_function(
    y: ca.SX, k: ca.DM, z0: Array, lag: int, lagged_error: bool, preview: Array
) -> ca.Function:
    """``y -> s``: the link integral zero, the observers at ``z = z0 y`` (no disturbance
    estimated), the torque history at the springs' torque (the static load), the last
    measurement ``y``, the payload estimate, the residual and the lagged error zero, then the
    preview's reset state (``preview.reset_state``; empty without a preview)."""
    n = y.shape[0] // 4
    held = k * (y[0::4] - y[2::4])  # the springs' torque: the static load
    s_reset = ca.vertcat(
        ca.SX.zeros(n),
        ca.DM(z0) @ y,
        ca.repmat(held, lag + 1, 1),
        y,
        ca.SX.zeros(1 + n + (n if lagged_error else 0)),  # the lag starts at the error (``first``)
        ca.DM(preview),
    )
    return ca.Function("collocated_reset", [y], [s_reset], ["y"], ["s"])


def _lagged_stiffness(
    g: CollocatedGains, e: ca.SX, ef: ca.SX | None, first: ca.SX, T: float
) -> tuple[ca.SX, list[ca.SX]]:
    """``(Kp e, [])``, or with the lag ``(Kp_fast e + (Kp - Kp_fast) ef+, [ef+])``, ``ef+ = a
    ef + (1 - a) e`` the error low-passed (``a = exp(-w_l T)``; ``ef = e`` on the first step)."""
    if ef is None:
        return _const(g.Kp) * e, []
    a_l = _exp(-g.lag_frequency * T)
    ef_next = a_l * ca.if_else(first > 0.5, e, ef) + (1.0 - a_l) * e
    return _const(g.Kp_fast) * e + _const(g.Kp - g.Kp_fast) * ef_next, [ef_next]


def _step_function(inputs: list[ca.SX], theta: ca.SX | None, outputs: list[ca.SX]) -> ca.Function:
    """``collocated_step (s, y, r, first[, theta]) -> (u, s_next, raw, shown, ahead)``."""
    names = ["s", "y", "r", "first", *(["theta"] if theta is not None else [])]
    extra = [] if theta is None else [theta]
    return ca.Function(
        "collocated_step",
        [*inputs, *extra],
        outputs,
        names,
        ["u", "s_next", "raw", "shown", "ahead"],
    )


def collocated_law(spec: Spec, g: CollocatedGains, theta: ca.SX | None = None) -> CollocatedLaw:
    """The law of the module docstring as one CasADi Function ``(s, y, r, first) -> (u, s_next,
    raw, shown)`` and the layout of its state ``s``: ``tI`` the link integral, ``z`` the matched
    observers (3 per joint), ``u`` the last ``lag + 1`` torques (newest first), ``yp`` the last
    measurement, ``m`` the tip-payload estimate, ``rf`` the filtered residual. ``first`` (1 on
    the first step after a reset) keeps the observers where the reset put them. ``shown``:
    ``[th_d, tau_L, dhat_m, tau_I, m]`` per joint
    (``collocated_controller.CollocatedController.internals``). One symbolic definition serves
    the simulation (compiled), the exact linearisation of the coupled check and the exported C.
    ``reset``: a Function ``y -> s`` (the observers at ``z = Lx y``, no disturbance estimated;
    the torque history at the springs' torque, the static load; the rest zero), so that Python
    and C reset alike. ``g``: the gains (``design.arm.gains.collocated_gains``: the spec's, with
    the ones it leaves free designed), numbers, or expressions of the symbols ``theta``, which
    then are the step's fifth input."""
    from seadesign.design.arm import reference_delay as rd
    from seadesign.design.arm.jets import reference_dynamics
    from seadesign.design.arm.payload_estimate import floors, payload_estimate
    from seadesign.design.arm.preview import Nominal, previewed, reset_state

    n, T = len(spec.joints), spec.sample_time
    k = ca.DM([j.nominal.stiffness for j in spec.joints])
    J = ca.DM([j.nominal.motor_inertia for j in spec.joints])
    bJ = ca.DM([j.nominal.motor_damping for j in spec.joints])
    limits = [j.torque_limit for j in spec.joints]
    lag = max(round(j.implementation.max_delay / T) for j in spec.joints)
    P = spec.preview
    sl, o = _state_layout(n, lag, g.lag, P)
    s, y, r, first = (
        ca.SX.sym("s", o),
        ca.SX.sym("y", 4 * n),
        # with a preview: the jet at t + H, then the delay line's slot of t (reference_delay)
        ca.SX.sym("r", 5 * n + (rd.SLOT_PER_JOINT * n if P else 0)),
        ca.SX.sym("first"),
    )
    model = reference_dynamics(nominal_arm(spec))
    th, dth, q = y[0::4], y[1::4], y[2::4]
    m = s[sl["m"]][0]
    now, fresh = rd.reference_terms(model, r, m, n, P)
    qd, dqd, ddqd, tau, d1, d2, g_d = now
    tau_s = k * (th - q)
    obs = (
        _matched_observers(spec, s, y, first, sl, lag, J)
        if g.observer
        else _Observers(s[sl["z"]], np.zeros((3 * n, 4 * n)), ca.SX.zeros(n))
    )
    m_next, rf_next = s[sl["m"]], s[sl["rf"]]
    if g.payload:
        terms = (tau_s, tau, g_d)
        m_next, rf_next = payload_estimate(model, s, sl, q, m, terms, g, T, floors(spec))
    tI = s[sl["tI"]]
    tau_L = tau + tI
    thd, dthd, ddthd = qd + tau_L / k, dqd + d1 / k, ddqd + d2 / k
    e = thd - th
    stiff, extra = _lagged_stiffness(g, e, s[sl["ef"]] if g.lag else None, first, T)
    u0 = tau_L + stiff + _const(g.Kd) * (dthd - dth)
    u0 = u0 + J / (1.0 + g.Kt) * ddthd + bJ * dthd
    raw = (1.0 + g.Kt) * u0 - g.Kt * tau_s + obs.dm
    if g.rayleigh:  # Rayleigh link damping through the motors
        raw = raw - _rayleigh_damping(spec, y, q, m, dqd, dthd, g)
    # Clipped to each joint's limit (a joint without one is not clipped, and its integral is
    # never held); the integral holds while its joint clips.
    u, clipping = _clipped(raw, limits)
    if P:  # the bang ahead of a predicted excess: the law clipping by choice (preview.py)
        motion = (dthd, ddthd, obs.dm)
        ahead = rd.jets(fresh, m)
        nom = Nominal(k, J, bJ, limits)
        raw, clipping, pv_next = previewed(
            nom, (P, T), s[sl["pv"]], ahead, tI, motion, first, clipping, raw
        )
        u, _ = _clipped(raw, limits)
        extra.append(pv_next)
    tI_next = ca.if_else(clipping, tI, tI + T * _const(g.Ki) * (qd - q))
    hist = s[sl["u"]]
    hist_next = ca.vertcat(u, hist[: lag * n]) if lag else u
    s_next = ca.vertcat(tI_next, obs.z_next, hist_next, y, m_next, rf_next, *extra)
    shown = ca.vertcat(thd, tau_L, obs.dm, tI, ca.repmat(m, n, 1))
    reset = _reset_function(y, k, obs.z0, lag, g.lag, reset_state(n) if P else np.zeros(0))
    outputs = [u, s_next, raw, shown, fresh]
    slot = rd.slot_function(model, n) if P else None
    return CollocatedLaw(_step_function([s, y, r, first], theta, outputs), sl, reset, slot)
