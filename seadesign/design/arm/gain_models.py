"""The loops the arm-level gains are designed on: the coupled sampled loop (``loop``) of the
nominal arm and of the corners of the spec's tolerance box, at the postures the scenarios visit
and the delays ``sampled_scan`` checks, with the collocated law linearised as one CasADi
Function of its gains (``ParametricLaw``), so that a candidate costs eigenvalues, not a rebuild.

Corners: every joint's spring stiffness, motor inertia, link masses and link inertias moved
together to ``1 +/- u`` of nominal (``actual.uncertainty``: ``stiffness``, ``motor_inertia``,
``link_mass``, ``link_inertia``), 2^4 = 16 arms besides the nominal one whatever the joint count
(the joint-by-joint corners would be 2^(4n); the sampled check of verify runs the drawn plant
itself, and the sweep the batch).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.law import CollocatedGains, LawParts, collocated_law
from seadesign.design.arm.loop import (
    LinearController,
    continuous,
    coupled_loop,
    linearised_arm,
    spectrum,
    without_idle_states,
)
from seadesign.design.arm.postures import Posture, scenario_postures
from seadesign.design.arm.reference_delay import rest_reference
from seadesign.design.sampled import delayed_hold, split_delay
from seadesign.plants import PayloadSlot
from seadesign.plants.nominal import nominal_arm, robot_links
from seadesign.plants.symbolic import build_arm
from seadesign.spec.arm_control import ArmControl
from seadesign.spec.spec import Mode, Spec

Array = NDArray[np.float64]
T_ = TypeVar("T_")

#: Delays the loops are closed with, as fractions of the largest ``max_delay`` (``sampled_scan``'s).
DELAY_FRACTIONS = (0.0, 0.5, 1.0)
#: The tolerances that make the corners (``actual.uncertainty`` keys), in a corner's order.
CORNER_KEYS = ("stiffness", "motor_inertia", "link_mass", "link_inertia")
#: A spec without position scenarios: the gains are designed at the zero posture and this many
#: postures drawn (seed ``POSTURE_SEED``) uniformly in +/- ``POSTURE_RANGE`` rad per joint.
POSTURE_DRAWS = 16
POSTURE_SEED = 20261221
POSTURE_RANGE = 1.5


@dataclass(frozen=True)
class Model:
    """One loop: an arm (nominal or a corner), a posture and a delay; ``A``, ``B`` the arm
    linearised there (``loop.linearised_arm``), ``y0``/``r0``/``s0`` where the law is
    linearised (at rest at the posture, reference there, payload estimate at the payload)."""

    corner: tuple[float, ...]
    posture: Posture
    delay: float
    A: Array
    B: Array
    y0: Array
    r0: Array
    s0: Array
    hold: tuple[Array, Array, Array]  # ``sampled.delayed_hold`` of the arm at the delay

    @property
    def nominal(self) -> bool:
        """The nominal arm's loop (every scale of the corner 1)."""
        return all(c == 1.0 for c in self.corner)


class ParametricLaw:
    """The collocated law with the gains ``free`` as symbols ``theta`` (the others as the spec
    gives them), and its Jacobians at a point as one Function ``(s, y, r, theta) -> (A, B, C,
    D)`` of ``s+ = A s + B y``, ``u = C s + D y``."""

    def __init__(self, spec: Spec, given: ArmControl, free: tuple[str, ...], parts: LawParts):
        theta = ca.SX.sym("theta", len(free))
        symbols: dict[str, Any] = {name: theta[i] for i, name in enumerate(free)}
        control = dataclasses.replace(given, **symbols)
        law = collocated_law(spec, CollocatedGains.of(spec, control, parts), theta)
        self.free, self.slices, self.reset = free, law.slices, law.reset
        self.slot = law.slot
        s, y, r = (ca.SX.sym(name, law.step.size1_in(i)) for i, name in enumerate("syr"))
        _, s_next, raw, _, _ = law.step(s, y, r, 0.0, theta)
        self.jacobians = ca.Function(
            "collocated_gain_jacobians",
            [s, y, r, theta],
            [ca.jacobian(e, v) for e in (s_next, raw) for v in (s, y)],
        )

    def linear(self, m: Model, theta: Array) -> LinearController:
        A, B, C, D = (M.full() for M in self.jacobians(m.s0, m.y0, m.r0, theta))
        return without_idle_states(LinearController(A, B, C, D))


