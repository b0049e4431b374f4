"""Conventional baseline controllers, tuned to the proposed controller's bandwidth: PID, PD + DOb.

Both implement the ``Controller`` protocol of ``results.py`` joint by joint. Per joint the
controlled output ``y`` and its rate are the link angle ``qm`` and ``qm'`` (position joints, rad)
or the spring torque ``tau_s = k_n (qJ - qm)`` and ``tau_s' = k_n (qJ' - qm')`` (force joints,
N m); ``e = r0 - y`` with ``r0, r1`` the reference and its first derivative. Derivative terms
act on the *measured* rate, so nothing is differentiated numerically.

* ``PidController`` (``"pid"``, ``spec.modes.PID``)::

      u = sat(Kp e + Ki int(e) dt + Kd (r1 - y'))

  Integrator: backward Euler, ``I_k = I_{k-1} + T e_k``. Anti-windup by *conditional
  integration* (clamping): the sample's integration is discarded when the output saturates and
  ``e_k`` has the sign of the unsaturated output (integrating would drive it further into the
  limit). ``reset`` presets the integral term to the spring torque ``k_n (qJ - qm)`` the motor
  must supply to hold the measured deflection, so a controller switched on at rest does not jump.

* ``DobPdController`` (``"dob-pd"``, ``spec.modes.DOB_PD``): a first-order DOb on the motor
  side only (the matched channel) cancelling its estimate, plus a PD::

      u = sat(Kp e + Kd (r1 - y') + tau_hat),
      tau_hat = Q(s) [u - J_n qJ'' - b_Jn qJ' - tau_s],   Q(s) = g / (s + g),

  i.e. ``tau_hat`` estimates ``tau_mtc`` of Eq. (7) (the usual bracket written the other way,
  ``J_n qJ'' + b_Jn qJ' + tau_s - u``, is ``-tau_mtc``, whose estimate would be subtracted).
  Pseudo-velocity form, no differentiation::

      z' = -g z + g (u - tau_s + (g J_n - b_Jn) qJ'),   tau_hat = z - g J_n qJ'.

  ``g`` is the joint's observer bandwidth (explicit poles: the smallest ``|pole|``). The DOb is
  fed the *applied* (saturated) torque, so saturation does not wind it up. The link equation
  is not observed, so a link-side (mismatched) disturbance is not rejected: a constant one
  leaves the static error ``tau_mmtc / Kp`` on the link angle.

Discretisation at the sample time ``T``: the PID integrator by backward Euler (above); the DOb's
filter exactly, as the proposed controller's DOb (``discretisation.foh_discretise``: measured state
linear between samples, applied torque held), so that the comparison isolates the structure of
the observer, not the quality of its discretisation. Non-finite input: as ``ProposedController``,
a joint whose measurement or reference is not finite keeps its state, holds its last output and
is flagged ``FLAG_NONFINITE``; a clipped output is flagged ``FLAG_SATURATED``.

Tuning ("comparable closed-loop bandwidth"), per joint, on the nominal continuous model: see
``seadesign.sim.baselines.tuning`` (``BaselineTuning`` and ``tune``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED
from seadesign.design.discretisation import foh_discretise
from seadesign.design.pipeline import JointDesign
from seadesign.sim.baselines.family import Kind
from seadesign.sim.baselines.tuning import (
    Array,
    BaselineTuning,
    dob_rows,
    output_rows,
    tune,
)
from seadesign.spec.modes import DOB_PD, PID

# ---------------------------------------------------------------------------------------------
# Discrete controllers
# ---------------------------------------------------------------------------------------------


class _Baseline:
    """What both baselines share: per-joint rows, limits, flags and the non-finite guard."""

    name: str
    kind: Kind

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        if not designs:
            raise ValueError("no joints")
        if not sample_time > 0.0:
            raise ValueError(f"sample time must be positive, got {sample_time}")
        self.designs = tuple(designs)
        self.n_joints = n = len(designs)
        self.sample_time = float(sample_time)
        if tunings is None:
            tunings = [tune(jd, self.kind, sample_time) for jd in designs]
        if len(tunings) != n or any(t.controller != self.kind for t in tunings):
            raise ValueError(f"need one {self.kind} tuning per joint")
        self.tunings = tuple(tunings)
        rows = [output_rows(jd) for jd in designs]
        self._c = np.array([r[0] for r in rows])  # (n, 4)
        self._cd = np.array([r[1] for r in rows])
        self._kp = np.array([t.kp for t in tunings])
        self._ki = np.array([t.ki for t in tunings])
        self._kd = np.array([t.kd for t in tunings])
        self._umax = np.array([jd.spec.torque_limit for jd in designs])
        self._stiffness = np.array([jd.model.parameters.stiffness for jd in designs])
        self._u = np.zeros(n)
        self.flags = np.zeros(n, dtype=np.int32)

    def _split(self, y: Array, r: Array) -> tuple[Array, Array]:
        return y.reshape(self.n_joints, 4), r.reshape(self.n_joints, 5)

    def _pd(self, X: Array, R: Array) -> tuple[Array, Array]:
        """(e, r1 - y') per joint."""
        return R[:, 0] - np.sum(self._c * X, axis=1), R[:, 1] - np.sum(self._cd * X, axis=1)

    def _saturate(self, raw: Array) -> Array:
        u: Array = np.clip(raw, -self._umax, self._umax)
        self.flags = np.where(u != raw, FLAG_SATURATED, 0).astype(np.int32)
        return u

    def step(self, y: Array, r: Array) -> Array:
        """One sample; returns the saturated torques and sets ``flags`` per joint."""
        X, R = self._split(np.asarray(y, dtype=np.float64), np.asarray(r, dtype=np.float64))
        bad = np.asarray(~(np.isfinite(X).all(axis=1) & np.isfinite(R).all(axis=1)), dtype=bool)
        if not bad.any():
            self._u = self._advance(X, R)
            return self._u.copy()
        state = self._state()
        held = self._u.copy()
        X = np.where(bad[:, None], self._last_x(), X)
        R = np.where(bad[:, None], 0.0, R)
        u = self._advance(X, R)
        self._restore(state, bad)
        self._u = np.where(bad, held, u)
        self.flags = np.where(bad, FLAG_NONFINITE, self.flags).astype(np.int32)
        return self._u.copy()

    # Per-controller parts.
    def _advance(self, X: Array, R: Array) -> Array:
        raise NotImplementedError

    def _state(self) -> tuple[Array, ...]:
        raise NotImplementedError

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        raise NotImplementedError

    def _last_x(self) -> Array:
        raise NotImplementedError


class PidController(_Baseline):
    """Conventional PID per joint on the link angle or the spring torque (module docstring).

    ``tunings``: one ``BaselineTuning`` per joint (computed by ``tune`` unless given).
    """

    name = PID
    kind: Kind = "pid"

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        super().__init__(designs, sample_time, tunings)
        n = self.n_joints
        self._integral = np.zeros(n)  # int(e) dt per joint
        self._x = np.zeros((n, 4))

    def reset(self, y: Array) -> None:
        X = np.asarray(y, dtype=np.float64).reshape(self.n_joints, 4)
        tau_s = self._stiffness * (X[:, 0] - X[:, 2])
        self._integral = np.divide(tau_s, self._ki, out=np.zeros(self.n_joints), where=self._ki > 0)
        self._x = X.copy()
        self._u = np.zeros(self.n_joints)
        self.flags[:] = 0

    def _advance(self, X: Array, R: Array) -> Array:
        e, de = self._pd(X, R)
        integral = self._integral + self.sample_time * e
        raw = self._kp * e + self._ki * integral + self._kd * de
        windup = (np.abs(raw) > self._umax) & (np.sign(e) == np.sign(raw))
        integral = np.where(windup, self._integral, integral)
        raw = self._kp * e + self._ki * integral + self._kd * de
        self._integral, self._x = integral, X
        return self._saturate(raw)

    def _state(self) -> tuple[Array, ...]:
        return (self._integral.copy(), self._x.copy())

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        self._integral = np.where(bad, state[0], self._integral)
        self._x = np.where(bad[:, None], state[1], self._x)

    def _last_x(self) -> Array:
        return self._x

    def estimates(self) -> None:
        """A PID estimates no disturbance."""
        return None


class DobPdController(_Baseline):
    """Conventional DOb-based controller: matched-only first-order DOb plus PD (module doc).

    ``estimates()`` reports the DOb's ``tau_hat`` as the matched torque of each joint and zeros
    for the other five entries (its derivatives and the mismatched channel are neither
    estimated nor compensated).
    """

    name = DOB_PD
    kind: Kind = "dob-pd"

    def __init__(
        self,
        designs: Sequence[JointDesign],
        sample_time: float,
        tunings: Sequence[BaselineTuning] | None = None,
    ) -> None:
        super().__init__(designs, sample_time, tunings)
        n, T = self.n_joints, self.sample_time
        phi, g0, g1, gu = [], [], [], []
        lx = []
        for jd, t in zip(self.designs, self.tunings, strict=True):
            Bzx, Lx, Bzu = dob_rows(jd, t.observer_bandwidth)
            Az = np.array([[-t.observer_bandwidth]])
            Phi, G0, G1, Gu = foh_discretise(Az, Bzx[None, :], T, np.array([[Bzu]]))
            phi.append(Phi[0, 0])
            g0.append(G0[0])
            g1.append(G1[0])
            gu.append(Gu[0, 0])
            lx.append(Lx)
        self._phi, self._gu = np.array(phi), np.array(gu)
        self._g0, self._g1, self._lx = np.array(g0), np.array(g1), np.array(lx)
        self._z = np.zeros(n)
        self._x = np.zeros((n, 4))
        self._tau_hat = np.zeros(n)
        self._first = True

    def reset(self, y: Array) -> None:
        X = np.asarray(y, dtype=np.float64).reshape(self.n_joints, 4)
        self._tau_hat = np.zeros(self.n_joints)
        self._z = np.sum(self._lx * X, axis=1)
        self._x = X.copy()
        self._u = np.zeros(self.n_joints)
        self._first = True
        self.flags[:] = 0

    def _advance(self, X: Array, R: Array) -> Array:
        if self._first:  # no previous interval to integrate over
            self._first = False
        else:
            self._z = (
                self._phi * self._z
                + np.sum(self._g0 * self._x, axis=1)
                + np.sum(self._g1 * X, axis=1)
                + self._gu * self._u
            )
        self._tau_hat = self._z - np.sum(self._lx * X, axis=1)
        self._x = X
        e, de = self._pd(X, R)
        return self._saturate(self._kp * e + self._kd * de + self._tau_hat)

    def _state(self) -> tuple[Array, ...]:
        return (self._z.copy(), self._x.copy(), self._tau_hat.copy())

    def _restore(self, state: tuple[Array, ...], bad: NDArray[np.bool_]) -> None:
        self._z = np.where(bad, state[0], self._z)
        self._x = np.where(bad[:, None], state[1], self._x)
        self._tau_hat = np.where(bad, state[2], self._tau_hat)

    def _last_x(self) -> Array:
        return self._x

    def estimates(self) -> Array:
        """``[tau_hat, 0, 0, 0, 0, 0]`` per joint (N m); see the class docstring."""
        out = np.zeros((self.n_joints, 6))
        out[:, 0] = self._tau_hat
        return out.reshape(-1)
