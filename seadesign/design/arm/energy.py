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

Checked numerically, with every step bounded:

* masses: ``G`` is affine in each point mass (the links' masses within ``actual.uncertainty``
  ``link_mass``, each payload between 0 and its declared mass), so ``lambda_min(K_s + G)`` is
  concave in them and its minimum over the box of masses is at a vertex: every vertex is
  checked (``ENERGY_MAX_VERTICES``; beyond it, the mid-point less the Weyl bound of the
  spread);
* the springs: ``K_s`` grows with ``K``; the lowest stiffness of ``actual.uncertainty`` is used;
* postures: a grid of step ``h_k`` per joint; between grid points ``|dG_ij/dq_k| <= W``, ``W =
  g sum_b m_b l_b`` over the point masses, ``l_b`` the chain's length from the first joint to
  mass ``b`` (the lengths of the segments joint to joint, then the mass's distance from its
  link's joint). For any chain of revolute joints (planar or a URDF's): the mass's height is
  ``z_b = e_z . (c + R_1 s_1 + R_1 R_2 s_2 + ... + R_1 ... R_i s_b)``, the ``s`` the constant
  segment vectors of norms summing to ``l_b`` and ``R_j = exp(q_j [a_j]x)`` the rotations about
  unit axes; each derivative ``d^r R_j / dq_j^r = [a_j]x^r R_j`` has norm <= 1, so every third
  derivative of ``z_b`` is at most ``sum |s| = l_b`` and ``|dG_ij/dq_k| = g |sum_b m_b d^3 z_b /
  dq_i dq_j dq_k| <= W`` (for the planar chain the familiar form: every entry of ``G`` is ``g
  sum_b m_b sum_i a_bi d^2 sin(phi_i)``, ``sum_i |a_bi| = l_b``). A URDF link's own mass is
  one point mass at its centre of mass (gravity sees no more of a rigid body), its rotational
  inertia gives no ``G``. So ``||G(q) - G(q_grid)||_2 <= n W sum_k h_k / 2`` (Frobenius, Weyl)
  and the grid's minimum must exceed that. The grid is refined until it
  does or a grid point fails outright (a posture where ``U`` is not convex: a counterexample).

First over every posture (``[-pi, pi]`` per joint: ``G`` is 2 pi-periodic); if the springs do
not dominate gravity everywhere, over the box the scenarios visit, widened by
``WORKSPACE_MARGIN``.

What it does not cover, and where that is checked instead: sampling, the actuation delay, the
velocity estimators, the DOb's dynamics, the lag, the link integral, the payload estimate and
the Rayleigh damping injected through the motors (the
sampled loop of ``sampled_scan``, at frozen postures), and tracking (a moving
reference: the scenarios).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.plants import ArmParameters, PayloadSlot

Array = NDArray[np.float64]

#: The scenario box is widened by this (rad) per joint: the arm leaves its reference by its
#: tracking error (the acceptance bound on planar3 is 0.015 rad) and by start-up transients,
#: and a contact task moves it around its initial posture by the ball's compliance (mm).
WORKSPACE_MARGIN = 0.1

#: Grid points per joint of the first grid, and the most the refinement goes to.
ENERGY_GRID_START = 9
ENERGY_GRID_MAX = 257

#: Mass vertices enumerated at most (2^8: 8 uncertain point masses); beyond, the mid-point's
#: eigenvalue less the Weyl bound ``sum_b |dm_b| ||G_b||_2`` of the spread.
ENERGY_MAX_VERTICES = 256

#: Grid points evaluated per batch (memory: n^2 (1 + masses) doubles each).
_BATCH = 4096


