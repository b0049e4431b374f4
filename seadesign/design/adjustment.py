"""Designs for the loop that runs: every joint's design is judged against the constraints of
the loop that runs (``acceptance``: the sampled certificate, the torque limit's coverage and
the noise torque; for an adjusted one also the sample-time rule, the model's conditioning and
the region), and a joint that fails is refused with a diagnosis, adjusted, or written as
fragile, as the caller asks (``POLICIES``):

* ``refuse`` (plain synth): ``DesignError`` naming what fails, the single implementation
  assumption whose relaxation would let this design hold (``relaxation``), and what
  ``--adjust`` would write (``family_search``), or that nothing in its family holds, what the
  closest member fails and the assumption whose relaxation would make it hold;
* ``adjust``: the member the search chooses (its docstring states what it chooses), recorded
  in ``JointDesign.adjustment`` (every value changed, from what to what, the constraint that
  bound it and what the spec's values gave); the returned design's spec is the adjusted one.
  Poles the sample time cannot support (``Spec.rate_problems``) are brought within it first;
* ``fragile``: the design kept and marked (verify fails it).

A problem that only an adjusted member has (an ill-conditioned model at its natural frequency,
a region that cannot be met) is a verdict of the search, reported with the design failure
(exit 1), never as bad input in the user's spec; the user's own values are still judged as
input (exit 2).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable

from seadesign.design.acceptance import Verdict, evaluate, judge
from seadesign.design.family import Change, Point, at, ceiling, changes, origin
from seadesign.design.family_search import SCALE_MIN, SearchResult, search
from seadesign.design.model import models_of
from seadesign.design.pipeline import Design, JointDesign, design, discretise
from seadesign.design.relaxation import relaxations
from seadesign.design.sampled_certificate import SampledCertificate, certify
from seadesign.errors import DesignError, ModelError, Problem, SpecError
from seadesign.spec.implementation import describe_implementation
from seadesign.spec.spec import Spec

#: What ``robust_design`` does with a joint whose design does not meet the constraints.
POLICIES = ("refuse", "adjust", "fragile")
#: Searches remembered per process (a refusal's diagnosis and ``--adjust`` on the same spec,
#: as the tests run them, search once).
SEARCHES_KEPT = 16
_SEARCHES: dict[tuple[str, str, int], SearchResult] = {}


def sampled_certificate(jd: JointDesign, sample_time: float) -> SampledCertificate:
    """The sampled-loop certificate of a designed joint under its implementation assumptions."""
    j = jd.spec
    dj = discretise(jd, sample_time, j.torque_limit)
    return certify(dj, j.nominal, j.implementation)


def adjusted(spec: Spec, index: int, first: Verdict | None = None) -> SearchResult:
    """The search of joint ``index``'s family (``family_search``), once per spec and joint;
    ``first``: the verdict on the spec's own values, if judged already."""
    key = (spec.sha256, spec.source, index)
    if key not in _SEARCHES:
        known = ((ceiling(spec, index), first),) if first is not None else ()
        if len(_SEARCHES) >= SEARCHES_KEPT:
            _SEARCHES.pop(next(iter(_SEARCHES)))
        _SEARCHES[key] = search(spec, index, known)
    return _SEARCHES[key]


