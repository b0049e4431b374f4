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
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from seadesign.design.discretisation import foh_discretise
from seadesign.design.law import N_DHAT, N_REF
from seadesign.spec.modes import PAPER_LAW
from seadesign.spec.spec import Mode

if TYPE_CHECKING:  # types only: the model imports CasADi, which the discrete law never needs
    from seadesign.design.law import ControlLaw
    from seadesign.design.model import JointModel
    from seadesign.design.observer import StackedObserver

Array = NDArray[np.float64]

#: Bit flags returned by ``step`` (per joint) and mirrored by the generated C code.
FLAG_SATURATED = 1
FLAG_NONFINITE = 2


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


def discretise_parts(
    name: str,
    mode: Mode,
    m: JointModel,
    om: StackedObserver,
    law: ControlLaw,
    sample_time: float,
    torque_limit: float,
) -> DiscreteJoint:
    """``discretise`` from the parts of a design (what a design worker has before analysis)."""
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
        name=name,
        mode=mode,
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


@dataclass(frozen=True)
class StepMap:
    """One step of ``ProposedController`` after its first, as plain arithmetic (for an
    equivalent implementation elsewhere, such as a compiled one with an outer loop around it).
    With ``q = [S, y, r]`` (state, measurement, reference):

        [z', g', u_raw] = M q,     u = min(max(u_raw, -torque_limit), torque_limit),
        S' = [z', g', y, u, r],    dhat = scale (z' - Lx y)            (``estimates``),

    ``integrated`` the number of rows of ``[z', g']`` and ``observers`` that of ``z'``; a
    joint is flagged FLAG_SATURATED where ``u != u_raw``."""

    M: Array
    integrated: int
    observers: int
    torque_limit: Array
    Lx: Array
    scale: Array


