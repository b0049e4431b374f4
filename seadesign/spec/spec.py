"""The spec file: its validation and the frozen description (the format, version 1, is
``seadesign.spec.spec_format``).

A spec describes, per joint, the nominal SEA model of Eq. (2)/(7) of Sariyildiz (joint side of
any gearing, SI units, radians), the second-order disturbance observer (Eqs. 9-12), the pole
region that the state-feedback gain of Eq. (18) must place the error dynamics in, and bounds on
the third time derivative of the matched and mismatched disturbances (used for the certified
ultimate error bound).

Files are read by ``seadesign.spec.loading`` (safe YAML); every problem of a file is reported at
once, each with its field path.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from seadesign.errors import Problem, SpecError
from seadesign.spec.implementation import (
    Implementation,
    check_implementation,
    check_preview,
    preview_notes,
    preview_samples,
    resolve,
)
from seadesign.spec.loading import parse_yaml, read_text
from seadesign.spec.rates import check_rate
from seadesign.spec.scenarios import Scenario, scenario
from seadesign.spec.schema import INVALID, Number, check_unique, join
from seadesign.spec.simulation_checks import check_simulation
from seadesign.spec.spec_format import JOINT_FORMAT, SPEC_FORMAT
from seadesign.spec.urdf import UrdfRobot, load_urdf_robot
from seadesign.spec.urdf_checks import apply_effort_limits, check_against_urdf, limit_warnings

#: Smallest damping ratio accepted for explicit observer poles.
MIN_OBSERVER_DAMPING = 0.1

#: What a spec with the old ``sensors`` section is told.
RENAMED_SENSORS = (
    "renamed to implementation (the same fields, with velocity: ideal now called measured, plus "
    "max_delay, tolerance and min_decay_rate): one definition of how the controller runs, for "
    "synth, verify and simulate"
)


class Mode(StrEnum):
    """What a joint controls: the link angle (position) or the spring torque (force)."""

    POSITION = "position"
    FORCE = "force"


# --------------------------------------------------------------------------------------------
# The frozen description
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NominalParameters:
    """The five nominal parameters of Eq. (7)."""

    motor_inertia: float
    motor_damping: float
    stiffness: float
    link_inertia: float
    link_damping: float

    NAMES = ("motor_inertia", "motor_damping", "stiffness", "link_inertia", "link_damping")

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """(J_n, b_Jn, k_n, m_n, b_mn), the argument order of the symbolic model."""
        return (
            self.motor_inertia,
            self.motor_damping,
            self.stiffness,
            self.link_inertia,
            self.link_damping,
        )


@dataclass(frozen=True)
class ObserverSpec:
    """Observer poles (always three, conjugate pairs adjacent); ``bandwidth`` if binomial."""

    poles: tuple[complex, complex, complex]
    bandwidth: float | None = None


@dataclass(frozen=True)
class DesignRegion:
    decay_rate: float
    min_damping: float
    max_natural_frequency: float


@dataclass(frozen=True)
class DisturbanceBounds:
    matched: float
    mismatched: float


@dataclass(frozen=True)
class JointSpec:
    name: str
    mode: Mode
    nominal: NominalParameters
    observer: ObserverSpec
    design: DesignRegion
    disturbance_bounds: DisturbanceBounds
    implementation: Implementation
    torque_limit: float = math.inf
    force_regulariser: tuple[float, float] = (0.0, 0.0)  # (Kv N m/rad, Bv N m s/rad)


@dataclass(frozen=True)
class Spec:
    """A validated spec. ``canonical`` is the validated data as canonical JSON (hashed)."""

    name: str
    sample_time: float
    joints: tuple[JointSpec, ...]
    description: str
    canonical: str
    source: str = ""
    scenarios: tuple[Scenario, ...] = ()
    #: The chain of ``robot.urdf`` (None for ``robot.links`` or no robot); its XML travels with
    #: design documents (``document.py``: ``robot_urdf``).
    urdf: UrdfRobot | None = None
    #: What validation filled in or warns of (``urdf_checks``: torque limits from the URDF,
    #: references beyond its joint limits), lines beginning ``note:`` or ``warning:``, for
    #: ``check`` to print.
    notes: tuple[str, ...] = ()
    #: The sample-time rule's problems (``MAX_POLE_SAMPLE_PRODUCT``: a pole the sample time
    #: cannot support) of a spec read with ``defer_rates``: kept here instead of raised because
    #: ``synth --adjust`` resolves them (it chooses slower poles, ``design.adjustment``); every
    #: other use refuses them as bad input (``refuse_rates``: the design stage's
    #: ``models_of``, which check, synth, simulate and sweep go through).
    rate_problems: tuple[Problem, ...] = ()

    @property
    def data(self) -> dict[str, Any]:
        result: dict[str, Any] = json.loads(self.canonical)
        return result

    @property
    def actual_seed(self) -> int:
        """``actual.seed`` (default 0): the seed of the simulated plant's draw from
        ``actual.uncertainty``, and the default seed of simulate's, sweep's and verify's runs."""
        return int((self.data.get("actual") or {}).get("seed", 0))

    @property
    def preview(self) -> int:
        """``implementation.preview`` in samples (0: the controller gets its reference at ``t``
        only)."""
        return preview_samples(self.data, self.sample_time)

    def to_json(self) -> str:
        """The validated spec, defaults filled in, as canonical JSON (what is hashed)."""
        return self.canonical

    def __repr__(self) -> str:
        joints = ", ".join(j.name for j in self.joints)
        return (
            f"<Spec {self.name!r}: {len(self.joints)} joint(s) ({joints}), "
            f"{len(self.scenarios)} scenario(s), sample time {self.sample_time:g} s>"
        )

    @property
    def sha256(self) -> str:
        """Of the canonical data, and of the URDF's XML if the robot is a URDF (the file is
        part of what the spec says)."""
        text = self.canonical
        if self.urdf is not None:
            text += "\n" + self.urdf.text
        return hashlib.sha256(text.encode()).hexdigest()


