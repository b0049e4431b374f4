"""Stability of the controllers on the coupled arm, linearised at a posture.

The check that gates is ``sampled_scan``: the loop that runs (``loop``: sampling, the
actuation delay over ``[0, max_delay]``, the velocity estimators, gravity's stiffness, the
payloads) at every posture a scenario visits, for any controller given as its linear map. The
continuous ``coupled_check`` here is the paper's law alone and serves the diagnosis (the link
inertia a joint tolerates, ``link_inertia_tolerance``); ``CouplingCheck`` is what both report.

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

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.postures import Posture
from seadesign.design.law import continuous_controller
from seadesign.design.pipeline import Design
from seadesign.plants import Arm
from seadesign.plants.parameters import Actuator
from seadesign.spec.spec import Mode

Array = NDArray[np.float64]

#: An eigenvalue with Re above this (1/s) counts as unstable (0 computes as ~1e-10 here).
UNSTABLE_TOL = 1e-6
#: An eigenvalue this small relative to the spectrum's largest is a zero mode (exact zeros
#: compute at ~1e-13 relative; the slowest real modes here are ~1e-3 relative).
ZERO_RTOL = 1e-9


@dataclass(frozen=True)
class CouplingCheck:
    posture: tuple[float, ...]
    eigenvalues: tuple[complex, ...]  # the rightmost few, beyond the marginal and zero modes
    stable: bool
    zero_modes: int = 0  # further eigenvalues at 0 (force joints: directions the free arm's
    # linearisation leaves undetermined without the contact), marginal, not counted
    damping: float = math.nan  # the smallest damping ratio of the loop's modes (sampled check)
    delay: float = 0.0  # the actuation delay of this loop (s; sampled check)

    @property
    def worst(self) -> complex:
        return self.eigenvalues[0] if self.eigenvalues else 0j


def coupled_check(d: Design, arm: Arm, q0: Array, payload: Array | None = None) -> CouplingCheck:
    """The decentralised controllers closed around ``M(q0)`` (``payload`` masses attached)."""
    n = len(d.joints)
    p = arm.params
    M = arm.mass_matrix(q0, payload if arm.n_payloads else None)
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
    scale = max((abs(z) for z in eig), default=1.0)
    zero = [z for z in ranked if abs(z) <= ZERO_RTOL * scale]
    rest = [z for z in ranked if abs(z) > ZERO_RTOL * scale]
    return CouplingCheck(
        posture=tuple(float(x) for x in q0),
        eigenvalues=tuple(complex(z) for z in rest[:4]),
        stable=bool(rest[0].real < UNSTABLE_TOL) if rest else True,
        zero_modes=len(zero),
    )


#: Search range of ``link_inertia_tolerance`` (ratio actual/nominal): an edge reported at a
#: bound means none was found inside it.
TOLERANCE_RANGE = (1e-3, 1e3)
#: Grid steps per decade walking outward from ratio 1 (a stable island narrower than one step,
#: 4.7 %, can be missed), then bisections between the last stable and first unstable point.
TOLERANCE_STEPS_PER_DECADE = 50
TOLERANCE_BISECTIONS = 20


@dataclass(frozen=True)
class CouplingScan:
    """``coupled_check`` over a scenario's postures, and the spread of the link inertia the
    joints meet there relative to their nominal ``m_n``."""

    check: CouplingCheck  # the rightmost one over the postures
    time: float  # when the scenario reaches that posture
    ratio_range: tuple[float, float]  # min / max eigenvalue of diag(m_n)^-1 M(q) over postures
    tolerance: tuple[float, float]  # intersection of the joints' link_inertia_tolerance

    n_postures: int

    @property
    def stable(self) -> bool:
        return self.check.stable

    def summary(self) -> str:
        z = self.check.worst
        (a, b), (lo, hi) = self.ratio_range, self.tolerance
        alone = (
            "a joint is unstable alone at its nominal link inertia"
            if math.isnan(lo) or math.isnan(hi)
            else f"the joints alone tolerate {_edge_text(lo)}-{_edge_text(hi)}"
        )
        zeros = f", {self.check.zero_modes} more at 0" if self.check.zero_modes else ""
        return (
            f"rightmost eigenvalue {z.real:.4g}{z.imag:+.4g}j 1/s{zeros} at t = {self.time:.3g} s "
            f"({self.n_postures} sampled postures); eig(m_n^-1 M) spans {a:.3g}-{b:.3g}, {alone}"
        )


def inertia_ratios(d: Design, M: Array) -> Array:
    """Eigenvalues of ``diag(m_n)^-1 M`` (real and positive: similar to the symmetric
    ``D^-1/2 M D^-1/2``), ascending: how much heavier than nominal the arm is along its
    principal directions."""
    mn = np.array([jd.spec.nominal.link_inertia for jd in d.joints])
    s = 1.0 / np.sqrt(mn)
    return np.asarray(np.linalg.eigvalsh(s[:, None] * M * s[None, :]), dtype=np.float64)


def fixed_inertia_arm(d: Design, M: Array) -> Arm:
    """An arm of the design's nominal actuators whose link inertia matrix is ``M`` at every
    posture (what ``coupled_check`` needs of an arm): for single-joint and decoupled studies."""
    acts = [
        Actuator(n.motor_inertia, n.motor_damping, n.stiffness, n.link_damping)
        for n in (jd.spec.nominal for jd in d.joints)
    ]
    M = np.asarray(M, dtype=np.float64)
    arm = SimpleNamespace(
        params=SimpleNamespace(actuators=acts), n_payloads=0, mass_matrix=lambda q, w=None: M
    )
    return arm  # type: ignore[return-value]


def single_joint_stable(d: Design, index: int, ratio: float) -> bool:
    """Joint ``index``'s continuous loop alone, its link ``ratio`` times its nominal inertia."""
    single = Design(d.spec, (d.joints[index],))
    m = d.joints[index].spec.nominal.link_inertia
    return coupled_check(
        single, fixed_inertia_arm(single, np.array([[ratio * m]])), np.zeros(1)
    ).stable


