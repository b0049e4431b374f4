"""The design pipeline per joint: spec -> model -> observer -> LMI synthesis -> analysis.

``design(spec)`` returns a ``Design``: for each joint the evaluated model and Brunovsky form, the
observer and its error bounds, K and P of Eq. (18) with their re-checked certificate, the
certified ultimate bound, the control law's matrices and the frequency-domain analysis.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from seadesign.cores import available_cores
from seadesign.design.analysis import BodeData, LoopModels, Margins, analyse, loop_models
from seadesign.design.controller import DiscreteJoint, discretise_parts
from seadesign.design.law import (
    ControlLaw,
    Regulariser,
    control_law,
    error_input_map,
    output_row,
)
from seadesign.design.loop_performance import force_bandwidth, torque_noise
from seadesign.design.model import JointModel, model_of, models_of, symbolic_model
from seadesign.design.observer import ObserverDesign, StackedObserver, design_observer, stacked
from seadesign.design.sampled_certificate import SampledCertificate, certify
from seadesign.design.synthesis import Synthesis, synthesise
from seadesign.errors import DesignError, Problem, SpecError
from seadesign.spec.spec import JointSpec, Mode, Spec

Array = NDArray[np.float64]

#: Analysis frequency range relative to the design: from 1/100 of the decay rate to 10 times the
#: fastest of the observer and the closed-loop poles.
ANALYSIS_LOW_FACTOR = 1e-2
ANALYSIS_HIGH_FACTOR = 10.0
#: Poles of the nominal loop with Re above -MARGINAL_TOL * max_natural_frequency count as on the
#: imaginary axis (a true zero eigenvalue computes as ~1e-10 here).
MARGINAL_TOL = 1e-7
#: Robustness below which a design gets a warning (it is still a valid design of the spec).
WARN_DELAY_SAMPLES = 2.0  # delay margin in sample periods
WARN_STABILITY_MARGIN = 0.5  # min |1 + L(jw)|
WARN_PHASE_MARGIN = 30.0  # deg


@dataclass(frozen=True)
class EstimationBounds:
    """Peak estimation-error bounds of the DOb (torques and their derivatives, N m, N m/s, ...)."""

    matched: Array  # [e, e', e''] of tau_mtc
    mismatched: Array  # [e, e', e''] of tau_mmtc


@dataclass(frozen=True)
class JointDesign:
    spec: JointSpec
    model: JointModel
    observer: ObserverDesign
    observer_matrices: StackedObserver
    estimation_bounds: EstimationBounds
    error_map: Array  # D of e' = Acl e + D g, |g_i| <= 1
    synthesis: Synthesis
    law: ControlLaw
    loops: LoopModels
    margins: Margins
    analysis_range: tuple[float, float]
    bode: BodeData  # the frequency responses the margins were computed from (for the plots)
    warnings: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    #: The sampled-loop certificate (``seadesign.design.adjustment``); None until certified.
    sampled: SampledCertificate | None = None
    #: What was changed to make the sampled loop hold ("" if nothing).
    adjustment: str = ""
    #: Written although the sampled loop does not hold (``synth --allow-fragile``).
    fragile: bool = False
    #: Force joints: spring-torque tracking bandwidth of the sampled loop against a rigid
    #: environment (Hz, ``seadesign.design.loop_performance.force_bandwidth``); nan otherwise.
    force_bandwidth: float = math.nan
    #: RMS torque the angle measurements' errors command in the sampled loop
    #: (N m, ``seadesign.design.loop_performance.torque_noise``; a force joint against a rigid
    #: environment).
    torque_noise: float = math.nan

    @property
    def output_name(self) -> str:
        return "link angle error" if self.spec.mode is Mode.POSITION else "spring torque error"

    @property
    def output_unit(self) -> str:
        return "rad" if self.spec.mode is Mode.POSITION else "N m"


@dataclass(frozen=True)
class Design:
    spec: Spec
    joints: tuple[JointDesign, ...]
    timings: dict[str, float] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class _Synthesised:
    """A joint's design up to and including the LMIs (what a worker process returns)."""

    model: JointModel
    observer: ObserverDesign
    bounds: EstimationBounds
    error_map: Array
    synthesis: Synthesis
    law: ControlLaw
    observer_matrices: StackedObserver
    sampled: SampledCertificate
    force_bandwidth: float
    torque_noise: float
    timings: dict[str, float]


