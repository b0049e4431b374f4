"""The SEA arm in MuJoCo: an independent physics engine behind the same interface as ``Arm``.

The model (``seadesign.plants.mujoco_model``: links from ``robot.links`` or the URDF, one
rotor, spring tendon and motor per SEA, payload bodies, the ball's contact pair) is built from
the same ``ArmParameters`` as the CasADi plant. What MuJoCo has no element for is done here:

* **friction**: the Coulomb level Fc of each side is the hinge's ``frictionloss`` (MuJoCo's
  dry friction, a constraint: it sticks instead of creeping); the Stribeck excess ``(Fs - Fc)
  exp(-(v/vs)^2) tanh(v/v_eps)`` is a passive force evaluated at every integrator stage
  (``seadesign.plants.mujoco_friction``; MuJoCo has no Stribeck curve).
* **Dahl hysteresis**: not a MuJoCo element; ``-tau_h`` acts on the rotor as a passive force,
  with ``tau_h`` at every stage the exact solution of the Dahl law (rate independent) over the
  rotor's increment ``dq`` since the step's start, ``tau_h = s + (tau_h0 - s) exp(-sigma |dq| /
  tau_max)``, ``s = tau_max sign(dq)``; after every MuJoCo step ``tau_h0`` takes its end value.
  Both run in a compiled MuJoCo plugin (its state in ``mjData.plugin_state``), or, without a C
  compiler, in a Python passive-force callback doing the same operations (slower).
* **substeps**: by default ``MujocoArm.suggest_substeps``, the CasADi plant's rule applied to
  the dynamics MuJoCo integrates smoothly: the joints' Coulomb levels are constraints here, not
  the CasADi plant's steep ``tanh`` (its fastest mode on planar3), so position scenarios need
  fewer RK4 steps (planar3: 1 per period against 4; contact: 3 against 4).
* **payloads**: a payload is attached by setting its slot body's ``body_mass`` at run time and
  ``mj_setConst`` (a point mass, as in the CasADi plant; no rebuild, no weld constraint whose
  softness would add a mode).
* **contact**: MuJoCo's soft contact is not a spring in N/m: its force solves ``(A + R) f =
  a_ref - a0`` with ``a_ref = -b v - k d r`` (impedance d, regulariser ``R = (1 - d)/d
  A_approx``). In statics ``f = k d r / R``; so the pair's ``solref`` is set to direct
  stiffness/damping ``(-K R / d, -D R)`` with R read from the engine (``efc_R``) while in
  contact: the static force is exactly the spec's ``K delta`` and the damping's ``D delta'``
  holds up to the ``A / R`` (~ d) share of the applied force the soft constraint also resists.
  The friction rows' reference damping (``solreffriction``) makes the sticking slope ``mu F_n /
  v_eps`` of the spec's regularised law at the current normal force; beyond it MuJoCo's cone
  limits the tangential force at mu F_n exactly (the CasADi plant's tanh approaches it
  smoothly). Contact forces are reported in the plane of contact (x-y, or x-z for a URDF).

* **log**: MuJoCo writes its warnings (e.g. "Nan, Inf or huge value in QVEL") to the console
  and to ``MUJOCO_LOG.TXT`` in the current directory. ``route_log`` sends them to
  ``seadesign.cache.cache_dir("mujoco")/MUJOCO_LOG.TXT`` instead, off the console: the event
  they report, a non-finite state, reaches the user through seadesign's own path (``simulate``
  reports when the plant's state became non-finite and nulls the metrics from there).

State, input and payload vectors are the CasADi plant's: ``x = [qJ, qJ', qm, qm', tau_h]`` (n
each), ``u`` (n motor torques, held over each ``step``), ``w`` (one mass per payload slot).
MuJoCo's own order of joints follows its body tree, so every access goes through
``jnt_qposadr`` / ``jnt_dofadr``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from seadesign.cache import cache_dir
from seadesign.plants.mujoco_friction import (
    INSTANCE,
    PassiveLaw,
    PythonPassive,
    attach,
    native_plugin,
)
from seadesign.plants.mujoco_model import (
    CONTACT_IMPEDANCE,
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    TINY_INERTIA,
    build_spec,
)
from seadesign.plants.parameters import ArmParameters, Friction, PlantSizes

Array = NDArray[np.float64]

__all__ = [
    "DEFAULT_INTEGRATOR",
    "INTEGRATORS",
    "MujocoArm",
    "available",
    "log_file",
    "require",
    "route_log",
]


def available() -> bool:
    """Whether the MuJoCo Python package can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def require() -> None:
    """Raise ``MissingDependencyError`` (exit code 2) unless MuJoCo can be imported."""
    if not available():
        from seadesign.errors import MissingDependencyError

        raise MissingDependencyError(
            "the MuJoCo plant needs the mujoco package: pip install 'seadesign[mujoco]' "
            "(or choose --engine casadi, the default)"
        )


