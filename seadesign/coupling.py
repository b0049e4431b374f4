"""Stability of the decentralised controllers on the coupled arm, linearised at a posture.

Each joint's controller is designed for the nominal single-joint model of Eq. (7); on an arm
the links are coupled through the inertia matrix M(q) (relative joint angles make the distal
rows of M as large as its diagonal). Linearising the arm at rest at ``q0`` (gravity's
stiffness left out, velocities zero), the links obey ``M(q0) qm'' = k (qJ - qm) - b_m qm'``,
and closing every joint's continuous controller around it gives a linear system whose
eigenvalues say whether the decentralised design is stable on this arm at all. Reference
states of force joints (the generator's anchor and, without a regulariser spring, its link
angle) are marginal by construction and are not counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design import Design
from seadesign.law import continuous_controller
from seadesign.plants import Arm
from seadesign.spec import Mode

Array = NDArray[np.float64]

#: An eigenvalue with Re above this (1/s) counts as unstable (0 computes as ~1e-10 here).
UNSTABLE_TOL = 1e-6


@dataclass(frozen=True)
class CouplingCheck:
    posture: tuple[float, ...]
    eigenvalues: tuple[complex, ...]  # the rightmost few, beyond the marginal reference modes
    stable: bool

    @property
    def worst(self) -> complex:
        return self.eigenvalues[0]


def coupled_check(d: Design, arm: Arm, q0: Array) -> CouplingCheck:
    n = len(d.joints)
    p = arm.params
    M = arm.mass_matrix(q0)
    J = np.array([a.motor_inertia for a in p.actuators])
    bJ = np.array([a.motor_damping for a in p.actuators])
    k = np.array([a.stiffness for a in p.actuators])
    bm = np.array([a.link_damping for a in p.actuators])
    Mi = np.linalg.inv(M)
    Z, Id = np.zeros((n, n)), np.eye(n)
    # Plant state [qJ, qJ', qm, qm'] (each block n joints), input u (n).
    A = np.block(
        [
            [Z, Id, Z, Z],
            [np.diag(-k / J), np.diag(-bJ / J), np.diag(k / J), Z],
            [Z, Z, Z, Id],
            [Mi @ np.diag(k), Z, -Mi @ np.diag(k), -Mi @ np.diag(bm)],
        ]
    )
    B = np.vstack([Z, np.diag(1.0 / J), Z, Z])
    ctrls = [
        continuous_controller(
            jd.law,
            jd.observer_matrices.Az,
            jd.observer_matrices.Bzx,
            jd.observer_matrices.Bzu,
            jd.observer_matrices.Lx,
        )
        for jd in d.joints
    ]
    nc = sum(c.Ac.shape[0] for c in ctrls)
    Ac, Bc = np.zeros((nc, nc)), np.zeros((nc, 4 * n))
    Cc, Dc = np.zeros((n, nc)), np.zeros((n, 4 * n))
    o = 0
    for i, c in enumerate(ctrls):
        sel = np.zeros((4, 4 * n))
        for t in range(4):
            sel[t, t * n + i] = 1.0  # joint i's [qJ, qJ', qm, qm'] from the plant state
        m = c.Ac.shape[0]
        Ac[o : o + m, o : o + m] = c.Ac
        Bc[o : o + m] = c.Bc @ sel
        Cc[i, o : o + m] = c.Cq[0]
        Dc[i] = c.Dx[0] @ sel
        o += m
    Acl = np.block([[A + B @ Dc, B @ Cc], [Bc, Ac]])
    eig = np.linalg.eigvals(Acl)
    marginal = sum(
        (0 if jd.spec.mode is Mode.POSITION else (1 if jd.spec.force_regulariser[0] > 0 else 2))
        for jd in d.joints
    )
    ranked = sorted(eig, key=lambda z: -z.real)[marginal:]
    return CouplingCheck(
        posture=tuple(float(x) for x in q0),
        eigenvalues=tuple(complex(z) for z in ranked[:4]),
        stable=bool(ranked[0].real < UNSTABLE_TOL) if ranked else True,
    )