def _synthesise_joint(spec: Spec, index: int, screening: bool = False) -> _Synthesised:
    """Model, observer and the LMI synthesis of joint ``index`` (``screening``: the coarser
    line search of ``synthesis.SCREENING``)."""
    j = spec.joints[index]
    path = f"joints[{index}]"
    t0 = time.perf_counter()
    model = model_of(spec, index)
    t1 = time.perf_counter()
    try:
        obs = design_observer(j.observer.poles)
    except ValueError as err:
        raise SpecError([Problem(f"{path}.observer", str(err))], spec.source) from err
    gains = obs.error_gains
    bounds = EstimationBounds(
        matched=gains * j.disturbance_bounds.matched,
        mismatched=gains * j.disturbance_bounds.mismatched,
    )
    reg = Regulariser(*j.force_regulariser)
    M = error_input_map(model, obs.L, j.mode, reg)
    D = M @ model.G @ np.diag([bounds.matched[0], bounds.mismatched[0]])
    c = output_row(model, j.mode)
    t2 = time.perf_counter()
    syn = synthesise(j.name, model.Lambda, model.beta, D, c, j.design, screening)
    t3 = time.perf_counter()
    law = control_law(model, syn.K, j.mode, reg)
    obs_m = stacked(obs, model.A, model.b)
    sampled, bandwidth, noise = _running_figures(spec, index, model, obs_m, law, screening)
    t4 = time.perf_counter()
    timings = {"model": t1 - t0, "observer": t2 - t1, "lmi": t3 - t2, "sampled": t4 - t3}
    return _Synthesised(model, obs, bounds, D, syn, law, obs_m, sampled, bandwidth, noise, timings)


def _running_figures(
    spec: Spec,
    index: int,
    model: JointModel,
    obs_m: StackedObserver,
    law: ControlLaw,
    screening: bool = False,
) -> tuple[SampledCertificate, float, float]:
    """The loop that runs (``seadesign.design.sampled``): the sampled-loop certificate under
    the joint's implementation assumptions (``sampled_certificate``), for force joints the force
    tracking bandwidth, for position joints the torque the measurement errors command
    (``loop_performance``)."""
    j = spec.joints[index]
    dj = discretise_parts(j.name, j.mode, model, obs_m, law, spec.sample_time, j.torque_limit)
    cert = certify(dj, j.nominal, j.implementation, with_margin=not screening)
    bw = force_bandwidth(dj, j.nominal, j.implementation)[0] if j.mode is Mode.FORCE else math.nan
    return cert, bw, torque_noise(dj, j.nominal, j.implementation)


def _analyse_joint(spec: Spec, index: int, part: _Synthesised) -> JointDesign:
    """The control law and the frequency-domain analysis of a synthesised joint."""
    j = spec.joints[index]
    model, obs, syn = part.model, part.observer, part.synthesis
    t3 = time.perf_counter()
    law, obs_m = part.law, part.observer_matrices
    loops = loop_models(model, obs_m, law)
    fastest = max(j.design.max_natural_frequency, *(abs(p) for p in obs.poles))
    rng = (ANALYSIS_LOW_FACTOR * j.design.decay_rate, ANALYSIS_HIGH_FACTOR * fastest)
    mg, bode = analyse(loops, j.mode, *rng)
    _check_nominal_loop(j, loops.closed_poles)
    t4 = time.perf_counter()
    return JointDesign(
        spec=j,
        model=model,
        observer=obs,
        observer_matrices=obs_m,
        estimation_bounds=part.bounds,
        error_map=part.error_map,
        warnings=_robustness_warnings(mg, spec.sample_time)
        + _torque_warnings(j, model, syn)
        + _noise_warnings(j, part.torque_noise),
        synthesis=syn,
        law=law,
        loops=loops,
        margins=mg,
        analysis_range=rng,
        bode=bode,
        timings={**part.timings, "analysis": t4 - t3},
        sampled=part.sampled,
        force_bandwidth=part.force_bandwidth,
        torque_noise=part.torque_noise,
    )


def discretise(jd: JointDesign, sample_time: float, torque_limit: float) -> DiscreteJoint:
    """The discrete controller of one designed joint at ``sample_time``."""
    return discretise_parts(
        jd.spec.name,
        jd.spec.mode,
        jd.model,
        jd.observer_matrices,
        jd.law,
        sample_time,
        torque_limit,
    )


def design_joint(spec: Spec, index: int, screening: bool = False) -> JointDesign:
    """Design the controller of joint ``index`` of ``spec`` (``screening``: with the coarser
    line search, for judging candidates; ``design.acceptance``)."""
    return _analyse_joint(spec, index, _synthesise_joint(spec, index, screening))


def _check_nominal_loop(j: JointSpec, poles: tuple[complex, ...]) -> None:
    """Every pole of the nominal loop in the open left half plane, but the generator's.

    Force joints carry an anchor state (always a zero eigenvalue) and, without a regulariser
    spring, the generator's link angle (a second one): both are reference states, not feedback.
    """
    tol = MARGINAL_TOL * j.design.max_natural_frequency
    expected = 0 if j.mode is Mode.POSITION else (1 if j.force_regulariser[0] > 0 else 2)
    ranked = sorted(poles, key=lambda p: -p.real)
    marginal, others = ranked[:expected], ranked[expected:]
    bad = [p for p in others if p.real >= -tol] + [p for p in marginal if p.real > tol]
    if bad:
        raise DesignError(
            j.name,
            "the nominal closed loop (plant + DOb + law) is not stable: poles "
            + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in bad),
            "the joint is too extreme for this design; check its parameters and region",
        )


