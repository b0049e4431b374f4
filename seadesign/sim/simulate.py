"""Closed-loop simulation: a spec's scenario, its actual plant, sensors and a controller.

The plant is integrated with fixed-step RK4, ``substeps`` steps per controller period with the
torque held (``plants.arm``): deterministic, matched to the sampled controller (a zero-order
hold is exactly what the drive applies) and cheap; the substep count resolves the fastest
plant mode (spring, joint friction slope, ball contact) and keeps the ball friction's overdamped
modes stable (``Arm.suggest_substeps``). Everything that is random (uncertain
parameters, sensor noise) is drawn from explicit seeds in the spec; the plant with its drawn
parameters is ``actual_plant``'s.

True disturbances (for the traces) follow Eqs. (3)-(4) against the *nominal* design model:
``tau_mtc = u - k_n (qJ - qm) - J_n qJ'' - b_Jn qJ'`` and ``tau_mmtc = k_n (qJ - qm) -
m_n qm'' - b_mn qm'``, with the true accelerations differentiated from the logged velocities.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from seadesign.design.actuation import Actuation
from seadesign.plants import Arm
from seadesign.plants.compiled import points_along
from seadesign.plants.engines import resized
from seadesign.results import Controller, SimulationResult, internals
from seadesign.sim.actual_plant import BENCH_LINK_LENGTH, Plant, build_plant
from seadesign.sim.demand import reference_demand
from seadesign.sim.native_loop import Run, native_loop
from seadesign.sim.sensors import SensorModel, Sensors
from seadesign.spec.modes import scenario_modes
from seadesign.spec.references import sample
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Mode, Spec

Array = NDArray[np.float64]


def _permutation(plant: Plant, n: int) -> NDArray[np.intp]:
    """Indices into the concatenated arm states giving [qJ, qJ', qm, qm'] per joint."""
    perm = np.empty(4 * n, dtype=np.intp)
    offset = 0
    for arm, js in zip(plant.arms, plant.joint_of_arm, strict=True):
        m = len(js)
        for local, j in enumerate(js):
            perm[4 * j : 4 * j + 4] = offset + np.array([0, m, 2 * m, 3 * m]) + local
        offset += arm.n_states
    return perm


def _segment_arms(plant: Plant, act: Actuation, T: float) -> list[tuple[Arm, ...]]:
    """The arms that integrate each segment of a period (the plant's own for a whole period)."""
    out = []
    for length, _ in act.segments:
        if abs(length - T) <= 1e-12 * T:
            out.append(plant.arms)
        else:
            out.append(
                tuple(
                    resized(a, length, max(1, math.ceil(a.substeps * length / T)))
                    for a in plant.arms
                )
            )
    return out


def _rest_state(plant: Plant, q0: Array, w: Array) -> Array:
    """The arms at rest at ``q0``, springs holding the posture (payloads ``w`` attached)."""
    return np.concatenate(
        [
            a.rest_state(q0[list(js)], w if a.n_payloads else None)
            for a, js in zip(plant.arms, plant.joint_of_arm, strict=True)
        ]
    )


class _Drives:
    """The plant over one period with the torques as the drives apply them (``Actuation``): at
    once, or from a ring of the last torques (row ``(head - i) % depth`` holds ``u_{k-i}``;
    before the first sample the drives hold the static load), each segment of the period
    integrated with the torque its joints see, their ``u_{k-m-1}`` or ``u_{k-m}`` (a segment in
    which every joint sees the same lag reads one row of the ring). ``w``: the payloads attached,
    an array the run updates in place."""

    def __init__(self, spec: Spec, plant: Plant, q0: Array, w: Array) -> None:
        T = spec.sample_time
        arms, groups = plant.arms, [list(js) for js in plant.joint_of_arm]
        self.arms, self.groups = arms, groups
        self.bounds = np.cumsum([0] + [a.n_states for a in arms])
        act = Actuation.of([j.implementation.max_delay for j in spec.joints], T)
        self.seg_arms = _segment_arms(plant, act, T)
        # Torques u_{k-i} (rows); before the first sample the drives hold the static load.
        held = np.concatenate(
            [
                a.holding_torque(q0[js], w if a.n_payloads else None)
                for a, js in zip(arms, groups, strict=True)
            ]
        )
        # A ring of the last torques: row (head - i) % depth holds u_{k-i}.
        self.history = np.tile(held, (int(act.whole.max()) + 2, 1)) if not act.immediate else None
        self.depth = 0 if self.history is None else self.history.shape[0]
        self.head = 0
        # Per segment, the torque each joint sees: its u_{k-m-1} (on_old) or u_{k-m}; a segment
        # in which every joint sees the same lag reads one row of the ring.
        self.lags = [np.where(on_old, act.whole + 1, act.whole) for _, on_old in act.segments]
        self.uniform = [
            int(lag[0]) if lag.size and np.all(lag == lag[0]) else None for lag in self.lags
        ]
        self.joint_index = np.arange(len(spec.joints))
        self.single = len(arms) == 1
        self.w = w if arms[0].n_payloads else None

    def period(self, state: Array, u: Array) -> Array:
        """The plant state one period after ``state``, ``u`` the torques computed at its start."""
        history = self.history
        if history is None:
            return _advance(state, u, self.arms, self.groups, self.bounds, self.w, self.single)
        depth = self.depth
        self.head = head = (self.head + 1) % depth
        history[head] = u
        for lag, same, seg in zip(self.lags, self.uniform, self.seg_arms, strict=True):
            applied = (
                history[(head - same) % depth]
                if same is not None
                else history[(head - lag) % depth, self.joint_index]
            )
            state = _advance(state, applied, seg, self.groups, self.bounds, self.w, self.single)
        return state


def _references(spec: Spec, sc: Scenario, modes: tuple[Mode, ...], t: Array, y: Array) -> Array:
    """The scenario's references at the instants ``t`` (N, 5 n), starting where the robot is:
    the link angle, or the measured spring torque (force joints: its jet to the second
    derivative)."""
    n = len(spec.joints)
    R = np.zeros((t.size, 5 * n))
    for i, ref in enumerate(sc.references):
        rest = (
            y[4 * i + 2]
            if modes[i] is Mode.POSITION
            else spec.joints[i].nominal.stiffness * (y[4 * i] - y[4 * i + 2])
        )
        vals = sample(ref, t, float(rest))
        if modes[i] is Mode.FORCE:
            vals[:, 3:] = 0.0
        R[:, 5 * i : 5 * i + 5] = vals
    return R


class _Log:
    """What a run records per sample ``k``: the true plant state ``X``, the measurement ``Y``,
    the torque ``U``, the controller's flags and estimates ``E`` (if it has them) and its
    internals, named, ``(N, n)`` each (``shown``)."""

    def __init__(self, N: int, n: int, controller: Controller) -> None:
        self.N, self.n = N, n
        self.X = np.empty((N, 4 * n))
        self.Y = np.empty((N, 4 * n))
        self.U = np.empty((N, n))
        self.flags = np.zeros((N, n), dtype=np.int32)
        self.E = np.empty((N, 6 * n)) if controller.estimates() is not None else None
        self.shown: dict[str, Array] = {}  # the controller's internals, named, (N, n)
        self.has_flags = hasattr(controller, "flags")

    def record(self, k: int, x_true: Array, y: Array, u: Array, controller: Controller) -> None:
        """Sample ``k``: the state and measurement the controller stepped on, its torque."""
        self.X[k] = x_true
        self.Y[k] = y
        self.U[k] = u
        if self.has_flags:
            self.flags[k] = controller.flags  # type: ignore[attr-defined]
        if self.E is not None:
            self.E[k] = controller.estimates()
        inside = internals(controller)
        if inside:
            for name, value in inside.items():
                if name not in self.shown:
                    self.shown[name] = np.full((self.N, self.n), np.nan)
                self.shown[name][k] = value


def simulate(
    spec: Spec,
    sc: Scenario,
    controller: Controller,
    plant: Plant | None = None,
    progress: Callable[[float], None] | None = None,
    native: bool = True,
) -> SimulationResult:
    """Run ``sc`` with ``controller`` on the spec's actual plant; everything sampled at T. With
    ``native``, the loop runs in C where controller and plant are compiled (``native_loop``:
    the same arithmetic, bit-identical results)."""
    plant = plant if plant is not None else build_plant(spec, sc)
    n = len(spec.joints)
    modes = scenario_modes(spec, sc)
    T = spec.sample_time
    N = math.floor(sc.duration / T + 1e-9) + 1
    t: Array = np.arange(N, dtype=np.float64) * T
    q0 = np.array(sc.initial if sc.initial is not None else [0.0] * n)
    masses = np.array([p.mass for p in sc.payloads])
    attach_at = np.array([p.time for p in sc.payloads])
    # At rest at t = 0, springs holding the initial posture (payloads attached at t <= 0 too).
    w = np.where(attach_at <= 0.0, masses, 0.0)
    state = _rest_state(plant, q0, w)
    perm = _permutation(plant, n)
    drives = _Drives(spec, plant, q0, w)
    sensors = Sensors(SensorModel.of([j.implementation for j in spec.joints]), n, T, N)
    y = sensors.reset(state[perm])
    # References start where the robot is: the link angle, or the measured spring torque.
    R = _references(spec, sc, modes, t, y)
    # A controller with a preview is given the reference that far ahead (its delay line holds
    # the jets of t: design.arm.reference_delay).
    ahead = int(getattr(controller, "preview", 0))
    fed = _references(spec, sc, modes, t + ahead * T, y) if ahead else R
    controller.reset(y)
    for k in range(min(ahead, N)):  # the planner's first jets (design.arm.reference_delay)
        controller.preload(R[k])  # type: ignore[attr-defined]
    log = _Log(N, n, controller)
    events: dict[int, list[int]] = {}
    for idx, k in enumerate(np.searchsorted(t, attach_at - 1e-12)):
        events.setdefault(int(k), []).append(idx)
    every = max(1, N // 100)
    x_true = state[perm]
    t_start = time.perf_counter()
    run = Run(fed, state, perm, y)  # the loop steps the controller on what it is given
    loop = native_loop(controller, drives, sensors, log, run) if native else None
    if loop is not None:
        loop.run_all(N, events, w, masses, progress, every)
    for k in range(N if loop is None else 0):
        if k in events:
            for idx in events[k]:
                w[idx] = masses[idx]
        u = controller.step(y, fed[k])
        log.record(k, x_true, y, u, controller)
        state = drives.period(state, u)
        x_true = state[perm]
        y = sensors.measure(x_true)
        if progress is not None and k % every == 0:
            progress(k / N)
    wall = time.perf_counter() - t_start
    if progress is not None:
        progress(1.0)
    res = _result(spec, sc, controller, plant, modes, t, (R, fed), log, wall)
    return dataclasses.replace(res, internals=log.shown) if log.shown else res


def _advance(
    state: Array,
    u: Array,
    arms: tuple[Arm, ...],
    groups: list[list[int]],
    bounds: NDArray[np.intp],
    w: Array | None,
    single: bool,
) -> Array:
    """The plant state after one segment with the torques ``u`` held."""
    if single:
        return arms[0].step(state, u, w)
    return np.concatenate(
        [a.step(state[bounds[i] : bounds[i + 1]], u[groups[i]]) for i, a in enumerate(arms)]
    )


def _result(
    spec: Spec,
    sc: Scenario,
    controller: Controller,
    plant: Plant,
    modes: tuple[Mode, ...],
    t: Array,
    references: tuple[Array, Array],
    log: _Log,
    wall: float,
) -> SimulationResult:
    """The run's ``SimulationResult`` from what it recorded (the module docstring's true
    disturbances, the geometry, the contact and its normal force); ``references``: the jets at
    ``t`` and what the controller was given (``simulate``)."""
    from seadesign.design.controller import FLAG_SATURATED

    X, Y, U, flags, E = log.X, log.Y, log.U, log.flags, log.E
    n = len(spec.joints)
    T = spec.sample_time
    nom = [j.nominal for j in spec.joints]
    R, fed = references
    ref = R[:, 0::5]
    qJ, dqJ, qm, dqm = (X[:, c::4] for c in range(4))
    ddqJ = np.gradient(dqJ, T, axis=0)
    ddqm = np.gradient(dqm, T, axis=0)
    kn, Jn, bJ, mn, bm = (
        np.array([getattr(p, f) for p in nom])
        for f in ("stiffness", "motor_inertia", "motor_damping", "link_inertia", "link_damping")
    )
    tau_n = kn * (qJ - qm)
    dist = np.empty((t.size, 2 * n))
    dist[:, 0::2] = U - tau_n - Jn * ddqJ - bJ * dqJ  # Eq. (3), against the nominal model
    dist[:, 1::2] = tau_n - mn * ddqm - bm * dqm  # Eq. (4)
    force = np.array([m is Mode.FORCE for m in modes])
    actual = np.where(force, plant.stiffness * (qJ - qm), qm)
    measured = np.where(force, kn * (Y[:, 0::4] - Y[:, 2::4]), Y[:, 2::4])
    points, contact = _geometry(plant, qm, X, n)
    ball = normal = normal_ref = None
    if sc.ball is not None:
        ball = (sc.ball.x, sc.ball.y, sc.ball.radius)
        normal = normal_force(points[:, -1], contact, ball)
        if sc.contact_force is not None:
            normal_ref = sample(sc.contact_force, t, float(normal[0]))[:, 0]
    return SimulationResult(
        scenario=sc.name,
        controller=controller.name,
        joint_names=tuple(j.name for j in spec.joints),
        modes=tuple(m.value for m in modes),
        t=t,
        reference=ref,
        controlled=actual,
        measured_controlled=measured,
        motor_torque=U,
        saturated=(flags & FLAG_SATURATED) != 0,
        y=Y,
        x=X,
        disturbance=dist,
        estimate=E,
        points=points,
        contact_force=contact,
        ball=ball,
        contact_normal_force=normal,
        contact_force_reference=normal_ref,
        settle_time=sc.settle,
        wall_time=wall,
        plant_steps_per_sample=plant.arms[0].substeps,
        info=_info(t, X, wall),
        r=fed,
        demand=reference_demand(plant.arms, plant.joint_of_arm, modes, sc, t, R, plant.demands),
        torque_limit=np.array([j.torque_limit for j in spec.joints], dtype=np.float64),
    )


def _info(t: Array, X: Array, wall: float) -> dict[str, float]:
    """The run's real-time factor and, if the plant's state became non-finite (a diverging run
    driven past what its RK4 substeps resolve, e.g. a Dahl hysteresis element spun at the
    drive's top speed), when (``plant_nonfinite_at``, s): from there its metrics are null."""
    info = {"real_time_factor": float(t[-1] / wall) if wall > 0 else math.inf}
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        info["plant_nonfinite_at"] = float(t[int(np.argmax(bad))])
    return info


def _geometry(plant: Plant, qm: Array, X: Array, n: int) -> tuple[Array, Array]:
    """Joint and tip positions per sample (forward kinematics), and the contact force."""
    N = qm.shape[0]
    if len(plant.arms) == 1 and plant.joint_of_arm[0] == tuple(range(n)) and n > 0:
        arm = plant.arms[0]
        if arm.params.urdf is not None:
            # The URDF's forward kinematics (plane of contact x-z), (n+1, 2) per sample.
            points = points_along(arm.params, qm)
        else:
            lengths = np.array([lk.length for lk in arm.params.links])
            angles = np.cumsum(qm, axis=1)
            steps = np.stack([lengths * np.cos(angles), lengths * np.sin(angles)], axis=2)
            points = np.concatenate([np.zeros((N, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
        contact = np.zeros((N, 2))
        if arm.params.ball is not None:
            # Hysteresis state is not logged; it does not enter the contact force.
            states = np.zeros((N, arm.n_states))
            for c in range(4):  # [qJ, qJ', qm, qm'] per joint -> [qJ (n), qJ' (n), ...]
                states[:, c * n : (c + 1) * n] = X[:, c::4]
            contact = arm.contact_forces(states)
        return points, contact
    # Benches: each link drawn from its own base, side by side.
    points = np.zeros((N, n + 1, 2))
    for j in range(n):
        points[:, j + 1, 0] = j * 2 * BENCH_LINK_LENGTH + BENCH_LINK_LENGTH * np.cos(qm[:, j])
        points[:, j + 1, 1] = BENCH_LINK_LENGTH * np.sin(qm[:, j])
    return points, np.zeros((N, 2))


def normal_force(tip: Array, force: Array, ball: tuple[float, float, float]) -> Array:
    """The contact force's component along the ball's outward normal at the tip, ``F . n`` with
    ``n = (tip - c) / |tip - c|`` (N, per sample; ``tip`` (N, 2), ``force`` (N, 2))."""
    d = tip - np.array(ball[:2])
    dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    return np.asarray(np.sum(force * d, axis=1) / dist, dtype=np.float64)
