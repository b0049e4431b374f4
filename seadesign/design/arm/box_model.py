"""The coupled arm's sampled loop (``loop``) as a function of where the plant is in the
tolerance box of ``actual.uncertainty``, for the box certificate (``box_certificate``).

The box: every joint's motor inertia, motor damping, spring stiffness, link damping, link mass
and link inertia at ``nominal (1 + u_key p)`` with ``p in [-1, 1]`` per joint and key, the
parameters ``sim.actual_plant.actual_parameters`` draws uniformly (one coordinate per joint and
key with a spread; a value ``actual.joints[i]`` gives explicitly is a point, not a range).

The link side is affine in the link factors: the bodies' masses ``m_i`` and inertia tensors
``I_i`` enter the mass matrix, gravity and its stiffness linearly (Featherstone, *Rigid Body
Dynamics Algorithms*, 2008, Sec. 6.1: ``M(q) = sum_i m_i J_vi^T J_vi + J_wi^T I_i J_wi``), so

    M(q, f) = M(q, 1) + sum_i (f_i - 1) (M(q, 1 + e_i) - M(q, 1))                  (1)

(likewise ``G = dg/dq`` and the static load ``g``), exact from one build of the link side per
coordinate (``LinkBasis``, re-checked at a random point of the box against a direct build). The
actuators enter ``loop.linearised_arm`` directly. The law is linearised where the arm rests at
each point (its motor angles ``q + g(q)/k`` move with the stiffness and the masses) by whatever
linear map the law gives (``linear_at``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.loop import LinearController, coupled_loop, linearised_arm
from seadesign.design.arm.postures import Posture
from seadesign.design.sampled import delayed_hold, split_delay
from seadesign.errors import DesignError
from seadesign.plants import PayloadSlot
from seadesign.spec.scenarios import UNCERTAIN_KEYS
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: The box's keys that scale an actuator, and the link side's.
ACTUATOR_KEYS = ("motor_inertia", "motor_damping", "stiffness", "link_damping")
LINK_KEYS = ("link_mass", "link_inertia")
#: Eq. (1) against a direct build of the link side at a random point of the box: the mass
#: matrix is a sum of products of the same floating-point terms (measured ~1e-15 relative).
AFFINE_RTOL = 1e-9
#: Seed of the point Eq. (1) is re-checked at.
AFFINE_CHECK_SEED = 20261222


@dataclass(frozen=True)
class Box:
    """The coordinates ``p in [-1, 1]^d`` of the tolerance box: coordinate ``c`` scales
    ``keys[c]`` of joint ``joints[c]`` by ``1 + spread[c] p[c]``."""

    keys: tuple[str, ...]
    joints: tuple[int, ...]
    spread: Array
    n_joints: int
    joint_names: tuple[str, ...]

    @property
    def dim(self) -> int:
        return len(self.keys)

    def factors(self, p: Array) -> dict[str, Array]:
        """Each key's factor per joint at ``p`` (1 where the box does not move it)."""
        out = {k: np.ones(self.n_joints) for k in UNCERTAIN_KEYS}
        for c, (k, j) in enumerate(zip(self.keys, self.joints, strict=True)):
            out[k][j] = 1.0 + self.spread[c] * float(p[c])
        return out

    def names(self) -> list[str]:
        return [f"{self.joint_names[j]}.{k}" for k, j in zip(self.keys, self.joints, strict=True)]

    def describe(self) -> str:
        """The box as the spec declares it: the relative spread of each key."""
        spreads: dict[str, float] = {}
        for k, u in zip(self.keys, self.spread, strict=True):
            spreads[k] = float(u)
        return ", ".join(f"{k} +/-{100 * u:.3g} %" for k, u in spreads.items()) or "empty"

    def corner(self, signs: dict[str, float]) -> Array:
        """The point with every joint's ``key`` at ``signs[key]`` (-1, 0 or 1)."""
        return np.array([signs.get(k, 0.0) for k in self.keys], dtype=np.float64)


def tolerance_box(spec: Spec) -> Box:
    """The box of ``actual.uncertainty`` (module docstring)."""
    actual = spec.data.get("actual") or {}
    unc = actual.get("uncertainty") or {}
    explicit = actual.get("joints") or [{} for _ in spec.joints]
    keys: list[str] = []
    joints: list[int] = []
    spread: list[float] = []
    for k in UNCERTAIN_KEYS:
        u = float(unc.get(k, 0.0))
        for j in range(len(spec.joints)):
            if u > 0.0 and k not in explicit[j]:
                keys.append(k)
                joints.append(j)
                spread.append(u)
    return Box(
        tuple(keys),
        tuple(joints),
        np.array(spread, dtype=np.float64),
        len(spec.joints),
        tuple(j.name for j in spec.joints),
    )


