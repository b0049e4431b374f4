"""Preview through the torque limits (``implementation.preview``): the arm-level law's bang ahead
of a predicted excess, and the motor model it predicts with, identified online.

With the reference jet ``r_a`` at ``t + H`` (``H`` the preview, ``P = H / T`` samples), per
joint (``k``, ``J``, ``bJ`` nominal; ``tau_a, tau_a', tau_a''`` the nominal arm's inverse
dynamics along ``r_a`` with the payload estimate, plus the link integral ``tau_I``):

    th_a' = q_a' + tau_a' / k,   th_a'' = q_a'' + tau_a'' / k      the motor jet it plans
    D     = (J + dJ) th_a'' + (bJ + dbJ) th_a' + f_c sgn(th_a') + tau_a     the torque it needs
    x     = |D| > L                                                what it cannot have

* **The bang.** On a rising edge of ``x`` the law estimates how long the excess will last
  from the predicted demand's slope and curvature (a parabola through the excess):
  ``s = sigma (D - D_prev) / T``, ``s_f+ = a s_f + (1 - a) s`` (``a = exp(-T / SLOPE_LAG)``, so
  that ``s_f`` is ``s`` of ``SLOPE_LAG`` ago), ``c = (s - s_f) / SLOPE_LAG``, duration
  ``t_e = 2 s / max(-c, CURVATURE_FLOOR)``, and leads it by ``l = min(LEAD_SHARE t_e, H)``: for the
  last ``l`` of the ``H`` before the excess, and through the excess until ``H`` after its end
  was seen at ``t + H``, it commands the limit ``sigma L`` (``sigma = sgn D``). The motor then
  winds its spring ahead of a demand it cannot meet, and the deficit
  during the excess is shared by an error before it. The optimal-control bound
  (``sim.torque_bound``) commands almost exactly this: the engineering notes' prototype round
  found the LP's optimum a bang at the limit from ``t_c - l``, with the best ``l`` about 0.36 of
  the excess's duration (32.5 ms of 90, 17.5 of 48). Stopped at the excess's start, the
  ordinary law would see the motor ahead and take the pre-load back (measured: 19.8 mrad on the
  draw the bang was for, against 18.3 without). The link integral holds
  while the bang fires, and the bang counts as saturation: it is the law clipping by choice.
* **The motor model** it predicts with: recursive least squares (forgetting ``ID_FORGET``) of
  the matched estimate ``dhat_m`` (what the motor meets besides its nominal model) on
  ``phi = [J th_d'', bJ th_d', F sgn(th_d')]`` along the reference (noise-free), parameters
  ``theta = [dJ / J, dbJ / bJ, f_c / F]``, ``F = COULOMB_SCALE L``:
  ``K = P phi / (lambda + phi^T P phi)``, ``theta+ = clip(theta + K (dhat_m - phi^T theta))``,
  ``P+ = (P - K phi^T P) / lambda``. It updates only while the joint's reference moves
  (``|th_d'| > EXCITATION_RATE``: fitted where a joint stands still it once set off a false
  bang) and neither clips nor fires; the estimates are projected onto ``ID_BOUND`` of nominal.
  Without it the nominal model cannot tell a draw whose motor needs 45 N m from one that needs
  41 N m, and every bang made the error worse (prototype round).

The identification and the bang act on the torque only through the bang, a finite open-loop
excursion; the coupled certificate (``coupled[...]``) covers the loop between them, linearised
away from the clip with the estimates frozen.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Share of the predicted excess's duration by which the bang leads it (the prototype round's
#: searched leads: 32.5 ms of a 90 ms excess, 17.5 ms of 48 ms).
LEAD_SHARE = 0.2
#: Time constant of the predicted demand's slope filter (s): the curvature is the slope's change
#: over it. Long against the sample (a difference of differences of a float32 demand), short
#: against an excess's rise (tens of ms).
SLOPE_LAG = 0.01
#: Least curvature the duration estimate divides by (N m/s^2): a demand that does not bend back
#: gives the longest lead, the whole preview.
CURVATURE_FLOOR = 1.0
#: Forgetting factor of the motor identification per update: a memory of ~20 s of motion.
ID_FORGET_TIME = 20.0
#: The identified deviations are projected onto +-ID_BOUND of nominal (the largest relative
#: tolerance a spec may state, ``spec.implementation.MAX_TOLERANCE``).
ID_BOUND = 0.5
#: Scale of the Coulomb regressor, as a share of the joint's torque limit: the identified
#: Coulomb friction is ``theta_2 COULOMB_SCALE L``, between 0 and ``COULOMB_SCALE L``.
COULOMB_SCALE = 0.05
#: Least motor reference rate at which the identification updates (rad/s).
EXCITATION_RATE = 0.05
#: Initial covariance of the normalised parameters (per N m^2 of residual): a first excited
#: sample moves them most of the way.
ID_PRIOR = 0.25
#: Per joint: the bang's ``D_prev, s_f, count, lead, sign, x_prev, left``, then the
#: identification's ``theta`` (3) and ``P``'s upper triangle (``_SYMMETRIC``: 6).
BANG_STATES = 7
STATE_PER_JOINT = BANG_STATES + 9
#: ``(i, j)`` of the stored entries of the symmetric ``P``, in order.
_SYMMETRIC = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


class PreviewStep(NamedTuple):
    """What the preview adds to one step of the law: per joint whether the bang fires and its
    torque, and the preview's next state (``STATE_PER_JOINT`` per joint)."""

    firing: ca.SX
    torque: ca.SX
    s_next: ca.SX


