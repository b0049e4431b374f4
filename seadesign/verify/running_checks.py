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
  ``SETTLED_FRACTION``, and the torque the measurement errors command (``loop_figures``)
  within a third of the torque limit; force: the measured gain within
  ``RESPONSE_AGREEMENT_DB`` of the sampled loop's prediction.
"""

from __future__ import annotations

import math
from typing import Any

from seadesign.design.controller import DiscreteJoint
from seadesign.verify.check import Check, Session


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


#: Position: the error left at the end of each phase, relative to the step amplitude, plus a
#: few encoder counts (quantisation limits what any controller can hold).
SETTLED_FRACTION = 0.02
QUANTUM_COUNTS = 4.0
#: Force: the stepped-sine gain measured on the compiled controller against the sampled loop's
#: prediction at the same corner and delay, below the predicted bandwidth (dB). Quantisation
#: noise on the fitted amplitude is ~0.2 dB at 16 bits and 150 Hz.
RESPONSE_AGREEMENT_DB = 1.0


def check_running(i: int, session: Session, joint: DiscreteJoint, name: str) -> Check:
    """The compiled (float32) controller of joint ``i`` on its bench, under the assumptions."""
    import numpy as np

    from seadesign.design.loop_figures import (
        frequency_response,
        torque_noise,
        torque_response,
        tracking_bandwidth,
    )
    from seadesign.design.pipeline import NOISE_SIGMAS
    from seadesign.design.sampled import Actuator, ControllerMap, sampled_loop
    from seadesign.embedded.sil import CompiledController
    from seadesign.sim import bench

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
    if j.mode.value == "position":
        act = Actuator.free(p)
        t, R, ends = bench.position_references(T, impl)
        run = bench.run(ctrl, act, impl, delay, T, R, np.eye(4)[2])
        e = R[:, 0] - run.output
        settle = bench.SETTLING_DECAYS / impl.min_decay_rate
        limit = SETTLED_FRACTION * bench.STEP_AMPLITUDE + QUANTUM_COUNTS * impl.resolution
        worst = 0.0
        starts = [bench.STEP_TRANSITION + settle, ends[0] + settle]
        finite = bool(np.all(np.isfinite(run.u)) and np.all(np.isfinite(e)))
        for a, b in zip(starts, ends, strict=True):
            window = (t >= min(a, b - T)) & (t <= b)
            worst = max(worst, float(np.max(np.abs(e[window]))) if finite else math.inf)
        peak = float(np.nanmax(np.abs(run.u))) if finite else math.inf
        noise = torque_noise(joint, j.nominal, impl)
        noisy = math.isfinite(j.torque_limit) and NOISE_SIGMAS * noise > j.torque_limit
        ok = finite and worst <= limit and not noisy
        return Check(
            f"running[{j.name}]",
            ok,
            worst if math.isfinite(worst) else None,
            limit,
            ("DIVERGED; " if not finite else "")
            + f"{where}: step {bench.STEP_AMPLITUDE:g} rad then a sine from zero phase; error "
            f"left after the certified settling {worst:.3g} rad (limit {limit:.3g}), rms "
            f"{float(np.sqrt(np.nanmean(e**2))):.3g} rad, peak torque {peak:.4g} N m, rms torque "
            f"{float(np.sqrt(np.nanmean(run.u**2))):.3g} N m; measurement errors alone "
            f"{noise:.3g} N m rms"
            + (
                f" ({NOISE_SIGMAS:g} sigma over the {j.torque_limit:g} N m limit: the drive "
                "saturates on noise)"
                if noisy
                else ""
            )
            + (f" (limit {j.torque_limit:g})" if math.isfinite(j.torque_limit) else ""),
        )
    act = Actuator.locked(p)
    loop = sampled_loop(act, T, delay, ControllerMap.of(joint), impl)
    hz = np.array(bench.FORCE_FREQUENCIES)
    # The prediction is the linear loop: the sines are sized so that it needs no more than a
    # share of the torque limit (bench.FORCE_TORQUE_SHARE), else the clip is what is measured.
    gain = np.abs(torque_response(loop, "force", hz, T))
    t, R, segs, amps = bench.force_references(T, impl, j.torque_limit, gain)
    run = bench.run(ctrl, act, impl, delay, T, R, act.torque)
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
    noise = torque_noise(joint, j.nominal, impl)
    noisy = math.isfinite(j.torque_limit) and NOISE_SIGMAS * noise > j.torque_limit
    ok = bool(np.all(np.isfinite(run.u))) and worst <= RESPONSE_AGREEMENT_DB and not noisy
    clipped = []  # compared sines during whose fit window the drive sat at its limit
    for (f, _a, b), cmp in zip(segs, below, strict=True):
        share = float(
            np.mean(np.abs(run.u[(t >= b - bench.FORCE_PERIODS / f) & (t < b)]) >= j.torque_limit)
        )
        if cmp and share > 0.0:
            clipped.append(f"{f:g} Hz ({100 * share:.0f} %)")
    return Check(
        f"running[{j.name}]",
        ok,
        worst if math.isfinite(worst) else None,
        RESPONSE_AGREEMENT_DB,
        f"{where}, link against a rigid environment: stepped sines of {amps[0]:.3g}"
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
        + (
            f" ({NOISE_SIGMAS:g} sigma over the {j.torque_limit:g} N m limit: the drive "
            "saturates on noise)"
            if noisy
            else ""
        ),
    )
