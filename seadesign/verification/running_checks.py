"""Checks on the loop that runs, for every spec (with or without scenarios):

* ``sampled[joint]``: the exact discrete closed loop (nominal plant discretised with the torque
  held, the controller exactly as exported, the velocity estimator, the delay) under the
  spec's implementation assumptions: worst spectral radius over the delay interval and the
  tolerance box against ``exp(-min_decay_rate T)``, and the discrete delay margin
  (``seadesign.design.sampled``). Recomputed from the stored discrete matrices, so a design
  edited to larger gains, or written with ``--allow-fragile``, fails here.
* ``running[joint]``: the compiled controller closed around the joint's actuator at the worst
  corner of the tolerance box with the worst delay, the assumptions' encoders and velocity
  estimation (``seadesign.sim.bench``), on a default reference (position: a step, then a sine
  starting with a velocity the link does not have; force: stepped sines against a fixed
  environment, faded in and out, each sized so that the sampled loop needs at most a share of
  the torque limit for it); its figures are held to the certificate: no divergence; position:
  the error at the end of each phase (after the time the certified decay rate allows) within
  ``design.running_bench.settled_limit`` (which the design stage predicts and synth holds
  every design to), and the torque the measurement errors command (``loop_performance``)
  within a third of the torque limit; force: the measured gain within
  ``RESPONSE_AGREEMENT_DB`` of the sampled loop's prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from seadesign.design.controller import DiscreteJoint
from seadesign.spec.spec import JointSpec, NominalParameters
from seadesign.verification.check import Check, Session

if TYPE_CHECKING:
    from seadesign.embedded.sil import CompiledController


def check_sampled(doc: dict[str, Any], i: int, session: Session, joint: DiscreteJoint) -> Check:
    """The sampled-loop certificate recomputed from the exported matrices."""
    j = session.spec.joints[i]
    cert = session.sampled(i, joint)
    stored = (doc["joints"][i].get("sampled_loop") or {}).get("fragile", False)
    detail = cert.summary()
    if stored:
        detail = "written as fragile; " + detail
    if not cert.holds:
        detail += "; `seadesign synth SPEC` names the assumption that breaks it and what holds"
    return Check(
        f"sampled[{j.name}]",
        cert.holds,
        cert.worst_radius if math.isfinite(cert.worst_radius) else None,
        cert.limit,
        detail,
    )


#: Force: the stepped-sine gain measured on the compiled controller against the sampled loop's
#: prediction at the same corner and delay, below the predicted bandwidth (dB). Quantisation
#: noise on the fitted amplitude is ~0.2 dB at 16 bits and 150 Hz.
RESPONSE_AGREEMENT_DB = 1.0


@dataclass(frozen=True)
class _Bench:
    """What a joint's bench run is set up with: the spec's joint, the certificate's worst
    corner ``p`` and delay, the sample time, the compiled controller and the text naming them."""

    j: JointSpec
    p: NominalParameters
    delay: float
    T: float
    ctrl: CompiledController
    where: str


def _measurement_noise(joint: DiscreteJoint, j: JointSpec) -> tuple[float, bool]:
    """The torque the measurement errors alone command (rms, ``loop_performance.torque_noise``)
    and whether ``NOISE_SIGMAS`` of it exceed the torque limit (the drive saturates on noise)."""
    from seadesign.design.loop_performance import torque_noise
    from seadesign.design.pipeline import NOISE_SIGMAS

    noise = torque_noise(joint, j.nominal, j.implementation)
    noisy = math.isfinite(j.torque_limit) and NOISE_SIGMAS * noise > j.torque_limit
    return noise, noisy


def _noise_note(j: JointSpec, noisy: bool) -> str:
    """The detail's note on a drive that saturates on noise (empty otherwise)."""
    from seadesign.design.pipeline import NOISE_SIGMAS

    return (
        f" ({NOISE_SIGMAS:g} sigma over the {j.torque_limit:g} N m limit: the drive "
        "saturates on noise)"
        if noisy
        else ""
    )


def _running_position(s: _Bench, joint: DiscreteJoint) -> Check:
    """Position: a step, then a sine starting with a velocity the link does not have; the
    error left at the end of each phase, after the certified settling, within
    ``running_bench.settled_limit`` (a share of the step plus a few encoder counts)."""
    import numpy as np

    from seadesign.design.running_bench import (
        STEP_AMPLITUDE,
        position_references,
        settled_limit,
        settled_windows,
    )
    from seadesign.design.sampled import LinearSEA
    from seadesign.sim import bench

    j, impl, T = s.j, s.j.implementation, s.T
    act = LinearSEA.free(s.p)
    t, R, ends = position_references(T, impl)
    run = bench.run(s.ctrl, act, impl, s.delay, T, R, np.eye(4)[2])
    e = R[:, 0] - run.output
    limit = settled_limit(impl)
    worst = 0.0
    finite = bool(np.all(np.isfinite(run.u)) and np.all(np.isfinite(e)))
    for window in settled_windows(t, ends, impl):
        worst = max(worst, float(np.max(np.abs(e[window]))) if finite else math.inf)
    peak = float(np.nanmax(np.abs(run.u))) if finite else math.inf
    noise, noisy = _measurement_noise(joint, j)
    ok = finite and worst <= limit and not noisy
    return Check(
        f"running[{j.name}]",
        ok,
        worst if math.isfinite(worst) else None,
        limit,
        ("DIVERGED; " if not finite else "")
        + f"{s.where}: step {STEP_AMPLITUDE:g} rad then a sine from zero phase; error "
        f"left after the certified settling {worst:.3g} rad (limit {limit:.3g}), rms "
        f"{float(np.sqrt(np.nanmean(e**2))):.3g} rad, peak torque {peak:.4g} N m, rms torque "
        f"{float(np.sqrt(np.nanmean(run.u**2))):.3g} N m; measurement errors alone "
        f"{noise:.3g} N m rms"
        + _noise_note(j, noisy)
        + (f" (limit {j.torque_limit:g})" if math.isfinite(j.torque_limit) else ""),
    )


