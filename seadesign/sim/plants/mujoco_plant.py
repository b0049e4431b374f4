"""The SEA arm in MuJoCo: an independent physics engine behind the same interface as ``Arm``.

The model (``seadesign.sim.plants.mujoco_model``: links from ``robot.links`` or the URDF, one
rotor, spring tendon and motor per SEA, payload bodies, the ball's contact pair) is built from
the same ``ArmParameters`` as the CasADi plant. What MuJoCo has no element for is done here:

* **friction**: the Coulomb level Fc of each side is the hinge's ``frictionloss`` (MuJoCo's
  dry friction, a constraint: it sticks instead of creeping); the Stribeck excess ``(Fs - Fc)
  exp(-(v/vs)^2) tanh(v/v_eps)`` as ``qfrc_applied``, computed from the velocity at the start of
  every substep and held over it (MuJoCo has no Stribeck curve).
* **Dahl hysteresis**: its state tau_h is ours (MuJoCo has no such element); ``-tau_h`` is
  applied on the rotor through ``qfrc_applied`` and tau_h is advanced after every substep by
  the exact solution of the Dahl law over the rotor's angle increment (rate independent:
  ``tau_h = s + (tau_h0 - s) exp(-sigma |dq| / tau_max)``, ``s = tau_max sign(dq)``).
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

State, input and payload vectors are the CasADi plant's: ``x = [qJ, qJ', qm, qm', tau_h]`` (n
each), ``u`` (n motor torques, held over each ``step``), ``w`` (one mass per payload slot).
MuJoCo's own order of joints follows its body tree, so every access goes through
``jnt_qposadr`` / ``jnt_dofadr``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from seadesign.sim.plants.mujoco_model import (
    CONTACT_IMPEDANCE,
    DEFAULT_INTEGRATOR,
    INTEGRATORS,
    TINY_INERTIA,
    build_spec,
)
from seadesign.sim.plants.parameters import ArmParameters, Friction, PlantSizes

Array = NDArray[np.float64]

__all__ = ["DEFAULT_INTEGRATOR", "INTEGRATORS", "MujocoArm", "available", "require"]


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
            "(or choose --plant casadi, the default)"
        )


class _StribeckExcess:
    """The part of ``Friction``'s law above its Coulomb level (which ``frictionloss`` takes),
    ``(Fs - Fc) exp(-(v / vs)^2) tanh(v / v_eps)``, for one side of every joint at once."""

    def __init__(self, frictions: tuple[Friction, ...]) -> None:
        on = [f.active and f.static != f.coulomb for f in frictions]
        self.active = any(on)
        self.excess = np.array(
            [f.static - f.coulomb if a else 0.0 for f, a in zip(frictions, on, strict=True)]
        )
        self.inv_vs = np.array(
            [1.0 / f.stribeck_velocity if a else 0.0 for f, a in zip(frictions, on, strict=True)]
        )
        self.inv_eps = np.array(
            [1.0 / f.smoothing_velocity if a else 0.0 for f, a in zip(frictions, on, strict=True)]
        )

    def __call__(self, v: Array) -> Array:
        w = v * self.inv_vs
        return np.asarray(self.excess * np.exp(-w * w) * np.tanh(v * self.inv_eps))


class MujocoArm(PlantSizes):
    """The SEA arm ``params`` in MuJoCo; ``step`` advances one period ``dt`` with ``u`` held,
    ``substeps`` MuJoCo steps of ``dt / substeps`` (None = the CasADi plant's suggestion,
    ``Arm.suggest_substeps``). Duck-typed as ``Arm`` for ``seadesign.sim.simulate``."""

    engine = "mujoco"

    def __init__(
        self,
        params: ArmParameters,
        dt: float,
        substeps: int | None = None,
        integrator: str = DEFAULT_INTEGRATOR,
    ) -> None:
        import mujoco

        from seadesign.sim.plants.arm import Arm

        self.params = params
        self.dt, self.substeps = Arm.period(params, dt, substeps)
        self.integrator = integrator
        self._mj = mujoco
        spec, self.layout = build_spec(params, integrator)
        m = spec.compile()
        m.opt.timestep = self.dt / self.substeps
        self.model = m
        self.data = mujoco.MjData(m)
        self._scratch = mujoco.MjData(m)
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
        self._w = np.zeros(params.n_payloads)
        self._tau_h = np.zeros(params.n_joints)
        self._last: Array | None = None
        self._motor_excess = _StribeckExcess(params.motor_friction)
        self._link_excess = _StribeckExcess(params.link_friction)
        self._stribeck = self._motor_excess.active or self._link_excess.active
        self._dahl = any(h.active for h in params.hysteresis)
        self._h_max = np.array([h.max_torque or 1.0 for h in params.hysteresis])
        self._h_sigma = np.array([h.stiffness_sigma for h in params.hysteresis])
        self._h_on = np.array([h.active for h in params.hysteresis])
        self._force6 = np.zeros(6)
        self._calibrated: float | None = None  # the regulariser R the pair's solref is set for
        # World axes of the plane of contact (x-y for a planar chain, x-z for a URDF arm).
        self._plane = [0, 1] if params.urdf is None else [0, 2]
        self._ball_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")

    def __reduce__(self) -> tuple[type[MujocoArm], tuple[ArmParameters, float, int, str]]:
        return (MujocoArm, (self.params, self.dt, self.substeps, self.integrator))

    def resized(self, dt: float, substeps: int) -> MujocoArm:
        """The same arm stepping periods of ``dt`` in ``substeps`` (a fractional hold)."""
        return MujocoArm(self.params, dt, substeps, self.integrator)

    # ------------------------------------------------------------------------------------------
    # State and payloads

    def _write(self, d: Any, x: Array) -> None:
        n = self.n_joints
        d.qpos[self._qJ] = x[0:n]
        d.qvel[self._vJ] = x[n : 2 * n]
        d.qpos[self._qm] = x[2 * n : 3 * n]
        d.qvel[self._vm] = x[3 * n : 4 * n]

    def _read(self) -> Array:
        d = self.data
        return np.concatenate(
            [d.qpos[self._qJ], d.qvel[self._vJ], d.qpos[self._qm], d.qvel[self._vm], self._tau_h]
        )

    def _set_payload(self, payload: ArrayLike | None) -> None:
        w = np.zeros(self.n_payloads) if payload is None else np.asarray(payload, dtype=float)
        if np.array_equal(w, self._w):
            return
        self._w = w.copy()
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
        """The state one period ``dt`` later, ``u`` (and ``payload``) held constant."""
        mj, m, d = self._mj, self.model, self.data
        n = self.n_joints
        self._set_payload(payload)
        if self._last is None or not np.array_equal(x, self._last):
            self._write(d, np.asarray(x, dtype=float))
            self._tau_h[:] = x[4 * n : 5 * n]
            mj.mj_forward(m, d)
        self._calibrate(d)
        d.ctrl[:] = u
        if not (self._stribeck or self._dahl):
            mj.mj_step(m, d, self.substeps)
        else:
            qpos, qvel, applied = d.qpos, d.qvel, d.qfrc_applied
            iqJ, ivJ, ivm = self._qJ, self._vJ, self._vm
            tau_h = self._tau_h
            for _ in range(self.substeps):
                qJ0 = qpos[iqJ]
                applied[ivJ] = -tau_h - self._motor_excess(qvel[ivJ])
                applied[ivm] = -self._link_excess(qvel[ivm])
                mj.mj_step(m, d)
                if self._dahl:
                    dq = qpos[iqJ] - qJ0
                    s = self._h_max * np.sign(dq)
                    decay = np.exp(-self._h_sigma * np.abs(dq) / self._h_max)
                    tau_h[:] = np.where(self._h_on, s + (tau_h - s) * decay, tau_h)
        out = self._read()
        self._last = out.copy()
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
        contact's static force)."""
        mj, m = self._mj, self.model
        n = self.n_joints
        self._set_payload(payload)
        d = self._scratch
        q = np.asarray(qm, dtype=float).reshape(n)
        self._write(d, np.concatenate([q, np.zeros(n), q, np.zeros(n)]))
        d.qfrc_applied[:] = 0.0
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
        MuJoCo's contact force at that state (no payload)."""
        X = np.asarray(states, dtype=np.float64)
        out = np.zeros((X.shape[0], 2))
        if self.layout.contact is None:
            return out
        mj, m, d = self._mj, self.model, self._scratch
        self._set_payload(None)
        d.ctrl[:] = 0.0
        d.qfrc_applied[:] = 0.0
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
