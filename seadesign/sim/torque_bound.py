"""What any torque history could do for one joint under its torque limit: the smallest max link
error over a window of a position scenario, by a linear program (cvxpy + Clarabel), free from
the window's start or only from ``H`` seconds before the reference first asks more than the
limit (the lead).

The joint alone, every other joint exactly on its reference: its link sees ``m(t) = M_jj(q_r)``
and the link torque the reference needs, ``tau_r = (M q_r'' + C q_r' + g)_j`` of the actual arm
with the scenario's payloads attached as the run attaches them (the error's effect on ``M``,
``C`` and ``g`` is left out: second order in millimetre errors; so are the link's damping and
friction and the Stribeck excess, which ``sim.demand`` includes: its peak differs by ~0.1 N m
on planar3's wrist). With ``e = q - r``:

    m e''    = k (th - q) - tau_r,
    J th''   = u - k (th - q) - bJ th' - Fc sign(th_r'),    |u| <= limit,

``Fc`` the motor's Coulomb friction opposing the planned motion, semi-implicit Euler at the
sample time, starting on the reference (``e = 0``, ``th = th_r``). Minimise ``max |e|`` over
the window.

Lead ``H``: a law that sees the reference only as it comes (its jet at ``t``, which is what
``<name>_step`` receives) cannot know that a demand above the limit is ahead, so it tracks
exactly while it can. The bound with lead ``H`` fixes ``u`` to the exact-tracking torque

    u_r = J th_r'' + bJ th_r' + tau_r + Fc sign(th_r'),    th_r = r + tau_r / k,

(its differences taken as the recursion takes them, so that it keeps ``e = 0`` exactly)
before ``t_c - H``, ``t_c`` the first instant where ``|u_r|`` exceeds the limit, and optimises
it after, knowing the whole rest of the reference. ``H = 0`` is the best that any law which
tracks a feasible reference exactly does without preview (even one that knows the rest of the
reference once it clips); ``H = inf`` the unrestricted bound. ``H > 0`` is a reaction time, not
a preview window: a law that sees only ``[t, t + H]`` does worse. A law at the ``H = 0`` value
is optimal for its information; one well above it is what sets the error (engineering notes,
"The worst draw and the preview bound", and the preview prototype round after it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from seadesign.plants import Arm
from seadesign.sim.actual_plant import build_plant
from seadesign.spec.references import sample
from seadesign.spec.spec import Spec

if TYPE_CHECKING:
    from seadesign.results import SimulationResult
    from seadesign.spec.scenarios import Scenario

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TorqueBound:
    """The bound of one joint over one window: what exact tracking needs, and the smallest max
    link error (rad) for each preview (s; ``inf``: the whole reference known)."""

    joint: str
    window: tuple[float, float]
    limit: float
    peak_demand: float  # max |u_r| over the window, N m (this model's: see the docstring)
    over_limit: tuple[float, float] | None  # first and last instant with |u_r| > limit, s
    max_error: dict[float, float]  # lead H (s) -> smallest max |e|, rad


@dataclass(frozen=True)
class _JointWindow:
    """One joint over the window as the LP sees it (module docstring): the instants ``t``, the
    reference ``r``, the link torque it needs ``tau_r`` and the link inertia ``m`` along it, the
    actual spring ``k``, motor inertia, damping and Coulomb friction ``fc``, the torque limit,
    and exact tracking: ``th_r``, its backward difference ``dth_r``, the friction's sign and the
    torque ``u_r`` that keeps ``e = 0``."""

    t: Array
    r: Array
    tau_r: Array
    m: Array
    k: float
    inertia: float
    damping: float
    fc: float
    limit: float
    T: float
    th_r: Array
    dth_r: Array
    sign: Array
    u_r: Array


class _LinkDemand(NamedTuple):
    """What joint ``j``'s link meets along the references (``_link_demand``)."""

    r: Array  # its reference (rad)
    tau_r: Array  # the link torque it needs (N m)
    m: Array  # its link inertia M_jj(q_r) (kg m^2)