def canonical_json(data: Any) -> str:
    """Canonical JSON: sorted keys, no spaces, shortest round-trip floats, no NaN."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def load_spec(path: str | Path, *, defer_rates: bool = True) -> Spec:
    """Read, parse and validate a spec file. A file read for a command keeps its sample-time
    problems on the Spec (``Spec.rate_problems``, ``validate_spec``'s ``defer_rates``) unless
    ``defer_rates`` is False: the design stage refuses them, or ``synth --adjust`` resolves
    them."""
    p = Path(path)
    return validate_spec(parse_yaml(read_text(p), str(p)), str(p), defer_rates=defer_rates)


def refuse_rates(spec: Spec) -> None:
    """Raise the spec's deferred sample-time problems (``Spec.rate_problems``), if any."""
    if spec.rate_problems:
        raise SpecError(list(spec.rate_problems), spec.source)


def _poles(data: dict[str, Any]) -> tuple[complex, ...]:
    if "bandwidth" in data:
        g = data["bandwidth"]
        return (complex(-g), complex(-g), complex(-g))
    out: list[complex] = []
    for p in data["poles"]:
        if isinstance(p, dict):
            out += [complex(p["re"], p["im"]), complex(p["re"], -p["im"])]
        else:
            out.append(complex(p))
    return tuple(out)


def validate_spec(
    raw: Any, source: str = "", urdf_text: str | None = None, *, defer_rates: bool = False
) -> Spec:
    """Validate parsed data against the format and the cross-field rules; all problems at once.

    A ``robot.urdf`` path is relative to ``source``'s directory; ``urdf_text`` (the file's
    content, as a design document carries it) is used instead of reading it. With
    ``defer_rates``, a spec whose only problems are poles the sample time cannot support
    (``_check_rate``) is returned with them in ``Spec.rate_problems``; with other problems
    they are all raised at once, as without it."""
    problems: list[Problem] = []
    rates: list[Problem] = []
    if isinstance(raw, dict) and "sensors" in raw:
        problems.append(Problem("sensors", RENAMED_SENSORS))
        raw = {k: v for k, v in raw.items() if k != "sensors"}
    data = SPEC_FORMAT.validate(raw, "", problems)
    if data is INVALID:
        # Cross-field rules still run on the parts that were valid, to report all at once.
        data = None
    joints_data = _valid_joints(raw) if data is None else list(enumerate(data["joints"]))
    sample_time = None
    if data is not None:
        sample_time = data["sample_time"]
    elif (
        isinstance(raw, dict)
        and Number("s", gt=0.0).validate(raw.get("sample_time"), "", []) is not INVALID
    ):
        sample_time = float(raw["sample_time"])

    check_unique(
        [(join(join("joints", i), "name"), j["name"]) for i, j in joints_data if "name" in j],
        problems,
        "joint name",
    )
    for i, j in joints_data:
        _check_joint(i, j, sample_time, problems, rates)
    urdf = None
    notes: list[str] = []
    if data is not None:
        check_simulation(data, len(data["joints"]), problems)
        robot = data.get("robot")
        if robot is not None and "urdf" in robot and "base_link" in robot and "tip_link" in robot:
            names = [j["name"] for j in data["joints"]]
            urdf = load_urdf_robot(robot, names, source, problems, urdf_text)
        if urdf is not None:
            check_against_urdf(data, urdf, problems)
            notes = apply_effort_limits(data, urdf) + limit_warnings(data, urdf)
        T = data["sample_time"]
        check_implementation("implementation", data.get("implementation"), T, problems)
        check_preview(data, T, problems)
        notes += preview_notes(data)
        for i, j in enumerate(data["joints"]):
            check_implementation(
                join(join("joints", i), "implementation"), j.get("implementation"), T, problems
            )
    if problems or (rates and not defer_rates):
        raise SpecError(problems + rates, source)
    assert data is not None
    joints = tuple(
        _joint(j, data.get("implementation"), data["sample_time"]) for j in data["joints"]
    )
    return Spec(
        name=data["name"],
        sample_time=data["sample_time"],
        joints=joints,
        description=data["description"],
        canonical=canonical_json(data),
        source=source,
        scenarios=tuple(scenario(sc) for sc in data.get("scenarios") or []),
        urdf=urdf,
        notes=tuple(notes),
        rate_problems=tuple(rates),
    )


def _valid_joints(raw: Any) -> list[tuple[int, dict[str, Any]]]:
    """The parts of each joint that validate on their own (for cross-field checks on bad files)."""
    if not isinstance(raw, dict) or not isinstance(raw.get("joints"), list):
        return []
    out = []
    for i, j in enumerate(raw["joints"]):
        if not isinstance(j, dict):
            continue
        part: dict[str, Any] = {}
        for key in ("name", "observer", "design"):
            if key in j and key in JOINT_FORMAT.fields:
                v = JOINT_FORMAT.fields[key].validate(j[key], "", [])
                if v is not INVALID:
                    part[key] = v
        out.append((i, part))
    return out


def _check_joint(
    i: int,
    j: dict[str, Any],
    sample_time: float | None,
    problems: list[Problem],
    rates: list[Problem],
) -> None:
    """One joint's cross-field rules: the observer poles' count and damping into ``problems``,
    the sample-time rule on its poles into ``rates`` (``validate_spec``: deferrable)."""
    path = join("joints", i)
    obs = j.get("observer")
    if obs is not None and "poles" in obs:
        n = sum(2 if isinstance(p, dict) else 1 for p in obs["poles"])
        if n != 3:
            problems.append(
                Problem(
                    join(join(path, "observer"), "poles"),
                    f"expected exactly 3 poles (a {{re, im}} pair counts as 2), got {n}",
                )
            )
            obs = None
    if sample_time is None:
        return
    if obs is not None:
        poles = _poles(obs)
        worst = min(-p.real / abs(p) for p in poles)
        if worst < MIN_OBSERVER_DAMPING:
            problems.append(
                Problem(
                    join(join(path, "observer"), "poles"),
                    f"a pole pair has damping ratio {worst:.3g}; need >= {MIN_OBSERVER_DAMPING:g} "
                    "(a lightly damped observer rings on every disturbance change and its error "
                    "bound grows as 1/damping)",
                )
            )
        fastest = max(abs(p) for p in poles)
        key = "bandwidth" if "bandwidth" in obs else "poles"
        check_rate(
            join(join(path, "observer"), key), "the observer pole at", fastest, sample_time, rates
        )
    design = j.get("design")
    if design is not None:
        check_rate(
            join(join(path, "design"), "max_natural_frequency"),
            "a closed-loop natural frequency of",
            design["max_natural_frequency"],
            sample_time,
            rates,
        )


def _joint(j: dict[str, Any], implementation: Any, sample_time: float) -> JointSpec:
    obs = j["observer"]
    poles = _poles(obs)
    impl = resolve(implementation, j.get("implementation"), sample_time, j["design"]["decay_rate"])
    return JointSpec(
        name=j["name"],
        mode=Mode(j["mode"]),
        nominal=NominalParameters(**j["nominal"]),
        observer=ObserverSpec(poles=(poles[0], poles[1], poles[2]), bandwidth=obs.get("bandwidth")),
        design=DesignRegion(**j["design"]),
        disturbance_bounds=DisturbanceBounds(**j["disturbance_bounds"]),
        implementation=impl,
        torque_limit=j.get("torque_limit", math.inf),
        force_regulariser=(
            (j["force_regulariser"]["stiffness"], j["force_regulariser"]["damping"])
            if "force_regulariser" in j
            else (0.0, 0.0)
        ),
    )
