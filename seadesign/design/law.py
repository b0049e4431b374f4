"""The static part of the robust motion control law, Eqs. (15)-(16), in physical signals.

Signals (per joint):

* ``x = [qJ, qJ', qm, qm']``: measured state (rad, rad/s);
* ``r``: 5 reference values; position joints ``q_ref`` and its first four derivatives, force
  joints ``tau_ref, tau_ref', tau_ref''`` (N m, N m/s, N m/s^2) and two zeros;
* ``dhat = [d_m, d_m', d_m'', d_mm, d_mm', d_mm'']``: the DOb's estimates of the matched and
  mismatched disturbances of Eq. (7) and their first two derivatives, in acceleration units
  (``tau_mtc / J_n``, ``tau_mmtc / m_n``);
* ``g``: the state of the force-mode reference generator (empty in position mode).

With ``Gamma^(i) = T [0, d_m^(i), 0, d_mm^(i)]`` (``Gamma_1 = 0`` structurally) and the flat
reference ``phi = [xi1_ref, ..., xi1_ref'''']``, Eq. (15) reads

    xi_ref = [phi0, phi1, phi2 + Gamma2, phi3 + Gamma2' + Gamma3]

and Eq. (16) (``nu = u`` since ``beta = e4``)

    u = phi4 + Gamma2'' + Gamma3' + Gamma4 + K (xi_ref - T x) - a_c^T xi_ref.

Position mode: ``phi = (J_n m_n / k_n) [q_ref, ..., q_ref'''']``.

Force mode (chosen derivation, documented in the README): the spring torque is
``tau_s = s2 xi2 + s3 xi3`` (``s = k_n [1, 0, -1, 0] T^-1``, ``s2 = k_n b_mn / (J_n m_n)``,
``s3 = k_n / J_n``). Requiring ``s^T xi_ref = tau_ref`` gives the flat reference online from a
generator ``g = [phi0, phi1, phi_a]`` that integrates

    phi2 = (tau_ref - s2 phi1) / s3 - Gamma2,   phi3 = (tau_ref' - s2 phi2) / s3 - Gamma2',
    phi4 = (tau_ref'' - s2 phi3) / s3 - Gamma2'',   g' = [phi1, phi2],

i.e. the nominal link driven by ``tau_ref`` minus the estimated link-side disturbance. The same K
and the same Lyapunov certificate then serve both modes; only the error system's disturbance
input differs (``error_input_map``). In free space the generator's link angle integrates
``tau_ref`` (as a real link driven by a torque would); in contact the environment enters the
mismatched disturbance and the generator settles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.model import JointModel
from seadesign.spec.spec import Mode

Array = NDArray[np.float64]

#: Brunovsky entries that are structurally zero (Gamma_1, s1, s4) must evaluate below this,
#: relative to the row's largest entry, or the law's structure does not apply.
STRUCTURAL_ZERO_TOL = 1e-12

N_REF = 5
N_DHAT = 6


def gamma_maps(model: JointModel) -> list[Array]:
    """``Gd[i]`` (4x6) with ``Gamma^(i) = Gd[i] @ dhat`` for i = 0, 1, 2."""
    Gacc = model.T[:, [1, 3]]  # tau_dis = [0, d_m, 0, d_mm]
    if abs(Gacc[0]).max() > STRUCTURAL_ZERO_TOL * abs(Gacc).max():
        raise ValueError("Gamma_1 is not structurally zero: the model is not of the form (7)")
    out = []
    for i in range(3):
        G = np.zeros((4, N_DHAT))
        G[:, i] = Gacc[:, 0]
        G[:, 3 + i] = Gacc[:, 1]
        out.append(G)
    return out


def spring_coefficients(model: JointModel) -> tuple[float, float]:
    """``(s2, s3)`` with ``tau_s = s2 xi2 + s3 xi3``."""
    s = model.spring_torque_row()
    # s = k (row 1 - row 3 of T^-1): judge its zeros against the terms that cancel in them.
    scale = model.parameters.stiffness * float(np.abs(model.T_inv[[0, 2]]).max())
    if abs(s[0]) > STRUCTURAL_ZERO_TOL * scale or abs(s[3]) > STRUCTURAL_ZERO_TOL * scale:
        raise ValueError("the spring torque is not a function of xi2, xi3 alone")
    return float(s[1]), float(s[2])


@dataclass(frozen=True)
class ControlLaw:
    """``u = Fx x + Fr r + Fg g + Fd dhat`` and ``g' = Ag g + Bgr r + Bgd dhat``.

    Also ``xi_ref = Xr r + Xg g + Xd dhat`` (the state reference of Eq. 15).
    """

    mode: Mode
    Fx: Array
    Fr: Array
    Fg: Array
    Fd: Array
    Ag: Array
    Bgr: Array
    Bgd: Array
    Xr: Array
    Xg: Array
    Xd: Array

    @property
    def n_generator(self) -> int:
        return int(self.Ag.shape[0])


@dataclass(frozen=True)
class Regulariser:
    """Virtual spring and damper ``Kv (q - q_a) + Bv q'`` on the force generator's link.

    A force-controlled joint whose link is not constrained has no equilibrium (its reference
    integrates the commanded torque), and a redundant arm pressing a point contact has free
    directions. The regulariser (the small nominal environment of the open SEA benchmark) ties
    the generator's link to its angle ``q_a`` at reset. The spring torque then tracks
    ``tau_ref - Kv (q_r - q_a) - Bv q_r'``; with both zero it tracks ``tau_ref`` exactly.
    """

    stiffness: float = 0.0  # N m/rad
    damping: float = 0.0  # N m s/rad


#: Generator state of a force joint: [phi0, phi1, phi_a] (flat reference, its rate, anchor).
N_GENERATOR = 3


def _flat_reference(model: JointModel, mode: Mode, reg: Regulariser) -> tuple[Array, Array, Array]:
    """``phi = Pr r + Pg g + Pd dhat`` (5 rows)."""
    ng = N_GENERATOR if mode is Mode.FORCE else 0
    Pr = np.zeros((N_REF, N_REF))
    Pg = np.zeros((N_REF, ng))
    Pd = np.zeros((N_REF, N_DHAT))
    if mode is Mode.POSITION:
        Pr[:] = model.flat_output_gain * np.eye(N_REF)
        return Pr, Pg, Pd
    s2, s3 = spring_coefficients(model)
    Gd = gamma_maps(model)
    Pg[0, 0] = Pg[1, 1] = 1.0
    mn = model.parameters.link_inertia
    a = s2 / s3 + reg.damping / mn
    kv = reg.stiffness / mn
    # phi_{2+i} = (tau_ref^(i) - s2 phi_{1+i}) / s3 - Gamma2^(i)
    #             - (Kv (phi_i - [i = 0] phi_a) + Bv phi_{1+i}) / m_n
    for i in range(3):
        Pr[2 + i] = -a * Pr[1 + i] - kv * Pr[i]
        Pr[2 + i, i] += 1.0 / s3
        Pg[2 + i] = -a * Pg[1 + i] - kv * Pg[i]
        if i == 0:
            Pg[2, 2] += kv
        Pd[2 + i] = -a * Pd[1 + i] - kv * Pd[i] - Gd[i][1]
    return Pr, Pg, Pd


#: A gain that sums terms of opposite sign to less than this fraction of the terms' magnitude
#: is round-off of an exact cancellation (a force joint's ``Fd`` for the mismatched estimate's
#: rate: 4e-22 from terms of order 1e-6, about 4e-16 of them) and is set to zero. float64 sums
#: of a handful of products are accurate to a few 1e-16 of their magnitude; a gain that is
#: meant to be there is many orders above 1e-12 of its terms. An exact zero prints no term in
#: the exported C (a multiply, an add and a coefficient fewer).
CANCELLATION_RTOL = 1e-12


def _cancelled(total: Array, magnitude: Array) -> Array:
    """``total`` with the entries that are round-off of a cancellation (``CANCELLATION_RTOL``
    of ``magnitude``, the sum of the terms' absolute values) set to exactly zero."""
    return np.where(np.abs(total) <= CANCELLATION_RTOL * magnitude, 0.0, total)


def control_law(
    model: JointModel, K: Array, mode: Mode, reg: Regulariser = Regulariser()
) -> ControlLaw:
    """Assemble Eqs. (15)-(16) for one joint with state-feedback gain K (Brunovsky coordinates)."""
    Pr, Pg, Pd = _flat_reference(model, mode, reg)
    Gd = gamma_maps(model)
    # xi_ref = E phi + (Gamma terms)
    E = np.eye(4, N_REF)
    Gx = np.zeros((4, N_DHAT))
    Gx[2] = Gd[0][1]
    Gx[3] = Gd[1][1] + Gd[0][2]
    Xr, Xg, Xd = E @ Pr, E @ Pg, E @ Pd + Gx
    # u = phi4 + Gamma2'' + Gamma3' + Gamma4 + (K - a_c) xi_ref - K T x
    k_ref = K - model.a_c
    ff = Gd[2][1] + Gd[1][2] + Gd[0][3]
    Fx = -K @ model.T
    Fr = _cancelled(Pr[4] + k_ref @ Xr, np.abs(Pr[4]) + np.abs(k_ref) @ np.abs(Xr))
    Fg = _cancelled(Pg[4] + k_ref @ Xg, np.abs(Pg[4]) + np.abs(k_ref) @ np.abs(Xg))
    Fd = _cancelled(
        Pd[4] + ff + k_ref @ Xd, np.abs(Pd[4]) + np.abs(ff) + np.abs(k_ref) @ np.abs(Xd)
    )
    if mode is Mode.FORCE:  # g' = [phi1, phi2, 0]
        zero = np.zeros((1, N_GENERATOR))
        Ag = np.vstack([Pg[1:3], zero])
        Bgr = np.vstack([Pr[1:3], np.zeros((1, N_REF))])
        Bgd = np.vstack([Pd[1:3], np.zeros((1, N_DHAT))])
    else:
        Ag, Bgr, Bgd = np.zeros((0, 0)), np.zeros((0, N_REF)), np.zeros((0, N_DHAT))
    return ControlLaw(
        mode=mode, Fx=Fx, Fr=Fr, Fg=Fg, Fd=Fd, Ag=Ag, Bgr=Bgr, Bgd=Bgd, Xr=Xr, Xg=Xg, Xd=Xd
    )


def error_input_map(
    model: JointModel, L: Array, mode: Mode, reg: Regulariser = Regulariser()
) -> Array:
    """``M`` (4x4) with ``e' = (Lambda - beta K) e + M G``, ``G = Gamma - Gamma^`` (zeroth order).

    The time derivative of an estimate differs from the DOb's derivative estimate by ``L_j``
    times the zeroth-order error (``d/dt d^ = d^' + L1 (d - d^)``, ``d/dt d^' = d^'' + L2 (d -
    d^)``), which is where the observer gains enter:

    * position: ``w = [0, G2, G3 + L1 G2, G4 + L1 G3 + L2 G2]``;
    * force (the generator uses the derivative estimates too, so L1 G2 cancels in row 3):
      ``w = [0, G2, G3, G4 + L1 G3 + (s2 / s3 + Bv / m_n) L1 G2]`` (Bv of the regulariser).
    """
    L1, L2, _ = L
    M = np.eye(4)
    M[0, 0] = 0.0
    if mode is Mode.POSITION:
        M[2, 1] = L1
        M[3, 1] = L2
        M[3, 2] = L1
    else:
        s2, s3 = spring_coefficients(model)
        M[3, 1] = (s2 / s3 + reg.damping / model.parameters.link_inertia) * L1
        M[3, 2] = L1
    return M


def output_row(model: JointModel, mode: Mode) -> Array:
    """``c`` with the controlled error = ``c^T e`` up to sign: link angle (rad) or spring torque."""
    if mode is Mode.POSITION:
        return np.array([1.0 / model.flat_output_gain, 0.0, 0.0, 0.0])
    return model.spring_torque_row()


@dataclass(frozen=True)
class ContinuousController:
    """The continuous controller of one joint from its measurement to its torque (r = 0):
    ``q' = Ac q + Bc x``, ``u = Cq q + Dx x`` with ``q = [z (6), g]`` (the DOb fed the
    controller's own torque, as implemented)."""

    Ac: Array
    Bc: Array
    Cq: Array
    Dx: Array


def continuous_controller(
    law: ControlLaw, Az: Array, Bzx: Array, Bzu: Array, Lx: Array
) -> ContinuousController:
    ng = law.n_generator
    Cq = np.hstack([law.Fd, law.Fg])[None, :]
    Dx = (law.Fx - law.Fd @ Lx)[None, :]
    Aq = np.block([[Az, np.zeros((6, ng))], [law.Bgd, law.Ag]]) if ng else Az
    Bq = np.vstack([Bzx, -law.Bgd @ Lx]) if ng else Bzx
    Bu = np.concatenate([Bzu, np.zeros(ng)])[:, None]
    return ContinuousController(Ac=Aq + Bu @ Cq, Bc=Bq + Bu @ Dx, Cq=Cq, Dx=Dx)
