"""The arm-level position law as a running controller: ``CollocatedController`` steps the
compiled ``law.collocated_law`` (one state vector, the C's arithmetic) and linearises it exactly
where the arm is, for the coupled check."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gains import collocated_gains
from seadesign.design.arm.law import collocated_law
from seadesign.design.arm.reference_delay import Ring, rest_reference
from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED
from seadesign.spec.modes import ARM_COLLOCATED
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]


class CollocatedController:
    """The law of ``law``'s module docstring as a ``results.Controller``, stepping the (compiled)
    ``collocated_law``. Its whole state is one vector (``state``), so that the coupled check can
    linearise it exactly where the arm is (``linear_map``)."""

    name = ARM_COLLOCATED

    def __init__(self, spec: Spec) -> None:
        from seadesign.plants.compiled import compiled

        n = self.n_joints = len(spec.joints)
        self.sample_time = spec.sample_time
        self.gains = collocated_gains(spec)
        law = collocated_law(spec, self.gains)
        self._law, self.slices, self._reset = law.step, law.slices, law.reset
        self._step_fn = compiled(self._law)
        ns = self._law.size1_in(0)
        self.state = np.zeros(ns)
        self._lag = (self.slices["u"].stop - self.slices["u"].start) // n - 1
        #: Samples of preview (``implementation.preview``): ``step``'s ``r`` is then the jet at
        #: ``t + preview``, and the jets of ``t`` come from the delay line (``reference_delay``).
        self.preview = spec.preview
        self.limits = np.array([j.torque_limit for j in spec.joints])
        self._slot = law.slot
        width = self._law.size1_out(4)
        self._ring = Ring(self.preview, width) if self.preview else None
        self._ahead = np.zeros(width)
        nr = self._law.size1_in(2)
        self._s_in, self._y_in, self._r_in = np.zeros(ns), np.zeros(4 * n), np.zeros(nr)
        self._first_in = np.zeros(1)
        self._u, self._s_out = np.zeros(n), np.zeros(ns)
        self._raw, self._shown = np.zeros(n), np.zeros(5 * n)
        # Raw pointers into the arrays above, which live as long as self (as ``Arm`` does).
        buffer: Any
        buffer, self._eval = self._step_fn.buffer()
        for i, a in enumerate((self._s_in, self._y_in, self._r_in, self._first_in)):
            buffer.set_arg(i, a.data)
        for i, a in enumerate((self._u, self._s_out, self._raw, self._shown, self._ahead)):
            buffer.set_res(i, a.data)
        self._buffer = buffer
        self.flags = np.zeros(n, dtype=np.int32)
        self._first = True
        self._jacobians: ca.Function | None = None

    def __reduce__(self) -> tuple[Any, ...]:
        raise TypeError("CollocatedController holds CasADi buffers; build one per process")

    # -- Controller protocol -------------------------------------------------------------------

    def reset(self, y: Array) -> None:
        y = np.asarray(y, dtype=np.float64)
        self.state = np.asarray(self._reset(y), dtype=np.float64).ravel()
        if self._ring is not None and self._slot is not None:  # at rest where the links are
            self._ring.fill(self._slot(rest_reference(y[2::4])))
        self._first = True
        self.flags = np.zeros(self.n_joints, dtype=np.int32)

    def step(self, y: Array, r: Array) -> Array:
        n = self.n_joints
        self._y_in[:] = y
        self._r_in[: 5 * n] = r
        if self._ring is not None:
            self._r_in[5 * n :] = self._ring.oldest()
        if not (np.isfinite(self._y_in).all() and np.isfinite(self._r_in).all()):
            self.flags = np.full(n, FLAG_NONFINITE, dtype=np.int32)
            return np.asarray(self.state[self.slices["u"]][:n].copy())
        self._s_in[:] = self.state
        self._first_in[0] = 1.0 if self._first else 0.0
        self._eval()
        self.state = self._s_out.copy()
        if self._ring is not None:
            self._ring.push(self._ahead.copy())
        self._first = False
        # Saturated where clipped, or at the limit by choice (the preview's bang).
        at_limit = np.abs(self._u) >= self.limits
        self.flags = ((self._u != self._raw) | at_limit).astype(np.int32) * FLAG_SATURATED
        return self._u.copy()

    def preload(self, r: Array) -> None:
        """With a preview, the next of the reference's first ``preview`` jets after a reset
        (``reference_delay``): what the law will follow until the jets it is given arrive."""
        if self._ring is not None and self._slot is not None:
            self._ring.load(self._slot(np.asarray(r, dtype=np.float64)))

    def estimates(self) -> None:
        """The law uses the matched channel only; ``internals`` shows it."""
        return None

    def internals(self) -> dict[str, Array]:
        """The motor set point ``th_d`` (rad), the springs' torque it asks for ``tau_L`` (N m),
        the matched estimate (N m), the link integral (N m), the tip-payload estimate (kg)."""
        n, v = self.n_joints, self._shown
        names = ("motor_setpoint", "spring_torque_reference", "matched_estimate")
        out = {name: v[i * n : (i + 1) * n].copy() for i, name in enumerate(names)}
        out["link_integral"] = v[3 * n : 4 * n].copy()
        out["payload_estimate"] = v[4 * n : 5 * n].copy()
        return out

    # -- linearisation -------------------------------------------------------------------------

    def linear_map(self, s0: Array, y0: Array, r0: Array) -> tuple[Array, Array, Array, Array]:
        """``(A, B, C, D)`` of ``s_{k+1} = A s_k + B y_k``, ``u_k = C s_k + D y_k`` about
        ``(s0, y0, r0)`` (away from the clip): the law's exact Jacobians (CasADi), for
        ``arm_loop.LinearController``. ``r0``: the jet (5 per joint); with a preview the delay
        line holds the same jet (a reference at rest)."""
        if self._jacobians is None:
            s, y, r = (ca.SX.sym(name, self._law.size1_in(i)) for i, name in enumerate("syr"))
            _, s_next, raw, _, _ = self._law(s, y, r, 0.0)
            self._jacobians = ca.Function(
                "collocated_jacobians",
                [s, y, r],
                [ca.jacobian(e, v) for e in (s_next, raw) for v in (s, y)],
            )
        if self._slot is not None:
            r0 = rest_reference(r0[0::5], self._slot)
        A, B, C, D = (np.array(M, dtype=np.float64) for M in self._jacobians(s0, y0, r0))
        return A, B, C, D