class LinkBasis:
    """Eq. (1): the link side (``gain_models.LinkSide``) at the nominal links and at each link
    coordinate of the box moved to ``1 + spread`` (``builds``), combined affinely."""

    def __init__(self, spec: Spec, slots: tuple[PayloadSlot, ...], box: Box) -> None:
        from seadesign.plants.nominal import nominal_arm

        self.spec, self.slots, self.box = spec, slots, box
        self.base = nominal_arm(spec)
        self.nominal = self._build(box.factors(np.zeros(box.dim)))
        self.coords = [c for c in range(box.dim) if box.keys[c] in LINK_KEYS]
        self.moved = []
        for c in self.coords:
            e = np.zeros(box.dim)
            e[c] = 1.0
            self.moved.append(self._build(box.factors(e)))
        self._cache: dict[tuple[bytes, bytes], list[tuple[Array, Array, Array]]] = {}

    def _build(self, f: dict[str, Array]) -> Any:
        from seadesign.design.arm.gain_models import LinkSide
        from seadesign.plants.nominal import robot_links
        from seadesign.plants.symbolic import build_arm

        body = robot_links(self.spec, f["link_mass"], f["link_inertia"])
        params = dataclasses.replace(self.base, payload_slots=self.slots, **body)
        return LinkSide(params, build_arm(params))

    @property
    def builds(self) -> int:
        return 1 + len(self.moved)

    def _terms(self, q: Array, w: Array) -> list[tuple[Array, Array, Array]]:
        key = (q.tobytes(), np.asarray(w).tobytes())
        if key not in self._cache:
            base = self.nominal.at(q, w)
            terms = [base]
            for side in self.moved:
                terms.append(tuple(a - b for a, b in zip(side.at(q, w), base, strict=True)))
            self._cache[key] = terms
        return self._cache[key]

    def at(self, q: Array, w: Array, p: Array) -> tuple[Array, Array, Array]:
        """``(M, G, load)`` at posture ``q``, payload ``w`` and box point ``p`` (Eq. 1)."""
        terms = self._terms(q, w)
        M, G, load = (x.copy() for x in terms[0])
        for (dM, dG, dl), c in zip(terms[1:], self.coords, strict=True):
            M += p[c] * dM
            G += p[c] * dG
            load += p[c] * dl
        return M, G, load

    def recheck(self, q: Array, w: Array) -> float:
        """Eq. (1) at a random point of the box against a direct build (relative error of the
        mass matrix and gravity's stiffness); raises when above ``AFFINE_RTOL``."""
        p = np.random.default_rng(AFFINE_CHECK_SEED).uniform(-1.0, 1.0, self.box.dim)
        direct = self._build(self.box.factors(p)).at(q, w)
        err = max(
            float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300))
            for a, b in zip(direct[:2], self.at(q, w, p)[:2], strict=True)
        )
        if not err <= AFFINE_RTOL:
            raise DesignError(
                "actual.uncertainty",
                f"the link side is not affine in the link masses and inertias (relative error "
                f"{err:.3g} > {AFFINE_RTOL:g}): the box certificate's model does not hold",
            )
        return err


#: ``law(y0, posture) -> LinearController``: the law linearised at rest at the posture with the
#: measurement ``y0`` (``sampled_scan.linear_map_at``).
LawAt = Callable[[Array, Posture], LinearController]


@dataclass(frozen=True)
class Loop:
    """One loop of the certificate: a posture (payload attached) and an actuation delay."""

    posture: Posture
    delay: float


