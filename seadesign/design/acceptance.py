"""What a joint's design must meet to be written: the constraints of the loop that runs.

In the order they are judged (the cheap ones first; the first that fails is the verdict):

* ``rate``: every pole within what the sample time supports (``spec.rates``);
* ``conditioning``: the joint's model trustworthy at the design's natural frequency
  (``model.joint_model``);
* ``region``: the pole region met by a re-checked certificate (``synthesis``) and the nominal
  continuous loop stable (``pipeline``);
* ``sampled``: the sampled-loop certificate over the delays and the tolerance box
  (``sampled_certificate``);
* ``coverage``: with a torque limit, the ultimate-bound ellipsoid where the feedback torque is
  within it (``saturation``);
* ``noise``: with a torque limit, ``NOISE_SIGMAS`` standard deviations of the torque the angle
  measurements' errors command within it (``loop_performance.torque_noise``: else the drive
  saturates on noise alone, which verify's ``running[...]`` fails);
* ``tracking``: position joints, the error verify's running bench leaves at the end of its
  phases (its references through the sampled loop with the torque clipped, plus
  ``NOISE_SIGMAS`` standard deviations of the measurement errors' share) within what the
  bench allows, at the certificate's worst corner and delay (``running_bench``): a loop slowed
  too far, or one that a small drive's saturation sends into a limit cycle, fails it.

Plain synth refuses a design that fails one of them (``--allow-fragile`` writes it, marked);
``synth --adjust`` searches its family (``family``) for one that meets all.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from seadesign.design.model import joint_model
from seadesign.design.pipeline import NOISE_SIGMAS, JointDesign, design_joint, discretise
from seadesign.design.running_bench import position_bench
from seadesign.design.saturation import torque_limit_certificate
from seadesign.errors import DesignError, ModelError, SpecError
from seadesign.spec.rates import MAX_POLE_SAMPLE_PRODUCT
from seadesign.spec.spec import Mode, Spec

#: The constraints, in the order they are judged.
CONSTRAINTS = ("rate", "conditioning", "region", "sampled", "coverage", "noise", "tracking")


@dataclass(frozen=True)
class Verdict:
    """A joint's design judged: the first constraint it fails ("" if none) and why."""

    constraint: str
    detail: str
    design: JointDesign | None = None
    #: ``sampled``: the loop is stable everywhere but decays slower than required (rather
    #: than diverging somewhere): a slower design would decay slower still, the direction a
    #: search stops at (``family_search``).
    too_slow: bool = False
    #: How near the failed constraint is to holding (1 at its limit, less further from it):
    #: the decay kept over the decay required, the limit over the torque or error.
    closeness: float = -math.inf
    #: Judged by a screening design (``evaluate``'s ``screen``), not the one synth writes.
    screened: bool = False

    @property
    def accepted(self) -> bool:
        return self.constraint == ""

    @property
    def bound(self) -> float:
        """The certified ultimate bound (inf without a design)."""
        return self.design.synthesis.output_bound if self.design is not None else math.inf


def judge(jd: JointDesign) -> Verdict:
    """The constraints of a designed joint (sampled, coverage, noise, tracking)."""
    j = jd.spec
    cert = jd.sampled
    if cert is None or not cert.holds:
        slow = cert is not None and cert.worst_radius < 1.0
        summary = cert.summary() if cert is not None else "not certified"
        near = cert.worst_decay_rate / cert.min_decay_rate if cert is not None else -math.inf
        return Verdict(
            "sampled", "the loop that runs is not stable with margin: " + summary, jd, slow, near
        )
    if math.isfinite(j.torque_limit):
        syn = jd.synthesis
        tc = torque_limit_certificate(
            syn.K, syn.P, syn.X, jd.model.flat_output_gain, syn.output, j.torque_limit
        )
        if not tc.covers:
            return Verdict(
                "coverage",
                "the certificate does not cover the torque limit: inside the ultimate-bound "
                f"ellipsoid the feedback torque reaches {tc.invariant_set_torque:.4g} N m, above "
                f"the {j.torque_limit:g} N m limit",
                jd,
                closeness=j.torque_limit / tc.invariant_set_torque,
            )
        if NOISE_SIGMAS * jd.torque_noise > j.torque_limit:
            impl = j.implementation
            return Verdict(
                "noise",
                f"the angle measurements' errors ({impl.encoder_bits}-bit encoders, noise "
                f"{impl.motor_angle_noise:g}/{impl.link_angle_noise:g} rad) command "
                f"{jd.torque_noise:.3g} N m rms of torque: {NOISE_SIGMAS:g} sigma exceeds the "
                f"{j.torque_limit:g} N m limit (the drive saturates on noise)",
                jd,
                closeness=j.torque_limit / (NOISE_SIGMAS * jd.torque_noise),
            )
    if j.mode is Mode.POSITION:
        bench = position_bench(
            discretise(jd, cert.sample_time, j.torque_limit),
            cert.worst_parameters,
            cert.worst_delay,
            j.implementation,
        )
        if bench.error(NOISE_SIGMAS) > bench.limit:
            near = bench.limit / bench.error(NOISE_SIGMAS)
            return Verdict("tracking", bench.summary(NOISE_SIGMAS), jd, closeness=near)
    return Verdict("", "", jd)


#: A screening design (``evaluate``'s ``screen``) that fails a constraint continuous in the
#: gains by more than this (its closeness below it) is judged failed; nearer the limit, and for
#: the running bench (whether a saturated loop comes back is not continuous in them: measured,
#: a screening design limit-cycled where the full one did not), the full design judges.
SCREEN_CLOSENESS = 0.8
SCREENED = ("sampled", "coverage", "noise")


def evaluate(spec: Spec, index: int, screen: bool = False) -> Verdict:
    """Design joint ``index`` of ``spec`` and judge it against every constraint. With
    ``screen``, a design with the coarser line search (``synthesis.SCREENING``) judges first,
    and only a member it does not fail by far is designed and judged again in full: a member
    accepted is always the full design, the one synth writes."""
    if screen:
        v = _evaluate(spec, index, True)
        if v.constraint in SCREENED and v.closeness < SCREEN_CLOSENESS:
            return dataclasses.replace(v, screened=True)
    return _evaluate(spec, index, False)


def _evaluate(spec: Spec, index: int, screening: bool) -> Verdict:
    j = spec.joints[index]
    T = spec.sample_time
    fastest = max(j.design.max_natural_frequency, *(abs(p) for p in j.observer.poles))
    if fastest * T > MAX_POLE_SAMPLE_PRODUCT:
        return Verdict(
            "rate", f"a pole at {fastest:g} rad/s is beyond what sample_time {T:g} s supports"
        )
    try:
        joint_model(j.nominal, j.design.max_natural_frequency)
    except ModelError as err:
        return Verdict("conditioning", err.problems[0].message)
    if j.design.decay_rate >= j.design.max_natural_frequency:
        return Verdict("region", "decay_rate >= max_natural_frequency: the region is empty")
    try:
        jd = design_joint(spec, index, screening)
    except DesignError as err:
        return Verdict("region", err.message + ("; " + err.diagnosis if err.diagnosis else ""))
    except SpecError as err:  # observer poles the observer design refuses
        return Verdict("region", "; ".join(p.message for p in err.problems))
    return judge(jd)
