"""Designs for the loop that runs: every joint's design is certified on its sampled loop
(``sampled``), and a joint whose region cannot be met robustly is refused with a diagnosis,
adjusted, or written as fragile, as the caller asks.

Why the region and the observer are scaled together (measured on the bench joints, see
docs/engineering-notes.md): the bound-minimising LMI puts the error poles at the edge of the
region, so the fastest loop the spec allows is the one that breaks under delay and differenced
velocities. Of the three one-parameter families tried - scaling ``max_natural_frequency`` alone,
the observer poles alone, or both by one factor ``s`` - scaling both kept the smallest certified
ultimate bound among the designs that hold (bench_sea: 5.2e-6 rad at s = 0.5, against 1.4e-5
rad for the region alone at 0.26; the observer alone never held). The search scans ``s`` down
from 1 in steps of ``SCALE_RATIO`` (whether a design holds is not monotone in ``s``: too slow a
design loses the required decay rate at the tolerance corners) and bisects the last step.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable
from typing import Any

from seadesign.design.pipeline import Design, JointDesign, design, design_joint, discretise
from seadesign.design.sampled_certificate import SampledCertificate, certify
from seadesign.design.saturation import torque_limit_certificate
from seadesign.errors import DesignError
from seadesign.spec.implementation import Implementation, Tolerance, describe_implementation
from seadesign.spec.spec import Spec, round_down, validate_spec

#: What ``robust_design`` does with a joint whose sampled loop does not hold.
POLICIES = ("refuse", "adjust", "fragile")
#: Scan of the common scale factor: each step multiplies by this; below ``SCALE_MIN`` the joint
#: is declared out of reach (a region 20 times slower than asked is not an adjustment).
SCALE_RATIO = 0.7
SCALE_MIN = 0.05
#: Bisection steps between the last failing and the first holding scale (1 - 0.7 shrinks to
#: ~2 % of the scale).
SCALE_BISECTIONS = 4
#: Significant digits of the adjusted values (rounded down: a value safe to write in a spec).
ADJUST_DIGITS = 3


def sampled_certificate(jd: JointDesign, sample_time: float) -> SampledCertificate:
    """The sampled-loop certificate of a designed joint under its implementation assumptions."""
    j = jd.spec
    dj = discretise(jd, sample_time, j.torque_limit)
    return certify(dj, j.nominal, j.implementation)


def scaled_spec(spec: Spec, index: int, s: float) -> tuple[Spec, dict[str, float]]:
    """``spec`` with joint ``index``'s ``max_natural_frequency`` and observer poles scaled by
    ``s`` (rounded down to ``ADJUST_DIGITS`` digits); returns the spec and the new values."""
    data: dict[str, Any] = copy.deepcopy(spec.data)
    j = data["joints"][index]
    w = round_down(s * j["design"]["max_natural_frequency"], ADJUST_DIGITS)
    j["design"]["max_natural_frequency"] = w
    obs = j["observer"]
    changed = {"design.max_natural_frequency": w}
    if "bandwidth" in obs:
        obs["bandwidth"] = round_down(s * obs["bandwidth"], ADJUST_DIGITS)
        changed["observer.bandwidth"] = obs["bandwidth"]
    else:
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
        obs["poles"] = poles
        changed["observer.fastest_pole"] = max(
            abs(complex(p["re"], p["im"])) if isinstance(p, dict) else abs(float(p)) for p in poles
        )
    return validate_spec(data, spec.source, spec.urdf.text if spec.urdf else None), changed


def _attempt(spec: Spec, index: int, s: float) -> tuple[JointDesign, dict[str, float]] | None:
    """The joint designed at scale ``s`` if its sampled loop holds, else None."""
    try:
        sp, changed = scaled_spec(spec, index, s)
        jd = design_joint(sp, index)
    except DesignError:
        return None
    if jd.sampled is None or not jd.sampled.holds:
        return None
    return jd, changed


def largest_scale(spec: Spec, index: int) -> tuple[float, JointDesign, dict[str, float]] | None:
    """The largest common scale of region and observer (scan, then bisection) whose design
    holds on the sampled loop, with that design; None if none down to ``SCALE_MIN``."""
    failing, s = 1.0, 1.0
    found = None
    while s * SCALE_RATIO >= SCALE_MIN:
        s *= SCALE_RATIO
        found = _attempt(spec, index, s)
        if found is not None:
            break
        failing = s
    if found is None:
        return None
    holding = s
    for _ in range(SCALE_BISECTIONS):
        mid = math.sqrt(holding * failing)
        r = _attempt(spec, index, mid)
        if r is not None:
            holding, found = mid, r
        else:
            failing = mid
    return holding, found[0], found[1]


def _relaxations(jd: JointDesign, sample_time: float) -> list[str]:
    """The single implementation assumptions whose relaxation makes the same design hold."""
    base: Implementation = jd.spec.implementation
    trials = {
        "no delay (max_delay 0)": dataclasses.replace(base, max_delay=0.0),
        "measured velocities": dataclasses.replace(base, velocity="measured"),
        "the nominal actuator (tolerance 0)": dataclasses.replace(
            base, tolerance=Tolerance(0.0, 0.0, 0.0)
        ),
    }
    dj = discretise(jd, sample_time, jd.spec.torque_limit)
    out = []
    for what, impl in trials.items():
        if certify(dj, jd.spec.nominal, impl).holds:
            out.append(what)
    return out


def diagnosis(spec: Spec, index: int, jd: JointDesign, cert: SampledCertificate) -> str:
    """What breaks the joint's sampled loop and what would hold (for the refusal)."""
    impl = jd.spec.implementation
    relax = _relaxations(jd, spec.sample_time)
    text = f"assumed {describe_implementation(impl)}; " + (
        "it would hold with " + " or ".join(relax) + "; "
        if relax
        else "no single assumption relaxed makes it hold; "
    )
    if cert.nominal_zero_delay_radius > cert.limit:
        decay = -math.log(cert.nominal_zero_delay_radius) / cert.sample_time
        return text + (
            f"even without delay on the nominal actuator the loop decays at only {decay:.3g} 1/s "
            f"(min_decay_rate {cert.min_decay_rate:g}): a pole of the design (the observer's or "
            "the region's) is slower than that; make it faster or lower min_decay_rate"
        )
    best = largest_scale(spec, index)
    if best is None:
        text += (
            f"no region down to {SCALE_MIN:g} times design.max_natural_frequency and the "
            "observer bandwidth holds: relax the assumptions (implementation section) or "
            "sample faster"
        )
    else:
        s, _, changed = best
        text += (
            "the largest that holds: "
            + ", ".join(f"{k} {v:g} rad/s" for k, v in changed.items())
            + f" (both scaled by {s:.3g}); `synth --adjust` writes that design, "
            "`--allow-fragile` this one (verify fails it)"
        )
    return text


