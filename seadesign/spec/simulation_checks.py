"""The cross-field rules of a spec's simulation sections (robot, actual plant, scenarios): what
the format alone cannot say, checked on data that passed it, every problem with its field path.
"""

from __future__ import annotations

from typing import Any

from seadesign.errors import Problem
from seadesign.spec.scenarios import DEFAULT_TRANSITION
from seadesign.spec.schema import join
from seadesign.spec.urdf import check_robot_keys

#: The fields a reference of each type needs, and the fields it may have.
_REQUIRED_BY_TYPE = {"step": ("steps",), "sine": ("amplitude", "frequency"), "constant": ()}
_ALLOWED_BY_TYPE = {
    "step": {"type", "relative", "start", "steps", "transition"},
    "sine": {"type", "relative", "amplitude", "frequency", "offset", "phase"},
    "constant": {"type", "relative", "value"},
}


def check_simulation(data: dict[str, Any], n_joints: int, problems: list[Problem]) -> None:
    """Cross-field rules of the simulation sections (on data that passed the format)."""
    robot = data.get("robot")
    if robot is not None:
        check_robot_keys(robot, problems)
    if robot is not None and "links" in robot and len(robot["links"]) != n_joints:
        problems.append(
            Problem(
                "robot.links",
                f"expected one link per joint ({n_joints}), got {len(robot['links'])}",
            )
        )
    actual = data.get("actual")
    if actual is not None and "joints" in actual and len(actual["joints"]) != n_joints:
        problems.append(
            Problem(
                "actual.joints",
                f"expected one entry per joint ({n_joints}), got {len(actual['joints'])}",
            )
        )
    if actual is not None and robot is not None:
        for i, j in enumerate(actual.get("joints", [])):
            if "link_inertia" in j:
                problems.append(
                    Problem(
                        join(join("actual.joints", i), "link_inertia"),
                        "not allowed with a robot section: the links define the inertia",
                    )
                )
    names = []
    for i, sc in enumerate(data.get("scenarios") or []):
        path = join("scenarios", i)
        names.append((join(path, "name"), sc["name"]))
        _check_scenario(
            path,
            sc,
            n_joints,
            robot is not None,
            data["sample_time"],
            problems,
            tuple(j["name"] for j in data["joints"]),
        )
    _check_payload_places(data, problems)
    seen: dict[str, str] = {}
    for p, name in names:
        if name in seen:
            problems.append(Problem(p, f"duplicate scenario name {name!r} (first at {seen[name]})"))
        seen.setdefault(name, p)


def _check_payload_places(data: dict[str, Any], problems: list[Problem]) -> None:
    """A payload is placed by ``position`` (along its link) or ``offset`` (in its link's frame,
    a URDF arm's only), or both; neither is a problem."""
    robot = data.get("robot") or {}
    for i, sc in enumerate(data.get("scenarios") or []):
        for k, pl in enumerate(sc["payloads"]):
            pp = join(join(join("scenarios", i), "payloads"), k)
            if "position" not in pl and "offset" not in pl:
                problems.append(
                    Problem(join(pp, "position"), "give position (m along the link) or offset")
                )
            if "offset" in pl and "links" in robot:
                problems.append(
                    Problem(
                        join(pp, "offset"),
                        "only on a robot.urdf arm (a planar link's payload sits at position)",
                    )
                )