def log_file() -> Path:
    """Where MuJoCo's log goes (``route_log``)."""
    return cache_dir("mujoco") / "MUJOCO_LOG.TXT"


def route_log(mujoco: Any) -> None:
    """Point MuJoCo's log (``mjLogConfig``, MuJoCo >= 4.0) at ``log_file()`` and off the
    console. MuJoCo does not create the folder: a missing one would drop the log silently,
    so it is made here; if it cannot be, the log is not written at all (never into the
    working directory)."""
    cfg = mujoco.MjLogConfig.get()
    path = log_file()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        cfg.logfile, cfg.logto_file = str(path), True
    except (OSError, ValueError):  # unwritable, or a path longer than mjLogConfig holds
        cfg.logto_file = False
    cfg.logto_console = False
    cfg.set()


class MujocoArm(PlantSizes):
    """The SEA arm ``params`` in MuJoCo; ``step`` advances one period ``dt`` with ``u`` held,
    ``substeps`` MuJoCo steps of ``dt / substeps`` (None: ``suggest_substeps``). Duck-typed as
    ``Arm`` for ``seadesign.sim.simulate``. ``passive`` says how the Stribeck and Dahl torques
    are evaluated: ``"plugin"`` (compiled), ``"python"`` (callback) or ``"none"`` (the arm has
    neither)."""

    engine = "mujoco"

    def __init__(
        self,
        params: ArmParameters,
        dt: float,
        substeps: int | None = None,
        integrator: str = DEFAULT_INTEGRATOR,
    ) -> None:
        import mujoco

        from seadesign.plants.arm import Arm

        self.params = params
        if substeps is None:
            substeps = MujocoArm.suggest_substeps(params, Arm.period(params, dt, 1)[0])
        self.dt, self.substeps = Arm.period(params, dt, substeps)
        self.integrator = integrator
        self._mj = mujoco
        route_log(mujoco)
        spec, self.layout = build_spec(params, integrator)
        self.law = PassiveLaw.of(params, self.layout.rotors, self.layout.links)
        plugin = native_plugin() if self.law.active else None
        if plugin is not None:
            attach(spec, plugin, self.law)
        m = spec.compile()
        m.opt.timestep = self.dt / self.substeps
        # A non-finite state stays non-finite, as in the CasADi plant (``simulate`` reports when),
        # instead of MuJoCo's silent reset to the model's rest pose, which also zeroes the
        # plugin's state and so would part the native and Python passive forces.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.model = m
        self.data = mujoco.MjData(m)
        self._scratch = mujoco.MjData(m)  # plugin state 0: no Stribeck or Dahl torques there
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, nm) for nm in self.layout.links]
        rid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, nm) for nm in self.layout.rotors]
        self._qm = np.array([m.jnt_qposadr[j] for j in jid])
        self._vm = np.array([m.jnt_dofadr[j] for j in jid])
        self._qJ = np.array([m.jnt_qposadr[j] for j in rid])
        self._vJ = np.array([m.jnt_dofadr[j] for j in rid])
        self._payload_ids = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, nm) for nm in self.layout.payloads],
            dtype=np.intp,
        )
        n = params.n_joints
        self.passive = "plugin" if plugin is not None else "python" if self.law.active else "none"
        self._python = PythonPassive(self.law, m, self.data) if self.passive == "python" else None
        # tau_h: the plugin's state [tau_h0 (n), qJ0 (n), on] or the Python evaluator's list.
        self._plugin_state: Array | None = None
        if plugin is not None:
            instance = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE)
            adr = int(m.plugin_stateadr[instance])
            self._plugin_state = self.data.plugin_state[adr : adr + 2 * n + 1]
        self._tau_h0 = np.zeros(n)  # the state's tau_h when the arm has no law
        # Views of the data, and the state x as one gather from [qpos, qvel, tau_h].
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        nq, nv = m.nq, m.nv
        self._gather = np.concatenate(
            [self._qJ, nq + self._vJ, self._qm, nq + self._vm, nq + nv + np.arange(n)]
        ).astype(np.intp)
        self._last: list[float] | None = None  # the state the data holds after the last step
        self._w_list = [0.0] * params.n_payloads  # the payload masses the model has
        self._force6 = np.zeros(6)
        self._calibrated: float | None = None  # the regulariser R the pair's solref is set for
        # World axes of the plane of contact (x-y for a planar chain, x-z for a URDF arm).
        self._plane = [0, 1] if params.urdf is None else [0, 2]
        self._ball_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")

    @staticmethod
    def suggest_substeps(params: ArmParameters, dt: float) -> int:
        """``Arm.suggest_substeps`` of the dynamics MuJoCo integrates smoothly: ``params`` with
        each side's friction reduced to its Stribeck excess (Coulomb level 0, static level Fs -
        Fc). The Coulomb level is ``frictionloss``, a constraint, so the CasADi plant's steep
        ``tanh(v / v_eps)`` mode at the full level Fs (its fastest on planar3) is not in the
        model; the excess's own slope and every other mode (springs, contact, its friction)
        are kept, with the same limits on ``|lambda| h``."""
        from seadesign.plants.arm import Arm

        def excess(f: Friction) -> Friction:
            if not (f.active and f.static != f.coulomb):
                return Friction()
            return replace(f, coulomb=0.0, static=f.static - f.coulomb)

        smooth = replace(
            params,
            motor_friction=tuple(excess(f) for f in params.motor_friction),
            link_friction=tuple(excess(f) for f in params.link_friction),
        )
        return Arm.suggest_substeps(smooth, dt)

    def __reduce__(self) -> tuple[type[MujocoArm], tuple[ArmParameters, float, int, str]]:
        return (MujocoArm, (self.params, self.dt, self.substeps, self.integrator))

    def resized(self, dt: float, substeps: int) -> MujocoArm:
        """The same arm stepping periods of ``dt`` in ``substeps`` (a fractional hold)."""
        return MujocoArm(self.params, dt, substeps, self.integrator)

    # ------------------------------------------------------------------------------------------
    # State and payloads

    def _write(self, d: Any, x: Array) -> None:
        """The angles and velocities of ``x`` into ``d``."""
        n = self.n_joints
        d.qpos[self._qJ] = x[0:n]
        d.qvel[self._vJ] = x[n : 2 * n]
        d.qpos[self._qm] = x[2 * n : 3 * n]
        d.qvel[self._vm] = x[3 * n : 4 * n]

    def _start(self, x: Array) -> None:
        """The simulation's data at state ``x``: its angles and velocities, tau_h as the
        evaluator's Dahl state at the present rotor angles, and ``mj_forward``."""
        n = self.n_joints
        self._write(self.data, x)
        tau_h = x[4 * n : 5 * n]
        if self._plugin_state is not None:
            state = self._plugin_state
            state[0:n] = tau_h
            state[n : 2 * n] = x[0:n]
            state[2 * n] = 1.0
        elif self._python is not None:
            self._python.set(tau_h)
        else:
            self._tau_h0[:] = tau_h  # no hysteresis: tau_h stays what it is
        self._mj.mj_forward(self.model, self.data)

    def _tau_h(self) -> ArrayLike:
        n = self.n_joints
        if self._plugin_state is not None:
            return self._plugin_state[0:n]
        if self._python is not None:
            return self._python.tau_h
        return self._tau_h0

    def _set_payload(self, payload: ArrayLike | None) -> None:
        if payload is None:
            if not any(self._w_list):
                return
            w = np.zeros(self.n_payloads)
        else:
            w = np.asarray(payload, dtype=float)
            if w.tolist() == self._w_list:
                return
        self._w_list = w.tolist()
        self.model.body_mass[self._payload_ids] = w
        self._mj.mj_setConst(self.model, self._scratch)
        self._calibrated = None

    def _calibrate(self, d: Any) -> None:
        """Set the pair's solref (and solreffriction) from the engine's regulariser R of the
        contact's normal row, so that its static force is K delta and its damping D delta'."""
        if self.layout.contact is None or d.ncon == 0:
            return
        c = d.contact[0]
        row = int(c.efc_address)
        if row < 0:
            return
        R = float(d.efc_R[row])
        ball = self.params.ball
        assert ball is not None
        pair = self.model.pair_solref[0]
        d_ = CONTACT_IMPEDANCE
        if self._calibrated is None or abs(R - self._calibrated) > 1e-9 * abs(R):
            # Direct solref (-k, -b) enters as K = k / dmax^2, B = b / dmax, and a_ref = -B v
            # - K d r: the static force is K d r / R, the damping's B v / R.
            pair[0] = -ball.stiffness * R * d_
            pair[1] = -ball.damping * R * d_
            self._calibrated = R
        if ball.has_friction:
            # Sticking slope B_f / R_t (R_t: the friction row's regulariser) equal to the
            # regularised law's mu F_n / v_eps at the present normal force.
            self._mj.mj_contactForce(self.model, d, 0, self._force6)
            normal = max(float(self._force6[0]), 0.0)
            Rt = float(d.efc_R[row + 1])
            slope = ball.friction * max(normal, 1e-3) / ball.slip_velocity
            self.model.pair_solreffriction[0][:] = [-TINY_INERTIA, -slope * Rt * d_]

    # ------------------------------------------------------------------------------------------
    # Simulation

    def step(self, x: Array, u: Array, payload: Array | None = None) -> Array:
        """The state one period ``dt`` later, ``u`` (and ``payload``) held constant: one
        ``mj_step`` call of ``substeps`` steps (the data is rewritten only if ``x`` is not the
        state it holds, i.e. the last step's result)."""
        self._set_payload(payload)
        xv = np.asarray(x, dtype=np.float64)
        if xv.tolist() != self._last:
            self._start(xv)
        if self.layout.contact is not None:
            self._calibrate(self.data)
        self._ctrl[:] = u
        if self._python is None:
            self._mj.mj_step(self.model, self.data, self.substeps)
        else:
            self._python.step(self.model, self.substeps)
        out = np.concatenate((self._qpos, self._qvel, self._tau_h()))[self._gather]
        self._last = out.tolist()
        return out

    def rest_state(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """Static equilibrium at link angles ``qm`` (zero velocities, tau_h 0): the spring
        deflection of ``holding_torque``, by MuJoCo's inverse dynamics."""
        n = self.n_joints
        q = np.asarray(qm, dtype=float).reshape(n)
        k = np.array([a.stiffness for a in self.params.actuators])
        qJ = q + self.holding_torque(q, payload) / k
        return np.concatenate([qJ, np.zeros(n), q, np.zeros(n), np.zeros(n)])

    def holding_torque(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """The motor torques that keep the arm at rest at ``qm``: MuJoCo's inverse dynamics at
        zero velocity and acceleration with the springs relaxed (gravity, payloads and the
        contact's static force; no Stribeck or Dahl torques: the scratch data's plugin state is
        off, and the Python callback is not installed)."""
        mj, m = self._mj, self.model
        n = self.n_joints
        self._set_payload(payload)
        d = self._scratch
        q = np.asarray(qm, dtype=float).reshape(n)
        self._write(d, np.concatenate([q, np.zeros(n), q, np.zeros(n)]))
        d.ctrl[:] = 0.0
        mj.mj_forward(m, d)
        self._calibrate(d)
        mj.mj_forward(m, d)
        d.qacc[:] = 0.0
        mj.mj_inverse(m, d)
        return np.array(d.qfrc_inverse[self._vm], dtype=np.float64)

    def contact_forces(self, states: ArrayLike) -> Array:
        """The force of the ball on the tip (in the plane of contact: world x, y of a planar
        chain, x, z of a URDF arm; N) at every row of ``states`` (N, 5n),
        MuJoCo's contact force at that state (no payload, no motor, Stribeck or Dahl torques:
        the scratch data's plugin state is off and the Python callback is not installed)."""
        X = np.asarray(states, dtype=np.float64)
        out = np.zeros((X.shape[0], 2))
        if self.layout.contact is None:
            return out
        mj, m, d = self._mj, self.model, self._scratch
        self._set_payload(None)
        d.ctrl[:] = 0.0
        for i, x in enumerate(X):
            self._write(d, x)
            mj.mj_forward(m, d)
            if d.ncon:
                self._calibrate(d)
                mj.mj_forward(m, d)
                mj.mj_contactForce(m, d, 0, self._force6)
                c = d.contact[0]
                # The force of geom 1 on geom 2 along the frame's normal (geom 1 to 2); MuJoCo
                # may order the pair by geom type (tip first against a capsule).
                sign = 1.0 if c.geom[0] == self._ball_geom else -1.0
                out[i] = sign * (c.frame.reshape(3, 3).T @ self._force6[:3])[self._plane]
        return out

    def measurement(self, x: ArrayLike) -> Array:
        """``y = [qJ, qJ', qm, qm']`` per joint (length 4n)."""
        n = self.n_joints
        xv = np.asarray(x, dtype=np.float64).reshape(5 * n)
        return np.asarray(xv[: 4 * n].reshape(4, n).T.reshape(-1), dtype=np.float64)
