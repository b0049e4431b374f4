"""The discrete-time robust motion controller: the one reference implementation of the law.

Per joint, at every sample ``k`` (period ``T``), with the measurement ``x_k``, the reference
``r_k`` and the torque ``u_{k-1}`` actually applied over the last period:

1. DOb (Eq. 11), both channels, integrated exactly over ``[t_{k-1}, t_k]`` with the measured
   state *linear* between samples (first-order hold) and the torque *constant* (zero-order hold,
   which is what the drive applied)::

       z_k = Phi z_{k-1} + G0 x_{k-1} + G1 x_k + Gu u_{k-1}
       dhat_k = z_k - Lx x_k                                                      (10)

   (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, sec. 6.3.2: the FOH
   equivalent). Holding x constant over the period instead (plain ZOH) injects an error of
   order ``L1 x' T`` into the estimate, which is what made the naive discretisation of the notes
   (section 3) useless; with FOH the estimate of a disturbance-free nominal plant stays at the
   level of the plant's curvature between samples.
2. Force joints: the reference generator ``g' = Ag g + Bgr r + Bgd dhat`` (law.py), discretised
   the same way with ``(r, dhat)`` linear between samples.
3. The law of Eqs. (15)-(16): ``u_k = sat(Fx x_k + Fr r_k + Fg g_k + Fd dhat_k)``, ``sat`` the
   torque limit of the joint.

All matrices are computed once at design time (``discretise``); a step is a handful of
matrix-vector products, the arithmetic a microcontroller runs. The joints are independent and
are stepped together with block-diagonal matrices.

Initialisation (``reset``): the observer starts from the *static* estimate - zero matched
disturbance and a mismatched one equal to the spring torque the link is holding (at rest,
``m_n qm'' + b_mn qm' = 0`` so ``tau_mmtc = k_n (qJ - qm)``) - and the force generator from the
flat output of the measured state, so that a controller switched on at rest starts with no jump.

Non-finite input: a joint whose measurement or reference contains NaN or inf keeps its state
(nothing is integrated) and holds its last output; the step reports it in ``flags``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from seadesign.design import JointDesign
from seadesign.law import N_DHAT, N_REF
from seadesign.spec import Mode

Array = NDArray[np.float64]

#: Bit flags returned by ``step`` (per joint) and mirrored by the generated C code.
FLAG_SATURATED = 1
FLAG_NONFINITE = 2


def foh_discretise(A: Array, B: Array, T: float, Bz: Array | None = None) -> tuple[Array, ...]:
    """Exact discretisation of ``z' = A z + B w + Bz v``, w linear between samples, v held.

    Returns ``(Phi, G0, G1, Gv)`` with ``z_k = Phi z_{k-1} + G0 w_{k-1} + G1 w_k + Gv v_{k-1}``,
    from the exponential of the augmented generator ``[[A, B, 0, Bz], [0, 0, I/T, 0], 0, 0]``.
    """
    n, m = A.shape[0], B.shape[1]
    p = 0 if Bz is None else Bz.shape[1]
    size = n + 2 * m + p
    M = np.zeros((size, size))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + m, n + m : n + 2 * m] = np.eye(m)
    if Bz is not None:
        M[:n, n + 2 * m :] = Bz
    E = scipy.linalg.expm(M * T)
    Phi = E[:n, :n]
    Ga = E[:n, n : n + m]
    Gb = E[:n, n + m : n + 2 * m] / T  # integral of the ramp part, per unit of (w1 - w0)
    Gv = E[:n, n + 2 * m :]
    return Phi, Ga - Gb, Gb, Gv


@dataclass(frozen=True)
class DiscreteJoint:
    """The fixed matrices of one joint's discrete controller (what the C code embeds)."""

    name: str
    mode: Mode
    sample_time: float
    torque_limit: float
    Phi: Array  # 6x6
    G0: Array  # 6x4, x_{k-1}
    G1: Array  # 6x4, x_k
    Gu: Array  # 6, u_{k-1}
    Lx: Array  # 6x4
    Phi_g: Array  # ng x ng
    Gg0: Array  # ng x 11, [r; dhat]_{k-1}
    Gg1: Array  # ng x 11, [r; dhat]_k
    Fx: Array
    Fr: Array
    Fg: Array
    Fd: Array
    init_d: Array  # 6x4: dhat at reset = init_d @ x (static estimate)
    init_g: Array  # ng x 4: g at reset = init_g @ x
    torque_scale: Array  # 6: dhat (acceleration units) -> torque units

    @property
    def n_generator(self) -> int:
        return int(self.Phi_g.shape[0])