def link_inertia_tolerance(d: Design, index: int) -> tuple[float, float]:
    """The interval of actual/nominal link inertia containing 1 over which joint ``index``'s
    continuous loop alone (its nominal motor and spring) stays stable.

    Walks outward from 1 on a log grid to the first unstable ratio on each side and bisects
    that step; stability can return further out (the planar3 wrist is stable again below
    0.005), which does not count. An edge equal to a bound of ``TOLERANCE_RANGE`` means no edge
    inside it; NaN means the joint is unstable at its own nominal inertia.

    When the joints of an arm share the same spring-link frequency, design region and observer,
    the coupled loop splits along the eigenvectors of ``diag(m_n)^-1 M`` and is stable exactly
    when every eigenvalue (``inertia_ratios``) lies in this interval; otherwise the comparison
    is an indicator, and ``coupled_check`` is the test.
    """

    def stable(log_ratio: float) -> bool:
        return single_joint_stable(d, index, math.exp(log_ratio))

    if not stable(0.0):
        return (math.nan, math.nan)
    step = math.log(10.0) / TOLERANCE_STEPS_PER_DECADE

    def edge(limit: float) -> float:
        end = math.log(limit)
        sign = 1.0 if end > 0 else -1.0
        a = 0.0  # stable
        while True:
            b = sign * min(abs(a) + step, abs(end))
            if not stable(b):
                break
            if b == end:
                return limit
            a = b
        for _ in range(TOLERANCE_BISECTIONS):  # stable at a, unstable at b
            m = 0.5 * (a + b)
            a, b = (m, b) if stable(m) else (a, m)
        return math.exp(a)

    return edge(TOLERANCE_RANGE[0]), edge(TOLERANCE_RANGE[1])


def _edge_text(x: float) -> str:
    lo, hi = TOLERANCE_RANGE
    return f"<={lo:g}" if x <= lo else (f">={hi:g}" if x >= hi else f"{x:.3g}")


def scan(d: Design, arm: Arm, postures: list[Posture]) -> CouplingScan:
    """``coupled_check`` at every posture; the rightmost result, and the inertia spread."""
    worst: CouplingCheck | None = None
    worst_t, lo, hi = 0.0, np.inf, 0.0
    for p in postures:
        chk = coupled_check(d, arm, p.q, p.payload)
        if worst is None or chk.worst.real > worst.worst.real:
            worst, worst_t = chk, p.time
        r = inertia_ratios(d, arm.mass_matrix(p.q, p.payload if arm.n_payloads else None))
        lo, hi = min(lo, float(r[0])), max(hi, float(r[-1]))
    assert worst is not None, "no postures"
    tol = [link_inertia_tolerance(d, i) for i in range(len(d.joints))]
    unstable_alone = any(math.isnan(t[0]) for t in tol)
    return CouplingScan(
        check=worst,
        time=worst_t,
        n_postures=len(postures),
        ratio_range=(lo, hi),
        tolerance=(math.nan, math.nan)
        if unstable_alone
        else (max(t[0] for t in tol), min(t[1] for t in tol)),
    )