def robust_design(
    spec: Spec,
    policy: str = "refuse",
    design_fn: Callable[[Spec], Design] = design,
) -> Design:
    """Design every joint and certify its sampled loop. A joint that does not hold is refused
    (``DesignError`` with a diagnosis), adjusted (the largest common scale of its region and
    observer that holds, recorded in ``JointDesign.adjustment``; the returned design's spec is
    the adjusted one) or kept and marked fragile, as ``policy`` says."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    d = design_fn(spec)
    joints = []
    final = spec
    errors: list[DesignError] = []
    for i, designed in enumerate(d.joints):
        try:
            jd, s = _certified(spec, i, designed, policy)
            jd = _torque_covered(jd, policy)
        except DesignError as err:  # every joint's problem at once
            errors.append(err)
            continue
        if s is not None:
            final, _ = scaled_spec(final, i, s)
        joints.append(jd)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise DesignError(
            ", ".join(e.joint for e in errors),
            f"{len(errors)} joints do not hold",
            "\n  ".join(f"joint {e.joint}: {e.message}; {e.diagnosis}" for e in errors),
        )
    return dataclasses.replace(d, spec=final, joints=tuple(joints))


def _torque_covered(jd: JointDesign, policy: str) -> JointDesign:
    """With a torque limit, the ultimate-bound ellipsoid must lie where the feedback torque is
    within it (``saturation``): refused unless the design may be written fragile."""
    syn = jd.synthesis
    tc = torque_limit_certificate(
        syn.K, syn.P, syn.X, jd.model.flat_output_gain, syn.output, jd.spec.torque_limit
    )
    if tc.covers:
        return jd
    if policy == "fragile":
        return dataclasses.replace(jd, fragile=True)
    raise DesignError(
        jd.spec.name,
        f"the certificate does not cover the torque limit: inside the ultimate-bound ellipsoid "
        f"the feedback torque reaches {tc.invariant_set_torque:.4g} N m, above the "
        f"{jd.spec.torque_limit:g} N m limit",
        f"raise torque_limit above {tc.invariant_set_torque:.4g} N m, or lower the "
        "disturbance bounds or the design region (both shrink the ellipsoid)",
    )


def _certified(
    spec: Spec, i: int, designed: JointDesign, policy: str
) -> tuple[JointDesign, float | None]:
    """One joint under the policy: (its design, the scale applied or None)."""
    jd = designed
    cert = jd.sampled if jd.sampled is not None else sampled_certificate(jd, spec.sample_time)
    jd = dataclasses.replace(jd, sampled=cert)
    if cert.holds:
        return jd, None
    if policy == "fragile":
        return dataclasses.replace(jd, fragile=True), None
    if policy == "refuse":
        raise DesignError(
            jd.spec.name,
            "the loop that runs is not stable with margin: " + cert.summary(),
            diagnosis(spec, i, jd, cert),
        )
    best = largest_scale(spec, i)
    if best is None:
        raise DesignError(
            jd.spec.name,
            "the loop that runs is not stable with margin and no slower region holds: "
            + cert.summary(),
            diagnosis(spec, i, jd, cert),
        )
    s, adjusted, changed = best
    note = (
        "adjusted for the loop that runs ("
        + describe_implementation(adjusted.spec.implementation)
        + "): "
        + ", ".join(f"{k} -> {v:g} rad/s" for k, v in changed.items())
        + f" (scaled by {s:.3g}; the spec's values gave {cert.summary()})"
    )
    return dataclasses.replace(adjusted, adjustment=note), s