def _link_demand(spec: Spec, sc: Scenario, arm: Arm, j: int, t: Array) -> _LinkDemand:
    """Joint ``j`` at the instants ``t``: its reference, the link torque ``(M q_r'' + C q_r' +
    g)_j`` of the actual arm along every joint's reference and ``m = M_jj(q_r)``, the scenario's
    payloads attached as ``simulate`` attaches them."""
    start = sc.initial if sc.initial is not None else [0.0] * len(spec.joints)  # where runs start
    Q = np.stack([sample(r, t, float(q0)) for r, q0 in zip(sc.references, start, strict=True)], 1)
    attach = np.array([p.time for p in sc.payloads])
    masses = np.array([p.mass for p in sc.payloads])
    n = t.size
    tau_r, m = np.zeros(n), np.zeros(n)
    for i in range(n):
        q, dq, ddq = Q[i, :, 0], Q[i, :, 1], Q[i, :, 2]
        w = np.where(t[i] >= attach - 1e-12, masses, 0.0)  # as ``simulate`` attaches them
        M = arm.mass_matrix(q, w)
        tau_r[i] = (M @ ddq + arm.coriolis(q, dq, w) + arm.gravity_torque(q, w))[j]
        m[i] = M[j, j]
    return _LinkDemand(Q[:, j, 0], tau_r, m)


def _joint_window(spec: Spec, sc: Scenario, j: int, window: tuple[float, float]) -> _JointWindow:
    """Joint ``j`` of the spec's actual arm over ``window`` (``_JointWindow``)."""
    arm = build_plant(spec, sc).arms[0]
    T = spec.sample_time
    t = np.arange(window[0], window[1], T)
    r, tau_r, m = _link_demand(spec, sc, arm, j, t)
    act = arm.params.actuators[j]
    inertia, damping, k = act.motor_inertia, act.motor_damping, act.stiffness
    fc = arm.params.motor_friction[j].coulomb if arm.params.motor_friction else 0.0
    n = t.size
    th_r = r + tau_r / k
    # Exact tracking in the recursion below: e = 0 holds the spring at tau_r, so th = th_r and
    # th' its backward difference (started at rest in acceleration); u_r is what keeps it there.
    dth_r = np.empty(n)
    dth_r[1:] = np.diff(th_r) / T
    dth_r[0] = dth_r[1]
    sign = np.sign(dth_r)
    u_r = np.empty(n)
    u_r[:-1] = inertia * np.diff(dth_r) / T + damping * dth_r[:-1] + tau_r[:-1] + fc * sign[:-1]
    u_r[-1] = u_r[-2]
    limit = spec.joints[j].torque_limit
    return _JointWindow(t, r, tau_r, m, k, inertia, damping, fc, limit, T, th_r, dth_r, sign, u_r)


def _least_max_error(jw: _JointWindow, H: float, t_c: float) -> float:
    """The LP with lead ``H`` (``t_c`` the first instant over the limit), its optimal torque
    history re-checked: replayed through the model, not the solver's value."""
    import cvxpy as cp

    n, T, k, limit = jw.t.size, jw.T, jw.k, jw.limit
    r, tau_r, m, sign = jw.r, jw.tau_r, jw.m, jw.sign
    e, de, th, dth = (cp.Variable(n) for _ in range(4))
    u, worst = cp.Variable(n - 1), cp.Variable()
    spring = k * (th[:-1] - r[:-1] - e[:-1])
    cons = [
        e[0] == 0,
        de[0] == 0,
        th[0] == jw.th_r[0],
        dth[0] == jw.dth_r[0],
        cp.abs(e) <= worst,
        de[1:] == de[:-1] + T * cp.multiply(1.0 / m[:-1], spring - tau_r[:-1]),
        e[1:] == e[:-1] + T * de[1:],
        dth[1:]
        == dth[:-1] + T / jw.inertia * (u - spring - jw.damping * dth[:-1] - jw.fc * sign[:-1]),
        th[1:] == th[:-1] + T * dth[1:],
    ]
    if math.isfinite(limit):
        cons.append(cp.abs(u) <= limit)
    # before the law can see the demand coming (none for an unrestricted bound)
    blind = np.nonzero(jw.t[:-1] < t_c - H)[0] if math.isfinite(H) else np.zeros(0, int)
    if blind.size:
        cons.append(u[blind] == np.clip(jw.u_r[blind], -limit, limit))
    problem = cp.Problem(cp.Minimize(worst), cons)
    problem.solve(solver=cp.CLARABEL)
    if problem.status != cp.OPTIMAL:
        raise RuntimeError(f"torque bound LP for lead {H:g} s: {problem.status}")
    return _replayed_max_error(np.asarray(u.value), jw)


