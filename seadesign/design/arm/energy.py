"""The energy certificate of the collocated arm law: one Lyapunov function of the nonlinear arm,
valid at every posture and for every mass in the declared ranges.

The arm with an SEA per joint (link angles ``q``, motor angles ``th``, n-vectors):

    M(q) q'' + C(q, q') q' + g(q) + B_l q' = K (th - q),
    J_t th'' + B_t th' + K (th - q) = u0,

``J_t = J / (1 + Kt)`` and ``B_t = bJ / (1 + Kt)``: the torque feedback ``u = (1 + Kt) u0 - Kt K
(th - q)`` scales the motor's inertia and damping (Albu-Schaeffer, Ott and Hirzinger, IJRR
26(1), 2007). At a constant reference the collocated law (``arm_control``) is ``u0 = tau_L +
Kp (th_d - th) - Kd th'`` with ``tau_L`` the load the springs are to carry (constant while its
slow integral and payload estimate are held). With a lag on the motor error (``Kp`` at DC,
``Kp_fast`` above its corner) the PD is ``Kp_fast`` plus a slow, low-passed part; a stiffness
lag is not passive (``Re Z < 0``), so the certificate takes the lower of the two stiffnesses
and holds the lag's slow part with the integral. With

    V = 1/2 q'^T M(q) q' + 1/2 th'^T J_t th' + U(q, th),
    U = 1/2 (th - q)^T K (th - q) + 1/2 (th - th_d)^T Kp (th - th_d) - th^T tau_L + U_g(q),

``V' = -q'^T B_l q' - th'^T (Kd + B_t) th' <= 0`` (``M' - 2C`` skew; with the DOb cancelling
the motor's damping ``B_t`` drops out and ``Kd`` remains). ``U``'s Hessian is ``[[K + G(q),
-K], [-K, K + Kp]]``, ``G = dg/dq`` (gravity's stiffness); it is positive definite exactly when
its Schur complement is (Tomei, IEEE TAC 36(10), 1991; Ott, Cartesian Impedance Control of
Redundant and Flexible-Joint Robots, Springer 2008, ch. 5):

    K_s + G(q) > 0,    K_s = K Kp (K + Kp)^-1   (the spring and the motor PD in series).

Where that holds on a box of postures ``U`` is strictly convex there: the arm has at most one
equilibrium in the box, and it is asymptotically stable (LaSalle: ``V' = 0`` keeps the arm at
rest, and at rest only the equilibrium is invariant) with every sublevel set of ``V`` inside
the box in its region of attraction - for any posture history, not only frozen postures: ``V``
is a Lyapunov function of the nonlinear arm, a parameter-dependent one through ``M(q)``.

Checked with every step bounded (``gravity_bounds``' module docstring proves each bound), at a
cost polynomial in the number of joints n:

* masses: ``G`` is linear in each point mass (the links' masses within
  ``actual.uncertainty`` ``link_mass``, each payload between 0 and its declared mass; a URDF
  link's own mass is one point mass at its centre of mass: gravity sees no more of a rigid
  body, its rotational inertia gives no ``G``), and the bounds on ``|G|`` and ``|dG/dq|`` grow
  with every mass: the upper end of each range is their worst case, no vertex enumeration;
* the springs: ``K_s`` grows with ``K``; the lowest stiffness of ``actual.uncertainty`` is used;
* first the **global bound**: ``|G_ij(q)| <= A_ij = g t_min(i,j) sum_b m_b d_b(max(i, j))``
  elementwise at every posture (``d_b(j)`` the reach of mass b from joint j's axis along the
  chain, ``point_masses``), so ``K_s + G(q) >= (1 - rho(D A D)) K_s > 0`` everywhere when
  ``rho(D A D) < 1``, ``D = K_s^-1/2``: two n x n eigenproblems;
* where the springs do not dominate that bound, a **branch and bound** over the postures and
  the masses: cells with ``lambda_min(K_s + G(c)) - rho(sum_k h_k B_k + sum_b Delta_b |G_b(c)|)
  > 0`` (``B_k`` the majorant of ``dG/dq_k``) are certified, the others halved, until every
  cell is certified, a centre is a counterexample (``K_s + G`` not positive definite there:
  ``U`` is not convex) or ``ENERGY_MAX_CELLS`` cells were evaluated (undecided: not
  certified, and said so).

First over every posture (``[-pi, pi]`` per joint: ``G`` is 2 pi-periodic); if that is not
certified, over the box the scenarios visit, widened by ``WORKSPACE_MARGIN``. On the 64
``ENERGY_PROBES`` postures of the global bound (and every cell's centre) the least
``lambda_min`` met is reported too: the truth lies between it and the proven lower bound.

What it does not cover, and where that is checked instead: sampling, the actuation delay, the
velocity estimators, the DOb's dynamics, the lag, the link integral, the payload estimate and
the Rayleigh damping injected through the motors (the
sampled loop of ``sampled_scan``, at frozen postures), and tracking (a moving
reference: the scenarios).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm import gravity_bounds as gb
from seadesign.plants import ArmParameters, PayloadSlot

Array = NDArray[np.float64]

#: The scenario box is widened by this (rad) per joint: the arm leaves its reference by its
#: tracking error (the acceptance bound on planar3 is 0.015 rad) and by start-up transients,
#: and a contact task moves it around its initial posture by the ball's compliance (mm).
WORKSPACE_MARGIN = 0.1

#: Postures (seeded, uniform in the box) where the global bound's verdict is compared with
#: ``lambda_min`` itself: not part of the proof, the report's "least met" (an upper bound on
#: the true minimum, so the reader sees how tight the bound is).
ENERGY_PROBES = 64

#: Probes a descent of ``lambda_min`` starts from (``gravity_bounds.descend``).
ENERGY_DESCENTS = 4


@dataclass(frozen=True)
class EnergyCertificate:
    """``holds``: ``K_s + G(q) > 0`` on ``box`` for every mass in the ranges, proven by
    ``method`` ("global bound" or "branch and bound"); ``reason`` says why or why not.
    ``lower_bound`` is the proven least ``lambda_min(K_s + G)`` over the box (N m/rad; holds
    exactly when it is positive), ``margin`` the least met (at ``worst_posture`` and
    ``worst_masses``: the probes' or the cells' centres; not positive: a counterexample)."""

    holds: bool
    method: str
    reason: str
    box: tuple[tuple[float, float], ...]  # per joint (rad)
    everywhere: bool  # box is every posture
    lower_bound: float  # proven min of lambda_min(K_s + G) (N m/rad)
    margin: float  # least lambda_min(K_s + G) met (N m/rad)
    worst_posture: tuple[float, ...]
    worst_masses: tuple[float, ...]  # link masses then payloads (kg)
    series_stiffness: tuple[float, ...]  # K_s per joint (lowest spring)
    gravity_bound: float  # rho(A) >= ||G(q)||_2 at every posture (N m/rad)
    scaled_gravity_bound: float  # rho(K_s^-1/2 A K_s^-1/2): < 1 certifies everywhere
    min_gravity_stiffness: float  # the most negative eigenvalue of G met (N m/rad)
    cells: int  # postures evaluated (probes or branch-and-bound cells)
    eigenproblems: int  # n x n symmetric eigenproblems solved
    open_cells: int  # cells left undecided (branch and bound at its budget)

    @property
    def grid_bound(self) -> float:
        """What ``lambda_min`` may lose from the least met, ``margin - lower_bound``: holds
        exactly when ``margin`` exceeds it (verify's ``energy[arm]`` check reads the pair)."""
        return self.margin - self.lower_bound

    def summary(self) -> str:
        where = "every posture" if self.everywhere else "the scenarios' box"
        verdict = "holds" if self.holds else "FAILS" if self.margin <= 0.0 else "is NOT CERTIFIED"
        q = ", ".join(f"{x:.3g}" for x in self.worst_posture)
        return (
            f"energy certificate {verdict} over {where} ({self.method}: {self.reason}): "
            f"lambda_min(K_s + dg/dq) >= {self.lower_bound:.4g} N m/rad, least met "
            f"{self.margin:.4g} at q = ({q}) ({self.cells} postures, {self.eigenproblems} "
            f"eigenproblems); series stiffness {min(self.series_stiffness):.4g} N m/rad, "
            f"gravity's stiffness down to {self.min_gravity_stiffness:.4g} (bound "
            f"{self.gravity_bound:.4g})"
        )

    def document(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def series_stiffness(k: Array, Kp: Array) -> Array:
    """``K_s = k Kp / (k + Kp)`` per joint."""
    return k * Kp / (k + Kp)


def point_masses(
    params: ArmParameters, link_mass_tolerance: float, payloads: list[tuple[PayloadSlot, float]]
) -> tuple[ArmParameters, Array, Array, Array]:
    """The arm as point masses for ``G``: ``(arm, lo, hi, reach)``, ``arm`` the links without
    mass and one payload slot per link's centre of mass and per payload, ``lo``/``hi`` each
    mass's range, ``reach[b, j]`` the bound ``d_b(j)`` on mass b's distance from joint j's axis
    (``gravity_bounds``' module docstring)."""
    if params.urdf is not None:
        urdf = params.urdf
        ms, _ = urdf.scales()
        slots = [PayloadSlot(i, 0.0, b.com) for i, b in enumerate(urdf.bodies)]
        m = np.array([b.mass * s for b, s in zip(urdf.bodies, ms, strict=True)])
        # Massless bodies (their inertias give no G) carrying the point masses.
        body: dict[str, Any] = {"urdf": dataclasses.replace(urdf, mass_scale=(0.0,) * urdf.n)}
    else:
        links = params.links
        slots = [PayloadSlot(i, lk.com) for i, lk in enumerate(links)]
        m = np.array([lk.mass for lk in links])
        body = {"links": tuple(dataclasses.replace(lk, mass=0.0) for lk in links)}
    slots += [s for s, _ in payloads]
    lo = np.concatenate([m * (1.0 - link_mass_tolerance), np.zeros(len(payloads))])
    hi = np.concatenate([m * (1.0 + link_mass_tolerance), [w for _, w in payloads]])
    reach = np.array([_reach(params, s) for s in slots]).reshape(len(slots), params.n_joints)
    arm = dataclasses.replace(params, payload_slots=tuple(slots), ball=None, **body)
    return arm, lo, hi, reach


def _reach(params: ArmParameters, s: PayloadSlot) -> list[float]:
    """``d_b(j)`` per joint j of a mass in slot ``s``: ``|P_j u_b|`` on its own link, ``|P_j
    s_j| + sum_{j<k<i_b} |s_k| + |u_b|`` before it, 0 beyond it (``P_j`` the projection
    across joint j's axis; a planar chain's axes are across every link and its points)."""
    n = params.n_joints
    if params.urdf is None:
        seg = [np.array([lk.length, 0.0, 0.0]) for lk in params.links]
        axes = [np.array([0.0, 0.0, 1.0])] * n
        u = np.array([s.distance, 0.0, 0.0])
    else:
        seg = [np.array(v) for v in params.urdf.segments]
        axes = [np.array(a) / np.linalg.norm(a) for a in params.urdf.axes]
        u = np.array(s.point(params.urdf.segments[s.link]))

    def across(j: int, v: Array) -> float:
        return float(np.linalg.norm(v - axes[j] * (axes[j] @ v)))

    out = []
    for j in range(n):
        if j > s.link:
            out.append(0.0)
        elif j == s.link:
            out.append(across(j, u))
        else:
            rest = sum(float(np.linalg.norm(seg[k])) for k in range(j + 1, s.link))
            out.append(across(j, seg[j]) + rest + float(np.linalg.norm(u)))
    return out


def energy_certificate(
    params: ArmParameters,
    Kp: Array,
    stiffness_tolerance: float,
    link_mass_tolerance: float,
    payloads: list[tuple[PayloadSlot, float]],
    scenario_box: list[tuple[float, float]] | None,
    budget: int = gb.ENERGY_MAX_CELLS,
) -> EnergyCertificate:
    """The certificate of the module docstring for the arm ``params`` (nominal springs ``k``
    in its actuators) under motor PD stiffness ``Kp``; ``payloads``: each slot with its largest
    mass; ``scenario_box``: the postures the scenarios visit (None: none declared);
    ``budget``: cells of the branch and bound per box."""
    k = np.array([a.stiffness for a in params.actuators]) * (1.0 - stiffness_tolerance)
    Ks = series_stiffness(k, np.asarray(Kp, dtype=np.float64))
    arm, lo, hi, reach = point_masses(params, link_mass_tolerance, payloads)
    from seadesign.plants.symbolic import first_axis_tilt

    A, B = gb.majorants(
        reach, np.maximum(np.abs(lo), np.abs(hi)), arm.gravity, first_axis_tilt(arm)
    )
    bound = gb.global_bound(A, Ks)
    basis = _basis_of(arm, len(lo))
    full = [(-math.pi, math.pi)] * params.n_joints
    if bound.lower_bound > 0.0:
        return _probed(Ks, lo, hi, bound, basis, full)
    cert = _searched(Ks, lo, hi, bound, basis, B, full, True, budget)
    if cert.holds or scenario_box is None:
        return cert
    box = [(a - WORKSPACE_MARGIN, b + WORKSPACE_MARGIN) for a, b in scenario_box]
    return _searched(Ks, lo, hi, bound, basis, B, box, False, budget)


def _probed(
    Ks: Array,
    lo: Array,
    hi: Array,
    bound: gb.GlobalBound,
    basis: gb.Basis,
    box: list[tuple[float, float]],
) -> EnergyCertificate:
    """The global bound's certificate, with ``lambda_min`` at ``ENERGY_PROBES`` postures."""
    n = len(Ks)
    Q = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(ENERGY_PROBES, n))
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    cells = gb.Cells(Q, np.zeros_like(Q), np.tile(mid, (len(Q), 1)), np.tile(half, (len(Q), 1)))
    gb.evaluate(cells, basis, Ks, np.zeros((n, n, n)), np.zeros(n))
    low = gb.descend(cells, basis, Ks, ENERGY_DESCENTS)
    evaluated = len(Q) + ENERGY_DESCENTS * (1 + gb.DESCENT_STEPS * (n + 1))
    assert cells.lam is not None and cells.gmin is not None and low.lam is not None
    assert low.masses is not None and low.gmin is not None
    p = int(np.argmin(low.lam))
    return EnergyCertificate(
        holds=True,
        method="global bound",
        reason=f"rho(K_s^-1/2 A K_s^-1/2) = {bound.rho_scaled:.3g} < 1",
        box=tuple((float(a), float(b)) for a, b in box),
        everywhere=True,
        lower_bound=bound.lower_bound,
        margin=float(low.lam[p]),
        worst_posture=tuple(float(x) for x in low.cq[p]),
        worst_masses=tuple(float(x) for x in low.masses[p]),
        series_stiffness=tuple(float(x) for x in Ks),
        gravity_bound=bound.rho,
        scaled_gravity_bound=bound.rho_scaled,
        min_gravity_stiffness=float(min(cells.gmin.min(), low.gmin.min())),
        cells=evaluated,
        eigenproblems=2 + 5 * evaluated,
        open_cells=0,
    )


def _searched(
    Ks: Array,
    lo: Array,
    hi: Array,
    bound: gb.GlobalBound,
    basis: gb.Basis,
    B: Array,
    box: list[tuple[float, float]],
    everywhere: bool,
    budget: int,
) -> EnergyCertificate:
    """The branch and bound's certificate over ``box``."""
    res = gb.branch_and_bound(basis, Ks, B, box, lo, hi, budget)
    reason = {
        "certified": f"every one of {res.cells} cells certified",
        "counterexample": "counterexample: K_s + dg/dq is not positive definite at the posture "
        "and masses named",
        "undecided": f"undecided within the budget of {budget} cells, {res.open_cells} open",
    }[res.status]
    return EnergyCertificate(
        holds=res.status == "certified",
        method="branch and bound",
        reason=reason,
        box=tuple((float(a), float(b)) for a, b in box),
        everywhere=everywhere,
        lower_bound=res.lower_bound,
        margin=res.margin,
        worst_posture=tuple(float(x) for x in res.worst_posture),
        worst_masses=tuple(float(x) for x in res.worst_masses),
        series_stiffness=tuple(float(x) for x in Ks),
        gravity_bound=bound.rho,
        scaled_gravity_bound=bound.rho_scaled,
        min_gravity_stiffness=res.min_gravity_stiffness,
        cells=res.cells,
        eigenproblems=2 + res.eigenproblems,
        open_cells=res.open_cells,
    )


def _basis_of(arm: ArmParameters, nb: int) -> gb.Basis:
    """``G`` of each unit point mass at postures ``Q`` (points, nb, n, n): the massless arm's
    ``G`` is zero and ``G`` is linear in the masses (one mapped CasADi Function per batch
    size)."""
    from seadesign.plants.symbolic import gravity_stiffness

    G_of = gravity_stiffness(arm)
    maps: dict[int, Any] = {}

    def basis(Q: Array) -> Array:
        P, n = Q.shape
        f = maps.setdefault(P, G_of.map(P))
        out = np.empty((P, nb, n, n))
        for b in range(nb):
            e = np.zeros((nb, P))
            e[b] = 1.0
            G = np.array(f(Q.T, e))  # (n, n * points), column blocks per point
            out[:, b] = G.reshape(n, P, n).transpose(1, 0, 2)
        return out

    return basis


def spec_energy_certificate(spec: Any, Kp: Array) -> EnergyCertificate:
    """``energy_certificate`` for a collocated spec under motor PD stiffness ``Kp`` (the
    design's): the nominal arm, the tolerances of ``actual.uncertainty`` (stiffness, link
    mass), every payload any scenario declares (each between 0 and its largest declared mass)
    and the box of every scenario's postures (``postures.scenario_postures``)."""
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.plants.nominal import nominal_arm

    unc = (spec.data.get("actual") or {}).get("uncertainty") or {}
    largest: dict[PayloadSlot, float] = {}
    for sc in spec.scenarios:
        for p in sc.payloads:
            slot = PayloadSlot.of(p)
            largest[slot] = max(largest.get(slot, 0.0), p.mass)
    box = None
    if spec.scenarios:
        Q = np.array([p.q for sc in spec.scenarios for p in scenario_postures(spec, sc)])
        box = [(float(a), float(b)) for a, b in zip(Q.min(axis=0), Q.max(axis=0), strict=True)]
    return energy_certificate(
        nominal_arm(spec),
        Kp,
        float(unc.get("stiffness", 0.0)),
        float(unc.get("link_mass", 0.0)),
        sorted(largest.items()),
        box,
    )
