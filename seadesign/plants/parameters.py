"""Physical parameters of the simulated planar SEA arm (frozen, validated, hashable).

Everything is in SI units on the joint side of any gearing (angles in rad, torques in N m).
The defaults describe an ideal arm: no friction, no hysteresis, no contact, no payload slots.
Invalid values raise ``SpecError`` (a ``ValueError``) listing every problem at once, each
located by its field path (``links[1].mass``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from seadesign.errors import Problem, SpecError
from seadesign.spec.urdf import UrdfRobot

if TYPE_CHECKING:
    from seadesign.spec.scenarios import Payload

#: Standard gravity, m/s^2.
STANDARD_GRAVITY = 9.81


@dataclass(frozen=True)
class Link:
    """A rigid link: ``length`` from its joint to the next joint (or the tip), ``mass``, ``com``
    (distance of the centre of mass from its own joint, along the link) and ``inertia`` about the
    centre of mass (kg m^2)."""

    length: float
    mass: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Actuator:
    """The SEA of one joint (Eq. 7): motor inertia ``J`` and damping ``bJ`` (motor side), spring
    ``stiffness`` ``k``, and viscous ``link_damping`` ``bm`` (link side)."""

    motor_inertia: float
    motor_damping: float
    stiffness: float
    link_damping: float


@dataclass(frozen=True)
class Friction:
    """Smoothed Stribeck friction of one side of one joint:

        f(v) = (Fc + (Fs - Fc) exp(-(v / vs)^2)) tanh(v / v_eps)

    with Coulomb level ``coulomb`` Fc, static (breakaway) level ``static`` Fs, Stribeck velocity
    ``stribeck_velocity`` vs and smoothing velocity ``smoothing_velocity`` v_eps (rad/s).

    The ideal law uses sign(v), which makes the right-hand side discontinuous at v = 0: the ODE
    then has no classical solution while sticking, and a fixed-step integrator chatters around
    v = 0, switching the full friction torque every substep. ``tanh(v / v_eps)`` replaces sticking
    by a steep viscous region of slope ``Fs / v_eps``, so the right-hand side is smooth
    (Lipschitz) and RK4 keeps its order. The price: the joint creeps at ``|v| < v_eps`` under a
    load below breakaway, and the slope is a stiff damping mode ``Fs / (v_eps J)`` that the
    substep must resolve (``Arm.suggest_substeps`` accounts for it). All zero = no friction.
    """

    coulomb: float = 0.0
    static: float = 0.0
    stribeck_velocity: float = 0.0
    smoothing_velocity: float = 0.0

    @property
    def active(self) -> bool:
        return self.coulomb != 0.0 or self.static != 0.0


@dataclass(frozen=True)
class Hysteresis:
    """Dahl hysteresis in the gearbox (motor side), with its own state tau_h:

        tau_h' = sigma (qJ' - |qJ'| tau_h / tau_h_max)

    ``max_torque`` tau_h_max (N m) is the level tau_h approaches while the motor keeps turning one
    way; ``stiffness_sigma`` sigma (N m/rad) the initial slope d tau_h / d qJ after a reversal.
    The exact solution never leaves [-tau_h_max, tau_h_max] if it starts inside. Zero
    ``max_torque`` = no hysteresis (the state stays 0).
    """

    max_torque: float = 0.0
    stiffness_sigma: float = 0.0

    @property
    def active(self) -> bool:
        return self.max_torque != 0.0


@dataclass(frozen=True)
class Ball:
    """A fixed ball (disc in the plane) at ``(x, y)`` with ``radius`` (m), a Kelvin-Voigt
    contact law of normal ``stiffness`` K (N/m) and ``damping`` D (N s/m), and regularised
    Coulomb friction of coefficient ``friction`` mu and ``slip_velocity`` v_eps (m/s):

        F_t = -mu F_n tanh(v_s / v_eps)

    along the tangent, with ``F_n`` the normal force and ``v_s`` the slip velocity of the tip's
    material point at the contact (see ``symbolic._contact_force``). This is the regularised
    friction of compliant point contact in Drake (``MultibodyPlant``'s continuous model: a
    Stribeck curve of stiction tolerance v_s) and of Hunt-Crossley / Kelvin-Voigt contact
    models generally; like the joints' ``Friction`` it replaces sticking by a steep viscous
    region of slope ``mu F_n / v_eps`` (the tip creeps at ``|v_s| < v_eps`` under a tangential
    load below ``mu F_n``), which is a stiff damping mode for the fixed-step integrator.
    ``normal_force_bound`` (N) is the normal force ``Arm.sampled_modes`` assumes for that slope
    (it limits nothing in the simulation; 0 = ``K (R + r)``, the spring force at full
    penetration). ``friction`` 0 = frictionless (the default).
    """

    x: float
    y: float
    radius: float
    stiffness: float
    damping: float
    friction: float = 0.0
    slip_velocity: float = 0.0
    normal_force_bound: float = 0.0

    @property
    def has_friction(self) -> bool:
        return self.friction != 0.0


class PayloadSlot(NamedTuple):
    """Where a payload point mass can sit: on link ``link`` (0 = base link), ``distance`` along
    that link from its joint (m), plus ``offset`` (m, in the link's frame; URDF arms only: a
    point off the line from joint to joint, e.g. a link's centre of mass). The mass itself is a
    run-time input of the simulation."""

    link: int
    distance: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def of(cls, payload: Payload) -> PayloadSlot:
        """The slot of a scenario's payload (``spec.scenarios.Payload``)."""
        return cls(payload.link, payload.position, payload.offset)

    def point(self, segment: tuple[float, ...] | list[float]) -> list[float]:
        """The slot's point in its link's frame (URDF arms): ``distance`` along the link's
        ``segment`` plus ``offset``; a link of zero length places it by the offset alone
        (``spec.urdf_checks``)."""
        length = math.sqrt(sum(c * c for c in segment))
        if length == 0.0:
            return [float(self.offset[k]) for k in range(3)]
        return [segment[k] / length * self.distance + self.offset[k] for k in range(3)]


NO_FRICTION = Friction()
NO_HYSTERESIS = Hysteresis()


@dataclass(frozen=True)
class ArmParameters:
    """An n-link arm with an SEA at every joint: a planar chain in a vertical plane (``links``)
    or the chain of a URDF (``urdf``, with ``links`` empty; its plane of contact is the world's
    x-z plane, see ``seadesign.spec.urdf``).

    ``links`` and ``actuators`` run base to tip. ``motor_friction``, ``link_friction`` and
    ``hysteresis`` give one entry per joint, or are empty for none at every joint (normalised to
    n entries on construction). Gravity ``gravity`` acts along -y. ``tip_radius`` is the radius of
    the tip for contact with the optional ``ball``. ``payload_slots`` fixes where payload masses
    can be attached; their masses are a run-time input vector in this order.
    """

    links: tuple[Link, ...]
    actuators: tuple[Actuator, ...]
    motor_friction: tuple[Friction, ...] = ()
    link_friction: tuple[Friction, ...] = ()
    hysteresis: tuple[Hysteresis, ...] = ()
    gravity: float = STANDARD_GRAVITY
    tip_radius: float = 0.0
    ball: Ball | None = None
    payload_slots: tuple[PayloadSlot, ...] = ()
    urdf: UrdfRobot | None = None

    def __post_init__(self) -> None:
        n = self.urdf.n if self.urdf is not None else len(self.links)
        # Normalise (frozen dataclass: the only way is object.__setattr__, done once here).
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "actuators", tuple(self.actuators))
        for name, none in (
            ("motor_friction", NO_FRICTION),
            ("link_friction", NO_FRICTION),
            ("hysteresis", NO_HYSTERESIS),
        ):
            value = tuple(getattr(self, name))
            object.__setattr__(self, name, value if value else (none,) * n)
        object.__setattr__(
            self,
            "payload_slots",
            tuple(
                PayloadSlot(int(s[0]), float(s[1]), tuple(float(c) for c in s[2]))  # type: ignore[arg-type]
                if len(s) > 2
                else PayloadSlot(int(s[0]), float(s[1]))
                for s in self.payload_slots
            ),
        )
        problems = _check(self)
        if problems:
            raise SpecError(problems, "ArmParameters")

    @property
    def n_joints(self) -> int:
        return self.urdf.n if self.urdf is not None else len(self.links)

    @property
    def link_lengths(self) -> tuple[float, ...]:
        """Joint to next joint (or the tip), base to tip (m)."""
        if self.urdf is not None:
            return self.urdf.lengths
        return tuple(lk.length for lk in self.links)

    @property
    def n_payloads(self) -> int:
        return len(self.payload_slots)