@dataclass(frozen=True)
class EnergyCertificate:
    """``holds``: ``K_s + G(q) > 0`` on ``box`` for every mass vertex, with the grid bound."""

    holds: bool
    box: tuple[tuple[float, float], ...]  # per joint (rad)
    everywhere: bool  # box is every posture
    margin: float  # min over the grid and the vertices of lambda_min(K_s + G) (N m/rad)
    grid_bound: float  # what lambda_min may lose between grid points (N m/rad)
    worst_posture: tuple[float, ...]
    worst_masses: tuple[float, ...]  # link masses then payloads (kg) at the worst vertex
    series_stiffness: tuple[float, ...]  # K_s per joint (lowest spring)
    min_gravity_stiffness: float  # the most negative eigenvalue of G met (N m/rad)
    grid_points: int
    vertices: int

    def summary(self) -> str:
        where = "every posture" if self.everywhere else "the scenarios' box"
        verdict = "holds" if self.holds else "FAILS"
        q = ", ".join(f"{x:.3g}" for x in self.worst_posture)
        return (
            f"energy certificate {verdict} over {where}: min lambda(K_s + dg/dq) "
            f"{self.margin:.4g} N m/rad (grid bound {self.grid_bound:.3g}, {self.grid_points} "
            f"postures x {self.vertices} mass vertices) at q = ({q}); series stiffness "
            f"{min(self.series_stiffness):.4g} N m/rad, gravity's stiffness down to "
            f"{self.min_gravity_stiffness:.4g}"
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
    mass's range, ``reach`` its chain length from the base (``l_b``)."""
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
    before = np.concatenate([[0.0], np.cumsum(params.link_lengths)])
    reach = np.array([before[s.link] + _distance(params, s) for s in slots])
    arm = dataclasses.replace(params, payload_slots=tuple(slots), ball=None, **body)
    return arm, lo, hi, reach


def _distance(params: ArmParameters, s: PayloadSlot) -> float:
    """A slot's distance from its link's joint (m): ``|distance|`` along a planar link, the
    length of ``distance u + offset`` on a URDF link."""
    if params.urdf is None:
        return abs(s.distance)
    seg = np.array(params.urdf.segments[s.link])
    return float(np.linalg.norm(seg / np.linalg.norm(seg) * s.distance + np.array(s.offset)))


def energy_certificate(
    params: ArmParameters,
    Kp: Array,
    stiffness_tolerance: float,
    link_mass_tolerance: float,
    payloads: list[tuple[PayloadSlot, float]],
    scenario_box: list[tuple[float, float]] | None,
) -> EnergyCertificate:
    """The certificate of the module docstring for the arm ``params`` (nominal springs ``k``
    in its actuators) under motor PD stiffness ``Kp``; ``payloads``: each slot with its largest
    mass; ``scenario_box``: the postures the scenarios visit (None: none declared)."""
    k = np.array([a.stiffness for a in params.actuators]) * (1.0 - stiffness_tolerance)
    Ks = series_stiffness(k, np.asarray(Kp, dtype=np.float64))
    arm, lo, hi, reach = point_masses(params, link_mass_tolerance, payloads)
    full = [(-math.pi, math.pi)] * params.n_joints
    cert = _certify(arm, Ks, lo, hi, reach, params.gravity, full, everywhere=True)
    if cert.holds or scenario_box is None:
        return cert
    box = [(a - WORKSPACE_MARGIN, b + WORKSPACE_MARGIN) for a, b in scenario_box]
    return _certify(arm, Ks, lo, hi, reach, params.gravity, box, everywhere=False)


def _certify(
    arm: ArmParameters,
    Ks: Array,
    lo: Array,
    hi: Array,
    reach: Array,
    gravity: float,
    box: list[tuple[float, float]],
    everywhere: bool,
) -> EnergyCertificate:
    from seadesign.plants.symbolic import gravity_stiffness

    n, nb = len(Ks), len(lo)
    G_of = gravity_stiffness(arm)
    W = abs(gravity) * float(np.sum(np.maximum(np.abs(lo), np.abs(hi)) * reach))
    enumerate_vertices = 2**nb <= ENERGY_MAX_VERTICES
    vertices = (
        np.array(list(itertools.product(*zip(lo, hi, strict=True))))
        if enumerate_vertices
        else 0.5 * (lo + hi)[None, :]
    )
    spread = 0.5 * (hi - lo)
    points = ENERGY_GRID_START
    while True:
        axes = [np.linspace(a, b, points) for a, b in box]
        steps = np.array([(b - a) / (points - 1) for a, b in box])
        bound = n * W * float(np.sum(steps)) / 2.0
        margin, worst_q, worst_v, min_g = math.inf, np.zeros(n), vertices[0], math.inf
        grid = np.array(list(itertools.product(*axes)))
        for start in range(0, len(grid), _BATCH):
            Q = grid[start : start + _BATCH]
            basis = _basis(G_of, Q, nb)  # (len(Q), nb, n, n): G per unit mass
            # (points, vertices, n, n): K_s + sum_b m_b G_b
            Gv = np.einsum("vb,pbij->pvij", vertices, basis)
            lam = np.linalg.eigvalsh(Gv + np.diag(Ks)[None, None])[..., 0]
            if not enumerate_vertices:
                lam = (
                    lam
                    - np.einsum("b,pb->p", spread, np.linalg.norm(basis, ord=2, axis=(2, 3)))[
                        :, None
                    ]
                )
            min_g = min(min_g, float(np.linalg.eigvalsh(Gv)[..., 0].min()))
            p, v = np.unravel_index(int(np.argmin(lam)), lam.shape)
            if lam[p, v] < margin:
                margin, worst_q, worst_v = float(lam[p, v]), Q[p], vertices[v]
        if margin > bound or margin <= 0.0 or points >= ENERGY_GRID_MAX:
            break
        points = 2 * points - 1  # the old grid's points stay on the new one
    return EnergyCertificate(
        holds=bool(margin > bound),
        box=tuple((float(a), float(b)) for a, b in box),
        everywhere=everywhere,
        margin=margin,
        grid_bound=bound,
        worst_posture=tuple(float(x) for x in worst_q),
        worst_masses=tuple(float(x) for x in worst_v),
        series_stiffness=tuple(float(x) for x in Ks),
        min_gravity_stiffness=min_g,
        grid_points=len(grid),
        vertices=len(vertices),
    )


def _basis(G_of: Any, Q: Array, nb: int) -> Array:
    """``G`` of each unit point mass at the postures ``Q`` (points, nb, n, n): the massless
    arm's ``G`` is zero and ``G`` is linear in the masses."""
    n = Q.shape[1]
    f = G_of.map(len(Q))
    out = np.empty((len(Q), nb, n, n))
    for b in range(nb):
        e = np.zeros((nb, len(Q)))
        e[b] = 1.0
        G = np.array(f(Q.T, e))  # (n, n * points), column blocks per point
        out[:, b] = G.reshape(n, len(Q), n).transpose(1, 0, 2)
    return out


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
            slot = PayloadSlot(p.link, p.position)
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