def robust_design(
    spec: Spec,
    policy: str = "refuse",
    design_fn: Callable[[Spec], Design] = design,
) -> Design:
    """Design every joint and judge it (module docstring). A joint that fails is refused
    (``DesignError`` with a diagnosis; every failing joint at once), adjusted or kept and
    marked fragile, as ``policy`` says. Poles the sample time cannot support are refused as
    bad input (``SpecError``) unless adjusted."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if spec.rate_problems and policy != "adjust":
        raise _rate_refusal(spec, policy)
    start = _within_rates(spec)
    verdicts, timings = _first_pass(spec, start, policy, design_fn)
    joints: list[JointDesign] = []
    final = start
    errors: list[DesignError] = []
    for i, v in enumerate(verdicts):
        try:
            jd, point = _resolved(spec, start, i, v, policy)
        except DesignError as err:  # every joint's problem at once
            errors.append(err)
            continue
        if point is not None:
            final = at(final, i, point)[0]
        joints.append(jd)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise DesignError(
            ", ".join(e.joint for e in errors),
            f"{len(errors)} joints do not hold",
            "\n  ".join(f"joint {e.joint}: {e.message}; {e.diagnosis}" for e in errors),
        )
    return Design(spec=final, joints=tuple(joints), timings=timings)


def _capped(spec: Spec) -> list[int]:
    """The joints with a pole the sample time cannot support."""
    return [i for i, j in enumerate(spec.joints) if ceiling(spec, i) != origin(j)]


def _within_rates(spec: Spec) -> Spec:
    """``spec`` with every pole within what the sample time supports (``family.ceiling``).
    The user's own values are judged first: an ill-conditioned model at the spec's natural
    frequency is bad input (``ModelError``, with the sample-time problems)."""
    if not spec.rate_problems:
        return spec
    try:
        models_of(dataclasses.replace(spec, rate_problems=()))
    except ModelError as err:
        raise SpecError([*spec.rate_problems, *err.problems], spec.source) from None
    out = spec
    for i in _capped(spec):
        out = at(out, i, ceiling(out, i))[0]
    return out


def _first_pass(
    spec: Spec, start: Spec, policy: str, design_fn: Callable[[Spec], Design]
) -> tuple[list[Verdict], dict[str, float]]:
    """Every joint designed from ``start`` and judged. A region that cannot be met is refused
    as before unless adjusting: then, like a model that cannot be trusted at a natural
    frequency the sample-time rule lowered, each joint is judged on its own."""
    try:
        d = design_fn(start)
    except DesignError as err:
        if policy == "adjust":
            return [evaluate(start, i) for i in range(len(start.joints))], {}
        raise _region_refusal(start, err) from None
    except ModelError:
        if start is spec:
            raise
        return [evaluate(start, i) for i in range(len(start.joints))], {}
    return [judge(jd) for jd in d.joints], d.timings


def _resolved(
    spec: Spec, start: Spec, i: int, v: Verdict, policy: str
) -> tuple[JointDesign, Point | None]:
    """One joint under the policy: its design (adjusted, or marked fragile) and the member of
    its family it was adjusted to (None: ``start``'s own), or DesignError."""
    name = start.joints[i].name
    if v.accepted:
        assert v.design is not None
        capped = changes(spec.joints[i], start.joints[i])
        if not capped:
            return v.design, None
        note = _note(v.design, capped, _RATE_BOUND, "")
        return dataclasses.replace(v.design, adjustment=note), None
    if policy == "fragile" and v.design is not None:
        return dataclasses.replace(v.design, fragile=True), None
    if policy != "adjust":
        raise DesignError(name, v.detail, diagnosis(start, i, v))
    result = adjusted(start, i, v)
    if result.adjusted is None:
        raise DesignError(
            name,
            f"no design in --adjust's family holds; the spec's values: {v.detail}",
            _nothing_holds(start, i, result),
        )
    a = result.adjusted
    assert a.verdict.design is not None
    jd = a.verdict.design
    before = changes(spec.joints[i], jd.spec)
    return dataclasses.replace(jd, adjustment=_note(jd, before, a.bound_by, v.detail)), a.point


#: What bounds a pole brought within the sample-time rule.
_RATE_BOUND = ("the sample-time rule (|pole| * sample_time <= 0.5)",)


def _note(jd: JointDesign, what: tuple[Change, ...], bound_by: tuple[str, ...], was: str) -> str:
    """The adjustment's record: the assumptions, every value changed, what bound it, the
    certified ultimate bound, and what the spec's values gave."""
    return (
        f"adjusted for the loop that runs ({describe_implementation(jd.spec.implementation)}): "
        + ", ".join(str(c) for c in what)
        + "; bound by "
        + "; ".join(bound_by)
        + f"; certified ultimate bound {jd.synthesis.output_bound:.3g} {jd.output_unit}"
        + (f"; the spec's values gave: {was}" if was else "")
    )


def _choice(spec: Spec, index: int, first: Verdict | None, user: Spec | None = None) -> str:
    """What ``--adjust`` would write for joint ``index`` of ``spec`` (for a refusal), the
    values changed from ``user``'s (the spec as written, if ``spec`` has poles brought within
    the sample-time rule)."""
    result = adjusted(spec, index, first)
    a = result.adjusted
    if a is None:
        return "`synth --adjust` finds no design either: " + _nothing_holds(spec, index, result)
    assert a.verdict.design is not None
    jd = a.verdict.design
    what = changes((user or spec).joints[index], jd.spec)
    return (
        "`synth --adjust` would write "
        + ", ".join(str(c) for c in what)
        + f" (certified ultimate bound {jd.synthesis.output_bound:.3g} {jd.output_unit}; bound by "
        + "; ".join(a.bound_by)
        + ")"
    )


def _nothing_holds(spec: Spec, index: int, result: SearchResult) -> str:
    """Why the family holds nothing: what its members failed, the closest one's verdict and
    the assumption whose relaxation would let it hold."""
    counts: dict[str, int] = {}
    for _, v in result.trail:
        counts[v.constraint] = counts.get(v.constraint, 0) + 1
    text = (
        f"searched {len(result.trail)} members (region and observer down to {SCALE_MIN:g} "
        "times the spec's, the decay rate down to a quarter): they fail "
        + ", ".join(f"{k} ({n})" for k, n in counts.items())
    )
    if result.nearest is None:
        return text
    p, v = result.nearest
    values = ", ".join(str(c) for c in at(spec, index, p)[1]) or "the spec's values"
    relax = relaxations(v, spec.sample_time)
    return (
        text
        + f"; the closest, {values}, fails {v.constraint}: {v.detail}; "
        + ("it would hold with " + " or ".join(relax) if relax else _NO_RELAXATION[v.constraint])
    )


#: What a refusal says when no single relaxation lets the closest member hold.
_NO_RELAXATION = {
    "rate": "sample faster",
    "conditioning": "the joint's parameters are far from what the design is well posed for",
    "region": "the pole region cannot be met: lower the decay rate or the damping",
    "sampled": (
        "no single assumption relaxed alone makes it hold (no delay, measured velocities, a "
        "faster velocity filter, the nominal actuator): sample faster, or relax more than one"
    ),
    "coverage": "raise the torque limit or lower the disturbance bounds",
    "noise": "more encoder bits, less angle noise or a higher torque limit",
    "tracking": (
        "whatever the encoders its loop is too slow for the running bench's sine or does not "
        "come back from the torque limit: sample faster, shorten the delay, or raise the limit"
    ),
}


def diagnosis(spec: Spec, index: int, v: Verdict) -> str:
    """What breaks joint ``index``'s design and the way out (for the refusal)."""
    jd = v.design
    impl = spec.joints[index].implementation
    text = f"assumed {describe_implementation(impl)}; "
    relax = relaxations(v, spec.sample_time)
    if relax:
        text += "it would hold with " + " or ".join(relax) + "; "
    cert = jd.sampled if jd is not None else None
    if v.constraint == "sampled" and cert is not None:
        text += _zero_delay(cert)
    return text + _choice(spec, index, v) + "; `--allow-fragile` writes this one (verify fails it)"


def _zero_delay(cert: SampledCertificate) -> str:
    """What the nominal loop without delay says of a sampled loop that fails (empty if it
    holds there: the delay and the tolerances break it)."""
    r0 = cert.nominal_zero_delay_radius
    if r0 >= 1.0:
        return (
            "even without delay on the nominal actuator the loop diverges (spectral radius "
            f"{r0:.6g}): the design is too fast for the sampling and the velocity estimate; "
        )
    if r0 > cert.limit:
        return (
            "even without delay on the nominal actuator the loop decays slower than "
            f"min_decay_rate {cert.min_decay_rate:g} 1/s: a pole of the design (the observer's "
            "or the region's) is slower than that; "
        )
    return ""


def _region_refusal(spec: Spec, err: DesignError) -> DesignError:
    """A region that cannot be met, with what ``--adjust`` would write instead."""
    index = next((i for i, j in enumerate(spec.joints) if j.name == err.joint), None)
    if index is None:
        return err
    more = _choice(spec, index, None)
    return DesignError(
        err.joint, err.message, (err.diagnosis + "; " if err.diagnosis else "") + more
    )


def _rate_refusal(spec: Spec, policy: str) -> SpecError:
    """The sample-time problems as bad input; plain synth adds what ``--adjust`` would write."""
    if policy != "refuse":
        return SpecError(list(spec.rate_problems), spec.source)
    start = _within_rates(spec)
    out = []
    for p in spec.rate_problems:
        m = re.match(r"joints\[(\d+)\]", p.path)
        more = f"; {_choice(start, int(m[1]), None, spec)}" if m else ""
        out.append(Problem(p.path, p.message + more))
    return SpecError(out, spec.source)
