"""Which assumption, relaxed alone, lets a judged design meet the constraint it fails: the
cause a refusal names when nothing the adjustment owns would do (``acceptance``, ``family``).

Each trial changes one implementation assumption (the delay, the velocity estimate, its filter,
the tolerance box, the encoders, the angle noise) or names the spec value that would hold
(the torque limit, the disturbance bounds), and re-judges the same controller:

* ``sampled``: the certificate of the same discrete controller under the relaxed assumption;
* ``noise``: the torque the measurement errors command with more encoder bits or without the
  angle noise, and the torque limit its ``NOISE_SIGMAS`` would fit;
* ``tracking``: the running bench's error with more encoder bits or without the angle noise;
* ``coverage``: the torque limit the feedback torque in the ellipsoid fits, and the factor on
  the disturbance bounds that brings it within the limit: the invariant-ellipsoid LMIs are
  homogeneous in ``D`` (``synthesis``), so scaling the bounds by ``f`` scales ``X`` by ``f^2``
  and leaves ``K`` unchanged: the feedback torque ``sqrt(K X K^T)`` scales by ``f``, exactly.
"""

from __future__ import annotations

import dataclasses
import math

from seadesign.design.acceptance import Verdict
from seadesign.design.loop_performance import torque_noise
from seadesign.design.pipeline import NOISE_SIGMAS, JointDesign, discretise
from seadesign.design.running_bench import position_bench
from seadesign.design.sampled_certificate import certify
from seadesign.design.saturation import torque_limit_certificate
from seadesign.spec.implementation import Implementation, Tolerance

#: Encoder bits added in the noise trial (each bit halves the quantum and the torque noise).
EXTRA_BITS = 4
#: The velocity-filter trial: a filter this many times faster.
FASTER_FILTER = 4.0


def _sampled_trials(impl: Implementation) -> dict[str, Implementation]:
    trials = {}
    if impl.max_delay > 0:
        trials["no delay (max_delay 0)"] = dataclasses.replace(impl, max_delay=0.0)
    if impl.velocity == "difference":
        trials["measured velocities"] = dataclasses.replace(impl, velocity="measured")
        trials[f"a velocity filter {FASTER_FILTER:g} times faster"] = dataclasses.replace(
            impl, velocity_filter=FASTER_FILTER * impl.velocity_filter
        )
    tol = impl.tolerance
    if (tol.stiffness, tol.motor_inertia, tol.link_inertia) != (0.0, 0.0, 0.0):
        trials["the nominal actuator (tolerance 0)"] = dataclasses.replace(
            impl, tolerance=Tolerance(0.0, 0.0, 0.0)
        )
    return trials


def sampled_relaxations(jd: JointDesign, sample_time: float) -> list[str]:
    """The single assumptions whose relaxation makes the same controller's sampled loop hold."""
    dj = discretise(jd, sample_time, jd.spec.torque_limit)
    return [
        what
        for what, impl in _sampled_trials(jd.spec.implementation).items()
        if certify(dj, jd.spec.nominal, impl).holds
    ]


def _noise_trials(impl: Implementation) -> dict[str, Implementation]:
    bits = min(impl.encoder_bits + EXTRA_BITS, 32)
    trials = {f"{bits}-bit encoders": dataclasses.replace(impl, encoder_bits=bits)}
    if impl.motor_angle_noise > 0 or impl.link_angle_noise > 0:
        trials["no angle noise"] = dataclasses.replace(
            impl, motor_angle_noise=0.0, link_angle_noise=0.0
        )
    return trials


def noise_relaxations(jd: JointDesign, sample_time: float) -> list[str]:
    """Encoder bits, angle noise and torque limit that would fit the noise torque."""
    j, impl = jd.spec, jd.spec.implementation
    dj = discretise(jd, sample_time, j.torque_limit)
    out = []
    for what, trial in _noise_trials(impl).items():
        if NOISE_SIGMAS * torque_noise(dj, j.nominal, trial) <= j.torque_limit:
            out.append(what)
    out.append(f"torque_limit >= {NOISE_SIGMAS * jd.torque_noise:.4g} N m")
    return out


def coverage_relaxations(jd: JointDesign) -> list[str]:
    """The torque limit and the disturbance bounds' factor that the ellipsoid fits."""
    syn, j = jd.synthesis, jd.spec
    tc = torque_limit_certificate(
        syn.K, syn.P, syn.X, jd.model.flat_output_gain, syn.output, j.torque_limit
    )
    f = j.torque_limit / tc.invariant_set_torque if tc.invariant_set_torque > 0 else math.inf
    return [
        f"torque_limit >= {tc.invariant_set_torque:.4g} N m",
        f"disturbance_bounds {f:.3g} times the spec's",
    ]


def tracking_relaxations(jd: JointDesign, sample_time: float) -> list[str]:
    """Encoder bits or no angle noise that bring the running bench's error within its limit
    (none when its noise-free error alone exceeds it: the loop is too slow, or saturates)."""
    j, impl, cert = jd.spec, jd.spec.implementation, jd.sampled
    assert cert is not None
    dj = discretise(jd, sample_time, j.torque_limit)
    out = []
    for what, trial in _noise_trials(impl).items():
        bench = position_bench(dj, cert.worst_parameters, cert.worst_delay, trial)
        if bench.error(NOISE_SIGMAS) <= bench.limit:
            out.append(what)
    return out


def relaxations(v: Verdict, sample_time: float) -> list[str]:
    """What, relaxed alone, lets the judged design meet the constraint it fails (empty when
    nothing the trials change would, or there is no design to judge)."""
    jd = v.design
    if jd is None:
        return []
    if v.constraint == "sampled":
        return sampled_relaxations(jd, sample_time)
    if v.constraint == "noise":
        return noise_relaxations(jd, sample_time)
    if v.constraint == "coverage":
        return coverage_relaxations(jd)
    if v.constraint == "tracking":
        return tracking_relaxations(jd, sample_time)
    return []