def _finite(path: str, value: float, lower: float, strict: bool, out: list[Problem]) -> None:
    """Append a problem unless ``value`` is finite and > lower (strict) or >= lower."""
    ok = math.isfinite(value) and (value > lower if strict else value >= lower)
    if not ok:
        rel = ">" if strict else ">="
        out.append(Problem(path, f"must be finite and {rel} {lower:g}, got {value!r}"))


def _check(p: ArmParameters) -> list[Problem]:
    out: list[Problem] = []
    n = p.n_joints
    if p.urdf is not None and p.links:
        out.append(Problem("links", "must be empty with a urdf (the URDF defines the links)"))
    if n == 0:
        out.append(Problem("links", "an arm needs at least one link"))
    for name in ("actuators", "motor_friction", "link_friction", "hysteresis"):
        if len(getattr(p, name)) != n:
            out.append(
                Problem(name, f"needs one entry per link ({n}), got {len(getattr(p, name))}")
            )
    for i, link in enumerate(p.links):
        at = f"links[{i}]"
        _finite(f"{at}.length", link.length, 0.0, True, out)
        _finite(f"{at}.mass", link.mass, 0.0, False, out)
        _finite(f"{at}.com", link.com, -math.inf, False, out)
        _finite(f"{at}.inertia", link.inertia, 0.0, False, out)
        # M is positive definite if every link has rotational inertia about its own joint
        # (triangular structure of the angular-velocity Jacobians).
        if link.inertia + link.mass * link.com**2 <= 0.0:
            out.append(Problem(at, "needs inertia + mass * com^2 > 0 (else M is singular)"))
    for i, a in enumerate(p.actuators):
        at = f"actuators[{i}]"
        _finite(f"{at}.motor_inertia", a.motor_inertia, 0.0, True, out)
        _finite(f"{at}.motor_damping", a.motor_damping, 0.0, False, out)
        _finite(f"{at}.stiffness", a.stiffness, 0.0, True, out)
        _finite(f"{at}.link_damping", a.link_damping, 0.0, False, out)
    for side in ("motor_friction", "link_friction"):
        for i, f in enumerate(getattr(p, side)):
            at = f"{side}[{i}]"
            _finite(f"{at}.coulomb", f.coulomb, 0.0, False, out)
            _finite(f"{at}.static", f.static, 0.0, False, out)
            _finite(f"{at}.stribeck_velocity", f.stribeck_velocity, 0.0, False, out)
            _finite(f"{at}.smoothing_velocity", f.smoothing_velocity, 0.0, False, out)
            if f.active and not f.smoothing_velocity > 0.0:
                out.append(Problem(f"{at}.smoothing_velocity", "must be > 0 with friction"))
            if f.static != f.coulomb and not f.stribeck_velocity > 0.0:
                out.append(Problem(f"{at}.stribeck_velocity", "must be > 0 when static != coulomb"))
    for i, h in enumerate(p.hysteresis):
        at = f"hysteresis[{i}]"
        _finite(f"{at}.max_torque", h.max_torque, 0.0, False, out)
        _finite(f"{at}.stiffness_sigma", h.stiffness_sigma, 0.0, False, out)
    _finite("gravity", p.gravity, -math.inf, False, out)
    _finite("tip_radius", p.tip_radius, 0.0, False, out)
    if p.ball is not None:
        b = p.ball
        _finite("ball.x", b.x, -math.inf, False, out)
        _finite("ball.y", b.y, -math.inf, False, out)
        _finite("ball.radius", b.radius, 0.0, False, out)
        _finite("ball.stiffness", b.stiffness, 0.0, False, out)
        _finite("ball.damping", b.damping, 0.0, False, out)
        _finite("ball.friction", b.friction, 0.0, False, out)
        _finite("ball.slip_velocity", b.slip_velocity, 0.0, False, out)
        _finite("ball.normal_force_bound", b.normal_force_bound, 0.0, False, out)
        if b.has_friction and not b.slip_velocity > 0.0:
            out.append(Problem("ball.slip_velocity", "must be > 0 with friction"))
    for i, s in enumerate(p.payload_slots):
        if not 0 <= s.link < n:
            out.append(Problem(f"payload_slots[{i}].link", f"must be in [0, {n}), got {s.link}"))
        if not math.isfinite(s.distance):
            out.append(Problem(f"payload_slots[{i}].distance", "must be finite"))
        if p.urdf is None and any(c != 0.0 for c in s.offset):
            out.append(Problem(f"payload_slots[{i}].offset", "only on a URDF arm"))
    return out


class PlantSizes:
    """The sizes every plant of an ``ArmParameters`` has (the CasADi ``Arm``, the MuJoCo arm):
    joints, states ``[qJ, qJ', qm, qm', tau_h]`` per joint, payload slots."""

    params: ArmParameters

    @property
    def n_joints(self) -> int:
        return self.params.n_joints

    @property
    def n_states(self) -> int:
        return 5 * self.params.n_joints

    @property
    def n_payloads(self) -> int:
        return self.params.n_payloads