@dataclass(frozen=True)
class LinkSide:
    """An arm's link-side model (``plants.symbolic.build_arm``: no compiled step, which the
    design does not need and costs 0.5 s per arm): ``M(q)``, ``dg/dq`` and the static load."""

    params: Any
    sym: Any

    def at(self, q: Array, w: Array) -> tuple[Array, Array, Array]:
        """``(M, G, load)`` at posture ``q`` with payload masses ``w``."""
        ww = w if self.params.n_payloads else np.zeros(0)
        return (
            np.array(self.sym.mass_matrix(q, ww), dtype=np.float64),
            np.array(self.sym.gravity_stiffness(q, ww), dtype=np.float64),
            np.array(self.sym.static_load(q, ww), dtype=np.float64).ravel(),
        )


def link_arms(spec: Spec, slots: tuple[PayloadSlot, ...]) -> dict[tuple[float, float], LinkSide]:
    """The arm's link side at each corner of the link masses and inertias (key ``(mass scale,
    inertia scale)``; ``(1, 1)`` nominal) with the scenarios' payload slots: what ``M(q)`` and
    ``g(q)`` depend on. The actuators' corners need no model of their own (``make_models``)."""
    unc = (spec.data.get("actual") or {}).get("uncertainty") or {}
    levels = [_levels(float(unc.get(k, 0.0))) for k in CORNER_KEYS[2:]]
    base = nominal_arm(spec)
    arms: dict[tuple[float, float], LinkSide] = {}
    for ms, ins in [(1.0, 1.0), *itertools.product(*levels)]:
        if (ms, ins) not in arms:
            arms[(ms, ins)] = link_side(spec, slots, ms, ins, base)
    return arms


def link_side(
    spec: Spec,
    slots: tuple[PayloadSlot, ...],
    mass: float = 1.0,
    inertia: float = 1.0,
    base: Any = None,
) -> LinkSide:
    """The link side with every link's mass and inertia scaled by ``mass``/``inertia`` and the
    payload slots ``slots`` (``base``: ``nominal_arm(spec)`` when already built)."""
    base = nominal_arm(spec) if base is None else base
    n = base.n_joints
    body = robot_links(spec, np.full(n, mass), np.full(n, inertia))
    params = dataclasses.replace(base, payload_slots=slots, **body)
    return LinkSide(params, build_arm(params))


def actuator_corners(spec: Spec) -> list[tuple[float, float]]:
    """``(stiffness scale, motor inertia scale)`` at each corner of ``actual.uncertainty``."""
    unc = (spec.data.get("actual") or {}).get("uncertainty") or {}
    ks, js = (_levels(float(unc.get(k, 0.0))) for k in CORNER_KEYS[:2])
    return list(itertools.product(ks, js))


def _levels(u: float) -> tuple[float, ...]:
    return (1.0 - u, 1.0 + u) if u > 0.0 else (1.0,)


def design_postures(spec: Spec) -> tuple[tuple[PayloadSlot, ...], list[Posture]]:
    """The payload slots and postures of the spec's position scenarios (every payload between
    none and its declared mass: ``scenario_postures(payload_range=True)``); without any, the
    zero posture and ``POSTURE_DRAWS`` seeded ones, no payload."""
    from seadesign.spec.modes import scenario_modes

    slots: list[PayloadSlot] = []
    postures: list[Posture] = []
    for sc in spec.scenarios:
        if set(scenario_modes(spec, sc)) != {Mode.POSITION}:
            continue
        own = [PayloadSlot.of(p) for p in sc.payloads]
        offset = len(slots)
        slots += own
        for p in scenario_postures(spec, sc, payload_range=True):
            w = np.zeros(len(slots))  # this scenario's payloads in their slots
            w[offset:] = p.payload
            postures.append(dataclasses.replace(p, payload=w))
    n = len(spec.joints)
    if not postures:
        rng = np.random.default_rng(POSTURE_SEED)
        draws = rng.uniform(-POSTURE_RANGE, POSTURE_RANGE, (POSTURE_DRAWS, n))
        postures = [Posture(0.0, q, np.zeros(0)) for q in [np.zeros(n), *draws]]
    width = len(slots)
    padded = [
        dataclasses.replace(p, payload=np.pad(p.payload, (0, width - p.payload.size)))
        for p in postures
    ]
    return tuple(slots), _unique(padded)


def _unique(postures: list[Posture]) -> list[Posture]:
    """Postures with distinct angles and payloads (a held reference revisits its posture)."""
    seen: set[tuple[bytes, bytes]] = set()
    out = []
    for p in postures:
        key = (p.q.tobytes(), np.asarray(p.payload).tobytes())
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