def discretise(jd: JointDesign, sample_time: float, torque_limit: float) -> DiscreteJoint:
    """The discrete controller of one designed joint at ``sample_time``."""
    om, law, m = jd.observer_matrices, jd.law, jd.model
    Phi, G0, G1, Gu = foh_discretise(om.Az, om.Bzx, sample_time, om.Bzu[:, None])
    ng = law.n_generator
    if ng:
        Bg = np.hstack([law.Bgr, law.Bgd])
        Phi_g, Gg0, Gg1, _ = foh_discretise(law.Ag, Bg, sample_time)
    else:
        Phi_g, Gg0, Gg1 = np.zeros((0, 0)), np.zeros((0, N_REF + N_DHAT)), np.zeros((0, 11))
    p = m.parameters
    init_d = np.zeros((N_DHAT, 4))
    init_d[3] = p.stiffness / p.link_inertia * np.array([1.0, 0.0, -1.0, 0.0])
    init_g = m.T[[0, 1, 0]] if ng else np.zeros((0, 4))  # [phi0, phi1, anchor] from x
    scale = np.array([p.motor_inertia] * 3 + [p.link_inertia] * 3)
    return DiscreteJoint(
        name=jd.spec.name,
        mode=jd.spec.mode,
        sample_time=sample_time,
        torque_limit=torque_limit,
        Phi=Phi,
        G0=G0,
        G1=G1,
        Gu=Gu[:, 0],
        Lx=om.Lx,
        Phi_g=Phi_g,
        Gg0=Gg0,
        Gg1=Gg1,
        Fx=law.Fx,
        Fr=law.Fr,
        Fg=law.Fg,
        Fd=law.Fd,
        init_d=init_d,
        init_g=np.asarray(init_g, dtype=np.float64),
        torque_scale=scale,
    )


def _block(mats: list[Array]) -> Array:
    """Block-diagonal matrix of per-joint blocks (each rows x cols, possibly empty)."""
    out = np.zeros((sum(m.shape[0] for m in mats), sum(m.shape[1] for m in mats)))
    r = c = 0
    for mat in mats:
        out[r : r + mat.shape[0], c : c + mat.shape[1]] = mat
        r += mat.shape[0]
        c += mat.shape[1]
    return out


