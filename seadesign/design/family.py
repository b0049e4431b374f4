"""The family of designs ``synth --adjust`` owns for one joint: its pole region (decay rate,
minimum damping, maximum natural frequency) and the speed of its observer (every observer pole
scaled by one factor), each at most the spec's own value.

A member is a ``Point``; ``at`` writes it into the spec (each value rounded down to
``ADJUST_DIGITS`` significant digits, a value safe to copy into a spec file) and lists what
changed. Values only go down from the spec's: the spec's region and observer are the fastest the
user asked for, and the adjustment is a slowing, never a speeding up. The joint's
``implementation.min_decay_rate``, when the spec leaves it to its default (half the design's
decay rate, ``spec.implementation``), follows the decay rate, and is listed with the changes.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from seadesign.spec.rates import rate_limit, round_down
from seadesign.spec.spec import JointSpec, Spec, validate_spec

#: Significant digits of the adjusted values (rounded down: a value safe to write in a spec).
ADJUST_DIGITS = 3


@dataclass(frozen=True)
class Point:
    """One member of a joint's family."""

    max_natural_frequency: float  # rad/s
    observer_scale: float  # factor on every observer pole (1: the spec's observer)
    decay_rate: float  # rad/s
    min_damping: float


@dataclass(frozen=True)
class Change:
    """A value the adjustment changed, from what to what."""

    field: str  # the joint's field, e.g. ``design.max_natural_frequency``
    before: float
    after: float
    unit: str

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.field} {self.after:g}{unit} (was {self.before:g})"


def observer_speed(j: JointSpec) -> float:
    """The fastest observer pole's magnitude (rad/s)."""
    return max(abs(p) for p in j.observer.poles)


def origin(j: JointSpec) -> Point:
    """The spec's own values."""
    d = j.design
    return Point(d.max_natural_frequency, 1.0, d.decay_rate, d.min_damping)


def ceiling(spec: Spec, index: int) -> Point:
    """The spec's values, each pole brought down to what the sample time supports
    (``spec.rates``): the fastest member of the family."""
    j = spec.joints[index]
    top = rate_limit(spec.sample_time)
    o = origin(j)
    return Point(
        min(o.max_natural_frequency, top),
        min(1.0, top / observer_speed(j)),
        o.decay_rate,
        o.min_damping,
    )


def _scaled_observer(obs: dict[str, Any], s: float) -> dict[str, Any]:
    """The observer section with every pole scaled by ``s`` (rounded down)."""
    if "bandwidth" in obs:
        return {"bandwidth": round_down(s * obs["bandwidth"], ADJUST_DIGITS)}
    poles: list[Any] = []
    for p in obs["poles"]:
        if isinstance(p, dict):
            poles.append(
                {
                    "re": -round_down(-s * p["re"], ADJUST_DIGITS),
                    "im": round_down(s * p["im"], ADJUST_DIGITS),
                }
            )
        else:
            poles.append(-round_down(-s * p, ADJUST_DIGITS))
    return {"poles": poles}


def _written(value: float, current: float) -> float:
    """A value as the spec receives it: the spec's own unchanged, else rounded down."""
    return (
        current if math.isclose(value, current, rel_tol=1e-12) else round_down(value, ADJUST_DIGITS)
    )


def written(j: JointSpec, point: Point) -> tuple[float, float, float, float]:
    """``point``'s values as joint ``j``'s spec receives them (equal values, equal designs):
    natural frequency, observer scale (1: unchanged), decay rate, damping."""
    d = j.design
    s = point.observer_scale
    return (
        _written(point.max_natural_frequency, d.max_natural_frequency),
        1.0 if math.isclose(s, 1.0, rel_tol=1e-12) else s,
        _written(point.decay_rate, d.decay_rate),
        _written(point.min_damping, d.min_damping),
    )


def at(spec: Spec, index: int, point: Point) -> tuple[Spec, tuple[Change, ...]]:
    """``spec`` with joint ``index`` at ``point`` (every other joint as it was, its deferred
    sample-time problems kept), and what changed against ``spec``."""
    w, s, alpha, zeta = written(spec.joints[index], point)
    data: dict[str, Any] = copy.deepcopy(spec.data)
    j = data["joints"][index]
    j["design"].update(decay_rate=alpha, min_damping=zeta, max_natural_frequency=w)
    if s != 1.0:
        j["observer"] = _scaled_observer(j["observer"], s)
    out = validate_spec(data, spec.source, spec.urdf.text if spec.urdf else None, defer_rates=True)
    return out, changes(spec.joints[index], out.joints[index])


def changes(before: JointSpec, after: JointSpec) -> tuple[Change, ...]:
    """What differs between two versions of a joint among the values the family owns."""
    b, a = before.design, after.design
    out = []
    if a.max_natural_frequency != b.max_natural_frequency:
        out.append(
            Change(
                "design.max_natural_frequency",
                b.max_natural_frequency,
                a.max_natural_frequency,
                "rad/s",
            )
        )
    if after.observer.poles != before.observer.poles:
        name = (
            "observer.bandwidth"
            if after.observer.bandwidth is not None
            else "observer.poles (the fastest)"
        )
        out.append(Change(name, observer_speed(before), observer_speed(after), "rad/s"))
    if a.decay_rate != b.decay_rate:
        out.append(Change("design.decay_rate", b.decay_rate, a.decay_rate, "rad/s"))
    if a.min_damping != b.min_damping:
        out.append(Change("design.min_damping", b.min_damping, a.min_damping, ""))
    md_b, md_a = before.implementation.min_decay_rate, after.implementation.min_decay_rate
    if md_a != md_b:
        out.append(
            Change(
                "implementation.min_decay_rate (default: half the decay rate)", md_b, md_a, "1/s"
            )
        )
    return tuple(out)