def _check_scenario(
    path: str,
    sc: dict[str, Any],
    n: int,
    has_robot: bool,
    sample_time: float,
    problems: list[Problem],
    joint_names: tuple[str, ...] = (),
) -> None:
    """Rules of scenario ``sc`` at ``path``: its times, one reference (and initial angle) per
    joint, the references' own rules, and those of ``_check_rest``."""
    if sc["settle"] >= sc["duration"]:
        problems.append(
            Problem(
                join(path, "settle"),
                f"must be < duration ({sc['duration']:g} s), got {sc['settle']:g}",
            )
        )
    if sc["duration"] < 10 * sample_time:
        problems.append(Problem(join(path, "duration"), "must cover at least 10 samples"))
    if len(sc["references"]) != n:
        problems.append(
            Problem(
                join(path, "references"),
                f"expected one per joint ({n}), got {len(sc['references'])}",
            )
        )
    if sc.get("initial") is not None and len(sc["initial"]) != n:
        problems.append(
            Problem(
                join(path, "initial"), f"expected one per joint ({n}), got {len(sc['initial'])}"
            )
        )
    for i, ref in enumerate(sc["references"]):
        _check_reference(join(join(path, "references"), i), ref, sc, sample_time, problems)
    if sc.get("contact_force") is not None:
        _check_reference(
            join(path, "contact_force"), sc["contact_force"], sc, sample_time, problems
        )
        if sc.get("ball") is None:
            problems.append(
                Problem(join(path, "contact_force"), "a contact force reference needs a ball")
            )
    _check_rest(path, sc, n, has_robot, problems, joint_names)


def _check_reference(
    rp: str, ref: dict[str, Any], sc: dict[str, Any], sample_time: float, problems: list[Problem]
) -> None:
    """Rules of one reference (a joint's or the contact force's) at path ``rp``."""
    kind = ref["type"]
    for key in _REQUIRED_BY_TYPE[kind]:
        if key not in ref:
            problems.append(Problem(join(rp, key), f"required for type {kind}"))
    for key in sorted(set(ref) - _ALLOWED_BY_TYPE[kind]):
        problems.append(Problem(join(rp, key), f"not a field of type {kind}"))
    if kind == "step" and "steps" in ref:
        times = [s["time"] for s in ref["steps"]]
        tr = ref.get("transition", DEFAULT_TRANSITION)
        for k in range(1, len(times)):
            if times[k] < times[k - 1] + tr:
                problems.append(
                    Problem(
                        join(join(join(rp, "steps"), k), "time"),
                        "steps must be in time order and at least one transition apart "
                        f"(previous at {times[k - 1]:g} s, transition {tr:g} s)",
                    )
                )
        if times and times[-1] + tr > sc["duration"]:
            problems.append(
                Problem(
                    join(join(join(rp, "steps"), len(times) - 1), "time"),
                    "the last transition must end within the duration",
                )
            )
    if kind == "sine" and "frequency" in ref and ref["frequency"] * sample_time > 0.05:
        problems.append(
            Problem(
                join(rp, "frequency"),
                "must be at most 1/20 of the sample "
                f"rate ({0.05 / sample_time:g} Hz), got {ref['frequency']:g}",
            )
        )


def _check_rest(
    path: str,
    sc: dict[str, Any],
    n: int,
    has_robot: bool,
    problems: list[Problem],
    joint_names: tuple[str, ...],
) -> None:
    """Rules of a scenario's payloads, requirements and ball (these need a robot section)."""
    for i, pl in enumerate(sc["payloads"]):
        pp = join(join(path, "payloads"), i)
        if not has_robot:
            problems.append(Problem(pp, "payloads need a robot section"))
            break
        if pl["link"] >= n:
            problems.append(
                Problem(join(pp, "link"), f"must be < {n} (number of links), got {pl['link']}")
            )
        if pl["time"] >= sc["duration"]:
            problems.append(Problem(join(pp, "time"), "must be within the duration"))
    for i, req in enumerate(sc.get("requirements") or []):
        at = join(join(path, "requirements"), i)
        if "min_yield" in req and len(req) == 2:  # the joint and the yield: no limit
            problems.append(Problem(join(at, "min_yield"), "needs a limit (max_error, ...)"))
        if req["joint"] not in joint_names:
            known = ", ".join(joint_names)
            problems.append(
                Problem(join(at, "joint"), f"unknown joint {req['joint']!r} (joints: {known})")
            )
    if sc.get("ball") is not None and not has_robot:
        problems.append(Problem(join(path, "ball"), "contact needs a robot section"))