def _clipped(t: Any, u: Any, segs: Any, below: Any, limit: float) -> list[str]:
    """The compared sines during whose fit window the drive sat at its limit, with the share
    of the window it sat there."""
    import numpy as np

    from seadesign.sim import bench

    clipped = []
    for (f, _a, b), cmp in zip(segs, below, strict=True):
        share = float(np.mean(np.abs(u[(t >= b - bench.FORCE_PERIODS / f) & (t < b)]) >= limit))
        if cmp and share > 0.0:
            clipped.append(f"{f:g} Hz ({100 * share:.0f} %)")
    return clipped


def _running_force(s: _Bench, joint: DiscreteJoint) -> Check:
    """Force: stepped sines against a fixed environment, faded in and out; the measured gain
    within ``RESPONSE_AGREEMENT_DB`` of the sampled loop's prediction below its bandwidth."""
    import numpy as np

    from seadesign.design.loop_performance import (
        frequency_response,
        torque_response,
        tracking_bandwidth,
    )
    from seadesign.design.sampled import ControllerMap, LinearSEA, sampled_loop
    from seadesign.sim import bench

    j, impl, T = s.j, s.j.implementation, s.T
    act = LinearSEA.locked(s.p)
    loop = sampled_loop(act, T, s.delay, ControllerMap.of(joint), impl)
    hz = np.array(bench.FORCE_FREQUENCIES)
    # The prediction is the linear loop: the sines are sized so that it needs no more than a
    # share of the torque limit (bench.FORCE_TORQUE_SHARE), else the clip is what is measured.
    gain = np.abs(torque_response(loop, "force", hz, T))
    t, R, segs, amps = bench.force_references(T, impl, j.torque_limit, gain)
    run = bench.run(s.ctrl, act, impl, s.delay, T, R, act.torque)
    measured = np.array(
        [
            bench.sine_response(t, run.output, f, a, b) / A
            for (f, a, b), A in zip(segs, amps, strict=True)
        ]
    )
    predicted = frequency_response(loop, act.torque, "force", hz, T)
    fine = np.geomspace(0.1, 0.5 / T, 400)
    bw = tracking_bandwidth(fine, frequency_response(loop, act.torque, "force", fine, T))
    below = hz <= bw
    with np.errstate(divide="ignore", invalid="ignore"):
        diff = np.abs(20 * np.log10(np.abs(measured) / np.abs(predicted)))
    worst = float(np.max(diff[below])) if below.any() else math.inf
    measured_bw = tracking_bandwidth(hz, measured) if np.all(np.isfinite(measured)) else 0.0
    noise, noisy = _measurement_noise(joint, j)
    ok = bool(np.all(np.isfinite(run.u))) and worst <= RESPONSE_AGREEMENT_DB and not noisy
    clipped = _clipped(t, run.u, segs, below, j.torque_limit)
    return Check(
        f"running[{j.name}]",
        ok,
        worst if math.isfinite(worst) else None,
        RESPONSE_AGREEMENT_DB,
        f"{s.where}, link against a rigid environment: stepped sines of {amps[0]:.3g}"
        + (f"-{amps.min():.3g}" if amps.min() < amps[0] else "")
        + " N m"
        + (
            f" (predicted torque <= {bench.FORCE_TORQUE_SHARE:.2g} of the {j.torque_limit:g} N m "
            "limit)"
            if math.isfinite(j.torque_limit)
            else ""
        )
        + f", {hz[0]:g}-{hz[-1]:g} Hz; force tracking bandwidth "
        f"(+-3 dB) {bw:.3g} Hz predicted by the sampled loop, {measured_bw:.3g} Hz measured on "
        f"the stepped-sine grid; gain within {worst:.2g} dB of the prediction below it"
        + (
            f"; the drive sat at its limit while fitting {', '.join(clipped)} of the samples "
            "(the prediction has no torque limit)"
            if clipped
            else ""
        )
        + f"; measurement errors alone {noise:.3g} N m rms"
        + _noise_note(j, noisy),
    )


def check_running(i: int, session: Session, joint: DiscreteJoint, name: str) -> Check:
    """The compiled (float32) controller of joint ``i`` on its bench, under the assumptions."""
    from seadesign.embedded.sil import CompiledController

    j = session.spec.joints[i]
    impl = j.implementation
    cert = session.sampled(i, joint)
    p, delay = cert.worst_parameters, cert.worst_delay
    T = joint.sample_time
    ctrl = CompiledController(name, [joint], "float32")
    where = (
        f"corner k {p.stiffness:.5g}, J {p.motor_inertia:.5g}, m {p.link_inertia:.5g}, delay "
        f"{delay * 1e3:.3g} ms, {impl.encoder_bits}-bit encoders, {impl.velocity} velocities"
    )
    s = _Bench(j, p, delay, T, ctrl, where)
    if j.mode.value == "position":
        return _running_position(s, joint)
    return _running_force(s, joint)