def torque_bound(
    spec: Spec,
    scenario: str,
    joint: str,
    window: tuple[float, float],
    previews: Sequence[float] = (math.inf,),
) -> TorqueBound:
    """The LP of the module docstring on the spec's actual plant (a sweep's sample is a spec:
    ``samples.sample_spec``) for the position scenario ``scenario`` of an arm."""
    from seadesign.spec.modes import scenario_modes
    from seadesign.spec.spec import Mode

    sc = next(s for s in spec.scenarios if s.name == scenario)
    if not all(m is Mode.POSITION for m in scenario_modes(spec, sc)) or sc.ball is not None:
        raise ValueError(f"scenario {scenario!r}: the bound needs every joint in position mode")
    names = [jt.name for jt in spec.joints]
    jw = _joint_window(spec, sc, names.index(joint), window)
    t, u_r = jw.t, jw.u_r
    over = np.nonzero(np.abs(u_r) > jw.limit)[0]
    t_c = float(t[over[0]]) if over.size else math.inf
    out: dict[float, float] = {H: _least_max_error(jw, H, t_c) for H in previews}
    return TorqueBound(
        joint,
        (float(window[0]), float(window[1])),
        float(jw.limit),
        float(np.abs(u_r).max()),
        (float(t[over[0]]), float(t[over[-1]])) if over.size else None,
        out,
    )


def _replayed_max_error(u: Array, jw: _JointWindow) -> float:
    """max |e| of the torque history ``u`` simulated through the LP's own recursion."""
    r, tau_r, m, k, T, sign = jw.r, jw.tau_r, jw.m, jw.k, jw.T, jw.sign
    inertia, damping, fc = jw.inertia, jw.damping, jw.fc
    e = de = 0.0
    th, dth = jw.th_r[0], jw.dth_r[0]
    worst = 0.0
    for i in range(u.size):
        spring = k * (th - r[i] - e)
        de += T * (spring - tau_r[i]) / m[i]
        dth += T / inertia * (u[i] - spring - damping * dth - fc * sign[i])
        e += T * de
        th += T * dth
        worst = max(worst, abs(e))
    return worst


#: The window of the yardstick around an excess of the reference's demand (s before its start,
#: after its end): the bang's lead and the recovery after the clip fall within it.
YARDSTICK_BEFORE, YARDSTICK_AFTER = 0.3, 0.5


def yardstick_notes(spec: Spec, results: Sequence[SimulationResult]) -> list[str]:
    """Per joint whose reference needs more than its limit on this plant (one scenario's runs,
    one per controller): each controller's max error around the excess against the bound of
    this module for the spec's preview (the least any law that sees the reference that far
    ahead reaches; one LP per joint) and without one."""
    from seadesign.spec.spec import Mode

    res = results[0] if results else None
    sc = next((s for s in spec.scenarios if res is not None and s.name == res.scenario), None)
    if res is None or sc is None or sc.ball is not None or res.demand is None:
        return []
    if res.torque_limit is None or any(m != Mode.POSITION.value for m in res.modes):
        return []
    H = spec.preview * spec.sample_time
    out = []
    for i, name in enumerate(res.joint_names):
        over = np.flatnonzero(np.abs(res.demand[:, i]) > res.torque_limit[i])
        if not over.size or not np.isfinite(res.demand[:, i]).all():
            continue
        t0 = max(float(res.t[over[0]]) - YARDSTICK_BEFORE, float(res.t[0]))
        t1 = min(float(res.t[over[-1]]) + YARDSTICK_AFTER, float(res.t[-1]))
        b = torque_bound(spec, sc.name, name, (t0, t1), (0.0, H) if H else (0.0,))
        bound = f"{1e3 * b.max_error[H]:.3g} mrad" + (
            f" ({1e3 * b.max_error[0.0]:.3g} without preview)" if H else ""
        )
        for r in results:
            inside = (r.t >= t0) & (r.t <= t1)
            law = float(np.abs(r.error[inside, i]).max())
            out.append(
                f"{sc.name}: `{r.controller}`'s max {name} error over {t0:.3g}-{t1:.3g} s is "
                f"{1e3 * law:.3g} mrad; the least any law that sees the reference "
                f"{1e3 * H:g} ms ahead reaches there is {bound} (sim.torque_bound, an LP on "
                "this plant)"
            )
    return out