def _robustness_warnings(mg: Margins, sample_time: float) -> tuple[str, ...]:
    out = []
    if mg.delay_margin < WARN_DELAY_SAMPLES * sample_time:
        out.append(
            f"delay margin {mg.delay_margin * 1e3:.3g} ms is below {WARN_DELAY_SAMPLES:g} sample "
            f"periods ({WARN_DELAY_SAMPLES * sample_time * 1e3:.3g} ms): sampling and velocity "
            "estimation may destabilise the loop; lower design.max_natural_frequency or the "
            "observer bandwidth"
        )
    if mg.stability_margin < WARN_STABILITY_MARGIN:
        out.append(f"the loop passes within {mg.stability_margin:.3g} of -1 (min |1 + L|)")
    if mg.phase_margin_deg < WARN_PHASE_MARGIN:
        out.append(f"phase margin {mg.phase_margin_deg:.3g} deg is below {WARN_PHASE_MARGIN:g}")
    return tuple(out)


#: Velocity error (rad/s) the missing-torque-limit warning quotes the commanded torque for.
WARN_VELOCITY_ERROR = 0.1


def _torque_warnings(j: JointSpec, model: JointModel, syn: Synthesis) -> tuple[str, ...]:
    """Without a torque limit nothing bounds what a large initial error commands."""
    if math.isfinite(j.torque_limit):
        return ()
    u = abs(float(syn.K[1])) * abs(model.flat_output_gain) * WARN_VELOCITY_ERROR
    return (
        "no torque_limit: nothing bounds the torque a large initial error commands (a reference "
        f"starting with {WARN_VELOCITY_ERROR:g} rad/s of link velocity the link does not have "
        f"asks for {u:.3g} N m of feedback torque at once); set torque_limit to the drive's "
        "limit so that the controller saturates and the certificate covers it",
    )


#: The measurement errors' torque is reported as a problem when this many standard deviations
#: of it reach the torque limit (the drive would then saturate on noise alone).
NOISE_SIGMAS = 3.0


def _noise_warnings(j: JointSpec, noise: float) -> tuple[str, ...]:
    if not (math.isfinite(noise) and math.isfinite(j.torque_limit)):
        return ()
    if NOISE_SIGMAS * noise <= j.torque_limit:
        return ()
    impl = j.implementation
    return (
        f"the angle measurements' errors ({impl.encoder_bits}-bit encoders, noise "
        f"{impl.motor_angle_noise:g}/{impl.link_angle_noise:g} rad) command {noise:.3g} N m rms "
        f"of torque: {NOISE_SIGMAS:g} sigma exceeds the {j.torque_limit:g} N m limit; more "
        "encoder bits, less angle noise or a slower region lower it",
    )


_SPEC: list[Spec] = []


def _synthesise_index(i: int) -> _Synthesised:
    return _synthesise_joint(_SPEC[0], i)


def _done(jd: JointDesign, on_joint: Callable[[JointDesign], None] | None) -> JointDesign:
    if on_joint is not None:
        on_joint(jd)
    return jd


def design(
    spec: Spec,
    workers: int | None = None,
    on_joint: Callable[[JointDesign], None] | None = None,
) -> Design:
    """Design every joint of the spec, in order (``on_joint`` is called with each as it is done).

    Joints are independent, so with several cores their LMIs are solved in forked worker
    processes (``workers``: how many; default one per core, at most one per joint), and this
    process analyses each joint as its synthesis arrives.
    Results are the same bytes whichever process computed them; the first failing joint's error
    is raised.
    """
    import multiprocessing as mp
    import warnings

    t0 = time.perf_counter()
    symbolic_model()  # derive once here, so that forked workers inherit it
    models_of(spec)  # refuse every ill-conditioned joint at once, before any design work
    t_sym = time.perf_counter() - t0
    n = len(spec.joints)
    k = workers if workers is not None else min(available_cores(), n)
    if k > 1 and n > 1 and "fork" in mp.get_all_start_methods():
        _SPEC[:] = [spec]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                with mp.get_context("fork").Pool(k) as pool:
                    parts = pool.imap(_synthesise_index, range(n))
                    joints = tuple(
                        _done(_analyse_joint(spec, i, p), on_joint) for i, p in enumerate(parts)
                    )
        finally:
            _SPEC.clear()
    else:
        joints = tuple(_done(design_joint(spec, i), on_joint) for i in range(n))
    return Design(
        spec=spec, joints=joints, timings={"symbolic": t_sym, "total": time.perf_counter() - t0}
    )