def make_models(
    law: ParametricLaw,
    spec: Spec,
    link: tuple[tuple[float, float], LinkSide],
    acts: list[tuple[float, float]],
    p: Posture,
    delays: list[float],
) -> list[Model]:
    """The loops of one link-side corner at posture ``p``: each actuator corner and delay, at
    ``sampled_scan.arm_linear_map``'s operating point (at rest, the springs holding the load,
    the reference at the posture, the payload estimate at the payload)."""
    (ms, ins), arm = link
    M, G, load = arm.at(p.q, p.payload)
    r0 = rest_reference(p.q, law.slot)  # with a preview: the delay line at the same jet
    out = []
    for ks, js in acts:
        actuators = tuple(
            dataclasses.replace(a, stiffness=a.stiffness * ks, motor_inertia=a.motor_inertia * js)
            for a in arm.params.actuators
        )
        k = np.array([a.stiffness for a in actuators])
        n = len(k)
        # y = [qJ, qJ', qm, qm'] per joint at rest (``Arm.rest_state``, ``Arm.measurement``)
        y0 = np.column_stack([p.q + load / k, np.zeros(n), p.q, np.zeros(n)]).reshape(-1)
        s0 = np.asarray(law.reset(y0), dtype=np.float64).ravel()
        s0[law.slices["m"]] = float(np.sum(p.payload))
        A, B = linearised_arm(actuators, M, G)
        for d in delays:
            hold = delayed_hold(A, B, spec.sample_time, split_delay(d, spec.sample_time)[1])
            out.append(Model((ks, js, ms, ins), p, d, A, B, y0, r0, s0, hold))
    return out


def loop_matrix(spec: Spec, law: ParametricLaw, m: Model, theta: Array) -> Array:
    """The closed loop ``A_cl`` of the loop ``m`` under gains ``theta`` (``loop``)."""
    filters = [
        j.implementation.velocity_filter if j.implementation.velocity == "difference" else None
        for j in spec.joints
    ]
    ctrl = law.linear(m, theta)
    return coupled_loop(m.A, m.B, spec.sample_time, m.delay, ctrl, filters, m.hold).A


def least_damping(spec: Spec, law: ParametricLaw, m: Model, theta: Array) -> float:
    """The least damping ratio ``-Re(s)/|s|`` of the loop ``m`` under gains ``theta`` (negative:
    unstable; ``loop.continuous``; the law's idle states are left out, so nothing is exempt)."""
    z, _ = spectrum(loop_matrix(spec, law, m, theta), spec.sample_time, 0)
    if z.size == 0:
        return 1.0
    _, damping = continuous(z, spec.sample_time)
    return float(damping.min())


#: The bank: the nominal arm at up to this many of the postures (evenly spread in the scenarios'
#: order, every payload fraction and delay), each corner at up to ``CORNER_POSTURES`` of them at
#: no delay and the largest (a corner moves the modes; the delay's worst is at an end).
NOMINAL_POSTURES = 48
CORNER_POSTURES = 8


def spread(items: list[T_], count: int) -> list[T_]:
    """Up to ``count`` items evenly spread over the list (its ends included)."""
    if len(items) <= count:
        return list(items)
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, count)).astype(int))
    return [items[i] for i in idx]


def model_bank(spec: Spec, law: ParametricLaw) -> list[Model]:
    """Every loop the design is checked on (``NOMINAL_POSTURES``, ``CORNER_POSTURES``)."""
    slots, postures = design_postures(spec)
    max_delay = max(j.implementation.max_delay for j in spec.joints)
    delays = [f * max_delay for f in DELAY_FRACTIONS] if max_delay > 0 else [0.0]
    ends = sorted({delays[0], delays[-1]})
    acts = actuator_corners(spec)
    bank = []
    for key, arm in link_arms(spec, slots).items():
        for p in spread(postures, NOMINAL_POSTURES):
            if key == (1.0, 1.0):
                bank += make_models(law, spec, (key, arm), [(1.0, 1.0)], p, delays)
        for p in spread(postures, CORNER_POSTURES):
            corners = [a for a in acts if key != (1.0, 1.0) or a != (1.0, 1.0)]
            bank += make_models(law, spec, (key, arm), corners, p, ends)
    return bank


def locked_link_modes(spec: Spec, models: list[Model]) -> tuple[float, float]:
    """The lowest and highest natural frequency (rad/s) of the links on their springs with the
    motors held, ``sqrt(eig(M^-1 (K + G)))`` over the models: the band the Rayleigh damping
    injected through the motors acts on (``law``)."""
    lo, hi = np.inf, 0.0
    for m in models:
        n = len(spec.joints)
        vm, qm = 4 * np.arange(n) + 3, 4 * np.arange(n) + 2
        w2 = np.linalg.eigvals(-m.A[np.ix_(vm, qm)]).real
        w = np.sqrt(np.maximum(w2, 0.0))
        lo, hi = min(lo, float(w.min())), max(hi, float(w.max()))
    return lo, hi
