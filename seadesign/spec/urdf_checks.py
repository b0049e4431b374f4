"""Rules between a spec and the URDF its ``robot.urdf`` names, checked once the chain is
loaded (``seadesign.spec.urdf``): where payloads sit, whether contact is possible, what the
URDF's ``<limit>`` says about torques and positions.

* A payload ``position`` along a link of zero length (the tip link at the last joint's origin)
  is refused: there is no direction to measure it along; ``offset`` places it.
* A ball on an arm that does not move in the x-z plane of contact (some joint axis not along the
  world's y) is refused at ``scenarios[i].ball``: the tip would leave the plane the contact model
  lives in (the docstring of ``seadesign.spec.urdf``).
* A joint without ``torque_limit`` gets the URDF's ``<limit effort>`` (when > 0) as its motor
  torque saturation, and a note says so: a URDF's effort is the joint's torque rating, the
  natural saturation of the drive behind it.
* A position reference that leaves the URDF's ``<limit lower/upper>`` is a **warning**, not a
  refusal: the simulated plants have no joint stops (the runs stay meaningful as models), and
  public files often carry placeholder limits (``lower >= upper`` is read as no limits at all,
  ``urdf_tree.JointLimit``); the user is told which reference leaves which range.
"""

from __future__ import annotations

from typing import Any

from seadesign.errors import Problem
from seadesign.spec.schema import join
from seadesign.spec.urdf import UrdfRobot


def check_against_urdf(data: dict[str, Any], urdf: UrdfRobot, problems: list[Problem]) -> None:
    """The refusals of the module docstring (payload positions on zero-length links, contact on
    a non-planar arm)."""
    for i, sc in enumerate(data.get("scenarios") or []):
        path = join("scenarios", i)
        for k, pl in enumerate(sc["payloads"]):
            link = pl["link"]
            if link < urdf.n and urdf.lengths[link] == 0.0 and pl.get("position", 0.0) > 0.0:
                problems.append(
                    Problem(
                        join(join(join(path, "payloads"), k), "position"),
                        f"link {link} ({urdf.child_links[link]!r}, moved by joint "
                        f"{urdf.joints[link]!r}) has zero length: its next joint or the tip "
                        "sits at its joint's origin; place the payload with offset: [x, y, z] "
                        "(m, in the link's frame)",
                    )
                )
        if sc.get("ball") is not None and not urdf.planar:
            problems.append(
                Problem(
                    join(path, "ball"),
                    f"contact needs an arm that moves in the world's x-z plane (every joint axis "
                    f"along y); the chain of {urdf.path} moves out of it (joints "
                    f"{', '.join(urdf.joints)}): its tip would leave the plane of contact",
                )
            )


def apply_effort_limits(data: dict[str, Any], urdf: UrdfRobot) -> list[str]:
    """Set ``torque_limit`` from the URDF's ``<limit effort>`` on every joint that has none;
    the notes saying so."""
    notes = []
    for j, limit in zip(data["joints"], urdf.limits, strict=True):
        if "torque_limit" not in j and limit.effort is not None:
            j["torque_limit"] = limit.effort
            notes.append(
                f"note: joint {j['name']}: torque_limit {limit.effort:g} N m from the URDF's "
                "<limit effort> (the spec gives none)"
            )
    return notes


def _reference_range(ref: dict[str, Any]) -> tuple[float, float] | None:
    """The smallest and largest value of an absolute reference (None for a relative one)."""
    if ref.get("relative"):
        return None
    if ref["type"] == "step":
        values = [s["value"] for s in ref["steps"]]
        if ref.get("start") is not None:
            values.append(ref["start"])
        return (min(values), max(values)) if values else None
    if ref["type"] == "sine":
        c, a = ref.get("offset", 0.0), abs(ref["amplitude"])
        return (c - a, c + a)
    value = ref.get("value")
    return None if value is None else (value, value)


def limit_warnings(data: dict[str, Any], urdf: UrdfRobot) -> list[str]:
    """A warning per position reference (and initial angle) that leaves its joint's URDF
    ``<limit lower/upper>``."""
    out = []
    for i, sc in enumerate(data.get("scenarios") or []):
        for k, (j, limit) in enumerate(zip(data["joints"], urdf.limits, strict=True)):
            if limit.lower is None or limit.upper is None:
                continue
            if (sc.get("mode") or j["mode"]) != "position":
                continue
            refs = sc["references"]
            span = _reference_range(refs[k]) if k < len(refs) else None
            initial = sc.get("initial")
            if initial is not None and k < len(initial):
                lo, hi = span or (initial[k], initial[k])
                span = (min(lo, initial[k]), max(hi, initial[k]))
            if span is not None and (span[0] < limit.lower or span[1] > limit.upper):
                out.append(
                    f"warning: scenarios[{i}] ({sc['name']}): joint {j['name']}'s reference spans "
                    f"[{span[0]:g}, {span[1]:g}] rad, outside the URDF's limits "
                    f"[{limit.lower:g}, {limit.upper:g}] (the simulated plant has no stops)"
                )
    return out