class BoxLoops:
    """The closed loop ``A_cl(p)`` of each ``Loop`` at box point ``p``."""

    def __init__(self, spec: Spec, law: LawAt, basis: LinkBasis, loops: list[Loop]) -> None:
        self.spec, self.law, self.basis, self.loops = spec, law, basis, loops
        self.filters = [
            j.implementation.velocity_filter if j.implementation.velocity == "difference" else None
            for j in spec.joints
        ]
        self.actuators = basis.base.actuators
        self.evaluations = 0
        self._last: tuple[Any, ...] | None = None

    def matrix(self, i: int, p: Array) -> Array:
        """``A_cl`` of loop ``i`` at ``p`` (``loop.coupled_loop``)."""
        lp = self.loops[i]
        key = (lp.posture.q.tobytes(), lp.posture.payload.tobytes(), p.tobytes())
        if self._last is None or self._last[0] != key:  # the delays of a posture share these
            q, w = lp.posture.q, lp.posture.payload
            acts = scaled_actuators(self.actuators, self.basis.box.factors(p))
            M, G, load = self.basis.at(q, w, p)
            k = np.array([a.stiffness for a in acts])
            n = len(k)
            y0 = np.column_stack([q + load / k, np.zeros(n), q, np.zeros(n)]).reshape(-1)
            self._last = (key, *linearised_arm(acts, M, G), self.law(y0, lp.posture))
        _, A, B, law = self._last
        T = self.spec.sample_time
        hold = delayed_hold(A, B, T, split_delay(lp.delay, T)[1])
        self.evaluations += 1
        return coupled_loop(A, B, T, lp.delay, law, self.filters, hold).A


def scaled_actuators(actuators: Any, f: dict[str, Array]) -> tuple[Any, ...]:
    """The actuators with each of ``ACTUATOR_KEYS`` scaled by its factor ``f[key][joint]``."""
    return tuple(
        dataclasses.replace(a, **{k: getattr(a, k) * float(f[k][j]) for k in ACTUATOR_KEYS})
        for j, a in enumerate(actuators)
    )


#: Link bases per spec and payload slots, built once per process (``link_basis``).
_BASES: dict[tuple[str, tuple[PayloadSlot, ...]], LinkBasis] = {}


def link_basis(spec: Spec, slots: tuple[PayloadSlot, ...]) -> LinkBasis:
    """``LinkBasis`` of the spec's box with the payload slots ``slots``, once per process, Eq.
    (1) re-checked at the zero posture (``LinkBasis.recheck``) when built."""
    key = (spec.sha256, slots)
    if key not in _BASES:
        basis = LinkBasis(spec, slots, tolerance_box(spec))
        n = len(spec.joints)
        basis.recheck(np.zeros(n), np.full(len(slots), 1.0))
        _BASES[key] = basis
    return _BASES[key]


def scenario_loops(spec: Spec, sc: Any, controller: Any, limit: int | None = None) -> BoxLoops:
    """The loops of ``sampled_scan.sampled_scan`` for scenario ``sc`` (every posture with its
    payload fractions, the delays ``DELAY_FRACTIONS`` of the largest ``max_delay``) around
    ``controller`` (an arm-level law with ``reset``/``linear_map``: ``linear_map_at``); with
    ``limit`` at most that many, at postures spread over the scenario (``gain_models.spread``)."""
    from seadesign.design.arm.gain_models import spread
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import DELAY_FRACTIONS, linear_map_at

    slots = tuple(PayloadSlot.of(p) for p in sc.payloads)
    max_delay = max(j.implementation.max_delay for j in spec.joints)
    delays = [f * max_delay for f in DELAY_FRACTIONS] if max_delay > 0 else [0.0]
    seen: set[tuple[bytes, bytes]] = set()
    postures = []
    for p in scenario_postures(spec, sc, payload_range=True):
        key = (p.q.tobytes(), np.asarray(p.payload).tobytes())
        if key not in seen:  # a held reference revisits its posture: the same loops
            seen.add(key)
            postures.append(p)
    if limit is not None:  # postures spread, each with every delay (the worst is at any)
        postures = spread(postures, max(1, limit // len(delays)))
    loops = [Loop(p, d) for p in postures for d in delays]
    law = lambda y0, p: linear_map_at(controller, y0, p)  # noqa: E731
    return BoxLoops(spec, law, link_basis(spec, slots), loops)


def box_arm_parameters(spec: Spec, slots: tuple[PayloadSlot, ...], p: Array) -> Any:
    """The nominal arm (``plants.nominal.nominal_arm``) moved to box point ``p``, built directly
    from the scaled links and actuators (not from Eq. 1), with the payload slots ``slots``: the
    plant the worst point is re-checked and simulated on."""
    from seadesign.plants.nominal import nominal_arm, robot_links

    box = tolerance_box(spec)
    f = box.factors(p)
    base = nominal_arm(spec)
    acts = scaled_actuators(base.actuators, f)
    body = robot_links(spec, f["link_mass"], f["link_inertia"])
    return dataclasses.replace(base, actuators=acts, payload_slots=slots, **body)