def reset_state(n: int) -> Array:
    """The preview's state after a reset: no bang pending (counter -1), estimates zero, the
    covariance at its prior."""
    s = np.zeros(STATE_PER_JOINT * n)
    for i in range(n):
        o = STATE_PER_JOINT * i
        s[o + 2] = s[o + 6] = -1.0
        s[o + BANG_STATES + 3 : o + STATE_PER_JOINT] = [ID_PRIOR * (i == j) for i, j in _SYMMETRIC]
    return s


class Nominal(NamedTuple):
    """The nominal motors and springs (``ca.DM`` per joint) and the torque limits."""

    k: ca.DM
    J: ca.DM
    bm: ca.DM
    limits: list[float]


def _identified(si: ca.SX, phi: ca.SX, dm: ca.SX, update: ca.SX, lam: float) -> tuple[ca.SX, ca.SX]:
    """One joint's RLS step (module docstring): ``(theta+, P+)``, unchanged unless ``update``;
    ``P`` symmetric, its upper triangle stored (``_SYMMETRIC``), and updated as such:
    ``P+_ij = (P_ij - K_i (P phi)_j) / lambda``."""
    o = BANG_STATES
    theta, stored = si[o : o + 3], si[o + 3 : o + 9]
    Pm = [[stored[_SYMMETRIC.index((min(i, j), max(i, j)))] for j in range(3)] for i in range(3)]
    g = ca.vertcat(*[sum(Pm[i][j] * phi[j] for j in range(3)) for i in range(3)])
    K = g / (lam + ca.dot(phi, g))
    upd = theta + K * (dm - ca.dot(phi, theta))
    lo = ca.DM([-ID_BOUND, -ID_BOUND, 0.0])
    hi = ca.DM([ID_BOUND, ID_BOUND, 1.0])
    upd = ca.fmin(ca.fmax(upd, lo), hi)
    P_upd = ca.vertcat(*[(Pm[i][j] - K[i] * g[j]) * (1.0 / lam) for i, j in _SYMMETRIC])
    return ca.if_else(update, upd, theta), ca.if_else(update, P_upd, stored)