class ProposedController:
    """All joints' discrete controllers, stepped together (block-diagonal matrices).

    Per joint the arithmetic is exactly that of ``DiscreteJoint``; joints do not interact.
    """

    name = "proposed"

    def __init__(self, joints: list[DiscreteJoint]) -> None:
        self.joints = tuple(joints)
        self.n_joints = n = len(joints)
        self.sample_time = joints[0].sample_time
        if any(j.sample_time != self.sample_time for j in joints):
            raise ValueError("all joints must share one sample time")
        ng = [j.n_generator for j in joints]
        self._ng = sum(ng)
        # Observer: z = Phi z + G0 x_prev + G1 x + Gu u_prev, as one product with [z, xp, x, up].
        self._Mz = np.hstack(
            [
                _block([j.Phi for j in joints]),
                _block([j.G0 for j in joints]),
                _block([j.G1 for j in joints]),
                _block([j.Gu[:, None] for j in joints]),
            ]
        )
        self._Lx = _block([j.Lx for j in joints])
        # Generator inputs per joint: [r (5), dhat (6)], stacked joint by joint.
        self._Mg = np.hstack(
            [
                _block([j.Phi_g for j in joints]),
                _block([j.Gg0 for j in joints]),
                _block([j.Gg1 for j in joints]),
            ]
        )
        self._v_index = np.concatenate(
            [np.r_[5 * i : 5 * i + 5, 5 * n + 6 * i : 5 * n + 6 * i + 6] for i in range(n)]
        ).astype(int)
        self._F = np.hstack(
            [
                _block([j.Fx[None, :] for j in joints]),
                _block([j.Fr[None, :] for j in joints]),
                _block([j.Fg[None, :] for j in joints]),
                _block([j.Fd[None, :] for j in joints]),
            ]
        )
        self._init_d = _block([j.init_d for j in joints])
        self._init_g = _block([j.init_g for j in joints])
        self._umax = np.array([j.torque_limit for j in joints])
        self._scale = np.concatenate([j.torque_scale for j in joints])
        self._z = np.zeros(6 * n)
        self._g = np.zeros(self._ng)
        self._xp = np.zeros(4 * n)
        self._vp = np.zeros(11 * n)
        self._up = np.zeros(n)
        self._dhat = np.zeros(6 * n)
        self._first = True
        self.flags = np.zeros(n, dtype=np.int32)

    def reset(self, y: Array) -> None:
        y = np.asarray(y, dtype=np.float64)
        self._dhat = self._init_d @ y
        self._z = self._dhat + self._Lx @ y
        self._g = self._init_g @ y
        self._xp = y.copy()
        self._up = np.zeros(self.n_joints)
        self._first = True
        self.flags[:] = 0

    def step(self, y: Array, r: Array) -> Array:
        """One sample; returns the saturated torques and sets ``flags`` per joint."""
        y = np.asarray(y, dtype=np.float64)
        r = np.asarray(r, dtype=np.float64)
        if np.isfinite(y).all() and np.isfinite(r).all():
            return self._advance(y, r)
        return self._step_guarded(y, r)

    def _advance(self, y: Array, r: Array) -> Array:
        if self._first:  # no previous interval to integrate over
            z, g = self._z, self._g
            self._first = False
            dhat = z - self._Lx @ y
            v = np.concatenate([r, dhat])[self._v_index]
        else:
            z = self._Mz @ np.concatenate([self._z, self._xp, y, self._up])
            dhat = z - self._Lx @ y
            v = np.concatenate([r, dhat])[self._v_index]
            g = self._Mg @ np.concatenate([self._g, self._vp, v]) if self._ng else self._g
        raw = self._F @ np.concatenate([y, r, g, dhat])
        u: Array = np.clip(raw, -self._umax, self._umax)
        self.flags = np.where(u != raw, FLAG_SATURATED, 0).astype(np.int32)
        self._z, self._g, self._xp, self._up, self._dhat, self._vp = z, g, y, u, dhat, v
        return u

    def _step_guarded(self, y: Array, r: Array) -> Array:
        """Joints with non-finite input keep their state and hold their last output."""
        n = self.n_joints
        bad = ~np.array(
            [
                np.isfinite(y[4 * i : 4 * i + 4]).all() and np.isfinite(r[5 * i : 5 * i + 5]).all()
                for i in range(n)
            ]
        )
        old = (self._z, self._g, self._xp, self._up, self._dhat, self._vp)
        u = self._advance(
            np.where(np.repeat(bad, 4), self._xp, y), np.where(np.repeat(bad, 5), 0.0, r)
        )
        gen = np.repeat(bad, [j.n_generator for j in self.joints])
        for new_name, old_value, mask in (
            ("_z", old[0], np.repeat(bad, 6)),
            ("_g", old[1], gen),
            ("_xp", old[2], np.repeat(bad, 4)),
            ("_dhat", old[4], np.repeat(bad, 6)),
            ("_vp", old[5], np.repeat(bad, 11)),
        ):
            setattr(self, new_name, np.where(mask, old_value, getattr(self, new_name)))
        u = np.where(bad, old[3], u)
        self._up = u
        self.flags = np.where(bad, FLAG_NONFINITE, self.flags).astype(np.int32)
        return u

    def estimates(self) -> Array:
        """Disturbance estimates in torque units (N m, N m/s, N m/s^2) per joint."""
        return np.asarray(self._dhat * self._scale, dtype=np.float64)