class ProposedController:
    """All joints' discrete controllers, stepped together.

    The per-joint stages of ``DiscreteJoint`` (observer, generator, law) are linear in the
    previous state and the new sample, so they are composed once, at construction, into one
    matrix: with ``S = [z, g, x_prev, u_prev, r_prev]`` (all joints) and ``q = [S, y, r]``,
    ``[z', g', u_raw] = M q`` - one product per sample. Joints do not interact (M is the
    composition of block-diagonal maps).
    """

    name = PAPER_LAW

    def __init__(self, joints: list[DiscreteJoint]) -> None:
        self.joints = tuple(joints)
        self.n_joints = n = len(joints)
        self.sample_time = joints[0].sample_time
        if any(j.sample_time != self.sample_time for j in joints):
            raise ValueError("all joints must share one sample time")
        blk = _block
        Phi, G0, G1 = (
            blk([j.Phi for j in joints]),
            blk([j.G0 for j in joints]),
            blk([j.G1 for j in joints]),
        )
        Gu, Lx = blk([j.Gu[:, None] for j in joints]), blk([j.Lx for j in joints])
        Phi_g, Gg0, Gg1 = (
            blk([j.Phi_g for j in joints]),
            blk([j.Gg0 for j in joints]),
            blk([j.Gg1 for j in joints]),
        )
        Fx, Fr = blk([j.Fx[None, :] for j in joints]), blk([j.Fr[None, :] for j in joints])
        Fg, Fd = blk([j.Fg[None, :] for j in joints]), blk([j.Fd[None, :] for j in joints])
        nz, ng, nx, nu, nr = 6 * n, Phi_g.shape[0], 4 * n, n, 5 * n
        self._sizes = (nz, ng, nx, nu, nr)
        sl = np.cumsum([0, nz, ng, nx, nu, nr, nx, nr])
        Nq = int(sl[-1])
        self._ns = int(sl[5])

        def E(k: int) -> Array:  # selector of block k of q
            m = np.zeros((sl[k + 1] - sl[k], Nq))
            m[:, sl[k] : sl[k + 1]] = np.eye(sl[k + 1] - sl[k])
            return m

        Ez, Eg, Exp, Eup, Erp, Ey, Er = (E(k) for k in range(7))
        # Per joint generator input v_j = [r_j (5), dhat_j (6)]: selectors from r and dhat.
        Sr = blk([np.vstack([np.eye(5), np.zeros((6, 5))]) for _ in joints])
        Sd = blk([np.vstack([np.zeros((5, 6)), np.eye(6)]) for _ in joints])

        def compose(integrate: bool) -> Array:
            Zn = Phi @ Ez + G0 @ Exp + G1 @ Ey + Gu @ Eup if integrate else Ez
            Dn = Zn - Lx @ Ey
            Dp = Ez - Lx @ Exp
            Vn = Sr @ Er + Sd @ Dn
            Vp = Sr @ Erp + Sd @ Dp
            Gn = Phi_g @ Eg + Gg0 @ Vp + Gg1 @ Vn if integrate else Eg
            U = Fx @ Ey + Fr @ Er + Fg @ Gn + Fd @ Dn
            return np.asarray(np.vstack([Zn, Gn, U]), dtype=np.float64)

        self._M = compose(True)
        self._M0 = compose(False)  # first sample: nothing to integrate yet
        self._Lx = Lx
        self._init = np.vstack(
            [
                blk([j.init_d for j in joints]) + Lx,  # z = dhat + Lx x
                blk([j.init_g for j in joints]),
            ]
        )
        self._umax = np.array([j.torque_limit for j in joints])
        self._scale = np.concatenate([j.torque_scale for j in joints])
        # Indices of each joint's entries in S (for the non-finite guard).
        offs = sl[:5]
        gen = np.cumsum([0] + [j.n_generator for j in joints])
        self._joint_state = [
            np.concatenate(
                [
                    offs[0] + np.arange(6 * i, 6 * i + 6),
                    offs[1] + np.arange(gen[i], gen[i + 1]),
                    offs[2] + np.arange(4 * i, 4 * i + 4),
                    offs[3] + np.array([i]),
                    offs[4] + np.arange(5 * i, 5 * i + 5),
                ]
            ).astype(np.intp)
            for i in range(n)
        ]
        self._S = np.zeros(self._ns)
        self._q = np.zeros(Nq)
        self._nzg = nz + ng
        self._umin = -self._umax
        self._first = True
        self.flags = np.zeros(n, dtype=np.int32)
        self._raw = np.zeros(n)  # the law's torque before the clip, last step

    @property
    def state(self) -> Array:
        """A copy of the stored state ``S = [z, g, x_prev, u_prev, r_prev]`` (all joints)."""
        return self._S.copy()

    @state.setter
    def state(self, S: Array) -> None:
        """Continue from ``S`` (a copy is stored), as left by ``StepMap`` arithmetic run
        elsewhere; ``S`` must come from this controller (after its first step)."""
        if np.shape(S) != self._S.shape:
            raise ValueError(f"state needs shape {self._S.shape}, got {np.shape(S)}")
        self._S = np.array(S, dtype=np.float64)

    def step_map(self) -> StepMap:
        """The arithmetic of every step after the first (finite input; copies)."""
        return StepMap(
            M=self._M.copy(),
            integrated=self._nzg,
            observers=self._sizes[0],
            torque_limit=self._umax.copy(),
            Lx=self._Lx.copy(),
            scale=self._scale.copy(),
        )

    def linear_map(self) -> tuple[Array, Array, Array, Array, Array, Array]:
        """The step as a linear system, without saturation: ``(Ac, Bc, Rc, Cc, Dc, Ec)`` with
        ``S_{k+1} = Ac S_k + Bc y_k + Rc r_k`` and ``u_k = Cc S_k + Dc y_k + Ec r_k``, ``S`` the
        stored state ``[z, g, x_prev, u_prev, r_prev]`` (the same matrix the step multiplies, so
        the sampled-loop analysis sees the controller exactly as it runs)."""
        ns, nx, nzg, nu = self._ns, self._sizes[2], self._nzg, self.n_joints
        nr = self._sizes[4]
        M = self._M
        Sq, Yq, Rq = M[:, :ns], M[:, ns : ns + nx], M[:, ns + nx :]
        Ac, Bc, Rc = np.zeros((ns, ns)), np.zeros((ns, nx)), np.zeros((ns, nr))
        Ac[:nzg], Bc[:nzg], Rc[:nzg] = Sq[:nzg], Yq[:nzg], Rq[:nzg]
        Bc[nzg : nzg + nx] = np.eye(nx)  # x_prev <- y
        u_rows = slice(nzg + nx, nzg + nx + nu)  # u_prev <- u
        Ac[u_rows], Bc[u_rows], Rc[u_rows] = Sq[nzg:], Yq[nzg:], Rq[nzg:]
        Rc[nzg + nx + nu :] = np.eye(nr)  # r_prev <- r
        return Ac, Bc, Rc, Sq[nzg:].copy(), Yq[nzg:].copy(), Rq[nzg:].copy()

    def reset(self, y: Array) -> None:
        y = np.asarray(y, dtype=np.float64)
        nu, nr = self._sizes[3], self._sizes[4]
        zg = self._init @ y
        self._S = np.concatenate([zg, y, np.zeros(nu), np.zeros(nr)])
        self._first = True
        self.flags = np.zeros(self.n_joints, dtype=np.int32)

    def step(self, y: Array, r: Array) -> Array:
        """One sample; returns the saturated torques and sets ``flags`` per joint.

        One finiteness check of the assembled input vector (state, measurement, reference)
        guards the step; the state is only committed after it.
        """
        q = self._q
        ns, nx = self._ns, self._sizes[2]
        q[:ns] = self._S
        q[ns : ns + nx] = y
        q[ns + nx :] = r
        if not np.isfinite(q).all():
            return self._step_guarded(
                np.asarray(y, dtype=np.float64), np.asarray(r, dtype=np.float64)
            )
        out = (self._M0 if self._first else self._M) @ q
        return self._commit(out, q)

    def _commit(self, out: Array, q: Array) -> Array:
        self._first = False
        nzg = self._nzg
        raw = out[nzg:]
        self._raw = raw
        u: Array = np.minimum(np.maximum(raw, self._umin), self._umax)
        self.flags = (u != raw).astype(np.int32) * FLAG_SATURATED
        S = self._S
        ns, nx = self._ns, self._sizes[2]
        S[:nzg] = out[:nzg]
        S[nzg : nzg + nx] = q[ns : ns + nx]
        S[nzg + nx : nzg + nx + self.n_joints] = u
        S[nzg + nx + self.n_joints :] = q[ns + nx :]
        return u

    def _advance(self, y: Array, r: Array) -> Array:
        q = np.concatenate([self._S, y, r])
        out = (self._M0 if self._first else self._M) @ q
        return self._commit(out, q)

    def _step_guarded(self, y: Array, r: Array) -> Array:
        """Joints with non-finite input keep their state and hold their last output."""
        n = self.n_joints
        nz, ng, nx, nu, _ = self._sizes
        bad = ~np.array(
            [
                np.isfinite(y[4 * i : 4 * i + 4]).all() and np.isfinite(r[5 * i : 5 * i + 5]).all()
                for i in range(n)
            ]
        )
        old = self._S.copy()
        xp = old[nz + ng : nz + ng + nx]
        up = old[nz + ng + nx : nz + ng + nx + nu].copy()
        u = self._advance(np.where(np.repeat(bad, 4), xp, y), np.where(np.repeat(bad, 5), 0.0, r))
        for i in np.nonzero(bad)[0]:
            self._S[self._joint_state[i]] = old[self._joint_state[i]]
        u = np.where(bad, up, u)
        self.flags = np.where(bad, FLAG_NONFINITE, self.flags).astype(np.int32)
        return u

    def internals(self) -> dict[str, Array]:
        """``commanded_torque``: the law's torque before the clip (N m) at the last step
        (``results.internals``): how far a saturated joint asks beyond its limit."""
        return {"commanded_torque": self._raw.copy()}

    def estimates(self) -> Array:
        """Disturbance estimates in torque units (N m, N m/s, N m/s^2) per joint:
        ``dhat = z - Lx x`` at the last sample, scaled by ``J_n`` and ``m_n``."""
        nz, ng, nx, _, _ = self._sizes
        z = self._S[:nz]
        x = self._S[nz + ng : nz + ng + nx]
        return np.asarray((z - self._Lx @ x) * self._scale, dtype=np.float64)