def _bang(
    si: ca.SX, D: ca.SX, L: float, first: ca.SX, P: int, T: float
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """One joint's bang logic (module docstring): ``(firing, torque, [D, s_f, count, lead,
    sign, x, left]+)``. ``count`` counts the samples since the predicted excess began at
    ``t + H`` (-1: no bang pending), ``left`` the samples until the excess ends once its end has
    been seen at ``t + H`` (-1: not yet)."""
    D_prev, s_f, count, lead, sign, x_prev, left = (si[j] for j in range(BANG_STATES))
    x = ca.fabs(D) > L
    sigma = ca.sign(D)
    D_prev = ca.if_else(first > 0.5, D, D_prev)
    s = sigma * (D - D_prev) / T
    a = math.exp(-T / SLOPE_LAG)
    s_f_next = a * s_f + (1.0 - a) * s
    curvature = (s - s_f) / SLOPE_LAG
    duration = 2.0 * ca.fmax(s, 0.0) / ca.fmax(-curvature, CURVATURE_FLOOR)
    idle = count < 0
    trigger = ca.logic_and(ca.logic_and(x, x_prev < 0.5), ca.logic_and(idle, first < 0.5))
    ends = ca.logic_and(ca.logic_and(x_prev > 0.5, ca.logic_not(x)), ca.logic_not(idle))
    left_next = ca.if_else(ends, float(P), ca.if_else(left > 0, left - 1.0, left))
    over = ca.logic_and(left > 0, left_next <= 0)  # the excess is over: the bang stops
    count_next = ca.if_else(trigger, 0.0, ca.if_else(idle, count, count + 1.0))
    count_next = ca.if_else(over, -1.0, count_next)
    left_next = ca.if_else(over, -1.0, left_next)
    lead_new = ca.fmin(ca.floor(LEAD_SHARE * duration / T + 0.5), float(P))
    lead_next = ca.if_else(trigger, lead_new, lead)
    sign_next = ca.if_else(trigger, sigma, sign)
    firing = ca.logic_and(count_next >= P - lead_next, count_next >= 0)
    firing = ca.logic_and(firing, lead_next > 0)
    state = ca.vertcat(D, s_f_next, count_next, lead_next, sign_next, x, left_next)
    return firing, sign_next * L, state


def preview_step(
    nom: Nominal,
    s: ca.SX,
    ahead: tuple[ca.SX, ca.SX, ca.SX],
    motion: tuple[ca.SX, ca.SX, ca.SX],
    first: ca.SX,
    clipping: ca.SX,
    P: int,
    T: float,
) -> PreviewStep:
    """The preview's part of one step. ``s`` its state; ``ahead = (q_a', q_a'', tau_a)``:
    the reference's rate and acceleration at ``t + H``, the springs' torque it plans there and
    its two derivatives (stacked ``[tau, tau', tau'']``, 3 n); ``motion = (th_d', th_d'', dhat_m)``
    at ``t``; ``clipping`` per joint."""
    dq_a, ddq_a, tau3 = ahead
    dthd, ddthd, dm = motion
    n = len(nom.limits)
    lam = 1.0 - T / ID_FORGET_TIME
    firing, torque, parts = [], [], []
    for i, L in enumerate(nom.limits):
        si = s[STATE_PER_JOINT * i : STATE_PER_JOINT * (i + 1)]
        k, J, bJ = float(nom.k[i]), float(nom.J[i]), float(nom.bm[i])
        F = COULOMB_SCALE * L if math.isfinite(L) else 1.0
        theta = si[BANG_STATES : BANG_STATES + 3]
        tau, d1, d2 = tau3[i], tau3[n + i], tau3[2 * n + i]
        dth_a = dq_a[i] + d1 / k
        ddth_a = ddq_a[i] + d2 / k
        D = J * (1 + theta[0]) * ddth_a + bJ * (1 + theta[1]) * dth_a
        D = D + F * theta[2] * ca.sign(dth_a) + tau
        if math.isfinite(L):
            fire, u_b, bang_next = _bang(si, D, L, first, P, T)
        else:
            fire, u_b, bang_next = ca.SX(0), ca.SX(0), si[:BANG_STATES]
        phi = ca.vertcat(J * ddthd[i], bJ * dthd[i], F * ca.sign(dthd[i]))
        moving = ca.fabs(dthd[i]) > EXCITATION_RATE
        update = ca.logic_and(moving, ca.logic_not(ca.logic_or(clipping[i], fire)))
        update = ca.logic_and(update, first < 0.5)
        th_next, P_next = _identified(si, phi, dm[i], update, lam)
        firing.append(fire)
        torque.append(u_b)
        parts.append(ca.vertcat(bang_next, th_next, P_next))
    return PreviewStep(ca.vertcat(*firing), ca.vertcat(*torque), ca.vertcat(*parts))


def previewed(
    nom: Nominal,
    timing: tuple[int, float],
    pv: ca.SX,
    ahead: Any,
    tI: ca.SX,
    motion: tuple[ca.SX, ca.SX, ca.SX],
    first: ca.SX,
    clipping: ca.SX,
    raw: ca.SX,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(raw, held, pv+)`` with the preview (``preview_step``): the bang's torque where it
    fires, the integral held where the joint clips or the bang fires, the preview's next state.
    ``ahead``: the reference and the springs' torque jets at ``t + H`` (``reference_delay.Jets``
    at the current payload estimate); ``motion``: ``th_d', th_d'', dhat_m`` at ``t``;
    ``timing``: the preview in samples and the sample time."""
    n = len(nom.limits)
    planned = (ahead.dq, ahead.ddq, ca.vertcat(ahead.tau + tI, ahead.d1, ahead.d2))
    step = preview_step(nom, pv, planned, motion, first, clipping, *timing)
    held = ca.vertcat(*[ca.logic_or(clipping[i], step.firing[i]) for i in range(n)])
    return ca.if_else(step.firing, step.torque, raw), held, step.s_next
