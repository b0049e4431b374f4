"""Checks on the exported arm-level law (``robot.control.mode: collocated``;
``codegen.arm``: ``<name>_arm.c``), the same guarantees as the per-joint C:

* ``compile[arm/precision]``: strict flags, warnings as errors; ``symbols[arm]``: every exported
  symbol prefixed ``<name>_arm_``; ``sanitizers[arm]``: ASan+UBSan clean, a NaN flagged;
* ``back_to_back[arm/float64]``: the C against the CasADi law the simulation steps, bit for bit
  over the first position scenario's measurements and references (the Python closed loop),
  a NaN in the middle included (held torques, ``FLAG_NONFINITE``, same state after);
* ``closed_loop[arm/float32]``: the float32 C in the loop against the float64 law's loop
  (``ARM_FLOAT32_RTOL`` of the rms link error, or ``ARM_FLOAT32_COUNTS`` encoder counts);
* ``pil[arm/float32]``: the float32 C on the emulated Cortex-M4F equals the host's float32
  build bit for bit (its sine and cosine are basic IEEE operations, ``straightline.TRIG32``);
  flash, stack, state and instructions per step reported;
* ``moving[scenario]``, per position scenario of the law: the loop along the motion
  (``design.arm.motion.perturbation_growth``: two runs of the law on the scenario's arm, ideal
  encoders, a perturbation of the angles renormalised every ``MOTION_WINDOW``): its growth
  rate over every window at most ``MOTION_RATE_LIMIT``. The frozen-posture ``coupled[...]``
  cannot see a loop that fails only while it moves (a 2-joint chain at least damping 0.06 on
  every frozen posture diverged on its 0.2 rad step).
* ``coupled_box[scenario]``, per position scenario of the law: the loops of ``coupled[...]``
  over the whole tolerance box of ``actual.uncertainty`` instead of the one drawn plant
  (``design.arm.box_certificate``: a worst-case search, the worst point re-checked on an arm
  built there). Passes when at the worst point found every loop is stable (spectral radius
  below 1; the value: its slowest decay rate ``ln(radius) / T``, 1/s) and the re-check
  agrees: the rule synth's gain design applies to the box's corners (``gains``). The least
  damping there is reported against ``robot.control.min_damping``, which
  ``coupled[...]`` requires of the drawn plant: planar3's box reaches 0.067 at its worst point
  found (stiff springs, heavy motors, no payload) against 0.1, stable. A spec without a box
  passes with nothing to cover.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from seadesign.design.controller import FLAG_NONFINITE
from seadesign.verification.check import Check, Session, timed
from seadesign.verification.code_checks import (
    PIL_STEPS,
    check_compile,
    check_sanitizers,
    check_symbols,
)

#: The float32 C in closed loop against the float64 law: relative rms link error (measured
#: 5e-6 on planar3's regulation). Compared in closed loop, not along a replayed trajectory:
#: open loop, float32 rounding of the observers' states (of order 1e6) circulates through the
#: observer's own torque input and accumulates (5 N m after 5 s on planar3, 0.32 of the peak
#: torque) where in the loop the plant corrects it.
#: Or, where that is less, the rms of the joint's own quantisation noise (a count q over
#: sqrt(12)): a difference below it is below what the sensor can tell. Float32 rounding moves
#: every joint of UR5's law by 3-16 urad rms (16-bit encoders: q = 96 urad, q / sqrt(12) = 28
#: urad), up to 5 % of the error of a joint held at its reference (6.5e-5 rad).
ARM_FLOAT32_RTOL = 1e-3
#: The same with a preview (``design.arm.preview``): its bang is an event, and float32 round-off
#: can move the sample it triggers on, which moves a clipped joint's error. Measured on planar3's
#: regulation: 1.1 % on the wrist for a one-sample shift (with the bang off, 4.5e-6).
ARM_FLOAT32_EVENT_RTOL = 2e-2
ARM_FLOAT32_COUNTS = 1.0 / math.sqrt(12.0)


def _renamed(c: Check, name: str) -> Check:
    return dataclasses.replace(c, name=name)


def arm_checks(
    session: Session, name: str, root: Path, pil: bool, require_pil: bool
) -> list[Check]:
    """Every check of the module docstring; the sources go to ``root / "arm" / precision``."""
    from seadesign.embedded.codegen.arm import render_arm
    from seadesign.spec.modes import ARM_COLLOCATED, primary_controller

    spec = session.spec
    arm = f"{name}_arm"
    out: list[Check] = []
    dirs = {}
    for prec in ("float64", "float32"):
        d = root / "arm" / prec
        d.mkdir(parents=True, exist_ok=True)
        h, c = render_arm(name, spec, prec, "verify", spec.sha256[:16])
        (d / f"{arm}.h").write_text(h)
        (d / f"{arm}.c").write_text(c)
        dirs[prec] = d
        out.append(_renamed(check_compile(d, arm, prec), f"compile[arm/{prec}]"))
    out.append(_renamed(check_symbols(dirs["float32"], arm), "symbols[arm]"))
    out.append(_renamed(check_sanitizers(dirs["float64"], arm), "sanitizers[arm]"))
    sc = next((s for s in spec.scenarios if primary_controller(spec, s) == ARM_COLLOCATED), None)
    if sc is None:
        return out
    for s in spec.scenarios:
        if primary_controller(spec, s) == ARM_COLLOCATED:
            out.append(timed(f"moving[{s.name}]", lambda s=s: check_moving(session, s)))
            out.append(timed(f"coupled_box[{s.name}]", lambda s=s: check_coupled_box(session, s)))
    run = session.python_run(sc)
    Y, R = run.y, run.r
    out.append(_back_to_back(spec, name, Y, R))
    out.append(_float32(session, sc, name))
    if pil:
        out.append(_pil(spec, name, Y[:PIL_STEPS], R[:PIL_STEPS], dirs["float32"], root))
    else:
        out.append(
            Check("pil[arm/float32]", not require_pil, None, None, "SKIPPED: no Cortex-M toolchain")
        )
    return out


def _replay(ctrl: Any, Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ctrl.reset(Y[0])
    U = np.empty((Y.shape[0], ctrl.n_joints))
    F = np.empty((Y.shape[0], ctrl.n_joints), dtype=np.int32)
    for k in range(Y.shape[0]):
        U[k] = ctrl.step(Y[k], R[k])
        F[k] = ctrl.flags
    return U, F


def _back_to_back(spec: Any, name: str, Y: np.ndarray, R: np.ndarray) -> Check:
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.embedded.sil import CompiledArmController

    Yn = Y.copy()
    mid = Y.shape[0] // 2
    Yn[mid, 1] = np.nan  # a non-finite measurement: held torques, flagged
    Uc, Fc = _replay(CompiledArmController(name, spec, "float64"), Yn, R)
    Up, Fp = _replay(CollocatedController(spec), Yn, R)
    differ = int(np.count_nonzero(Uc != Up)) + int(np.count_nonzero(Fc != Fp))
    held = bool(np.array_equal(Uc[mid], Uc[mid - 1]) and (Fc[mid] & FLAG_NONFINITE).all())
    return Check(
        "back_to_back[arm/float64]",
        differ == 0 and held,
        float(differ),
        0.0,
        f"{Y.shape[0]} steps (a NaN at {mid}): "
        + ("C == the CasADi law bit for bit" if not differ else f"{differ} outputs/flags differ")
        + ("" if held else "; the NaN was not held and flagged"),
    )


def _float32(session: Session, sc: Any, name: str) -> Check:
    """The float32 C in the loop against the float64 law's loop (Python): the rms link errors'
    difference per joint as a share of what it may be (``ARM_FLOAT32_RTOL`` of the error, with
    a preview ``ARM_FLOAT32_EVENT_RTOL``, or ``ARM_FLOAT32_COUNTS`` encoder counts); at most 1
    passes."""
    from seadesign.embedded.sil import CompiledArmController
    from seadesign.sim.metrics import metrics
    from seadesign.sim.simulate import simulate

    spec = session.spec
    d, plant = session.setup(sc)
    py = metrics(session.python_run(sc))["joints"]
    c = metrics(simulate(d.spec, sc, CompiledArmController(name, spec, "float32"), plant))["joints"]
    counts = {j.name: j.implementation.resolution for j in spec.joints}

    rtol = ARM_FLOAT32_EVENT_RTOL if spec.preview else ARM_FLOAT32_RTOL

    def share(j: str, m: dict[str, Any]) -> float:  # of what the joint may differ by
        allowed = max(rtol * m["rms_error"], ARM_FLOAT32_COUNTS * counts[j])
        return float(abs(c[j]["rms_error"] - m["rms_error"]) / allowed)

    worst, where = max((share(j, m), j) for j, m in py.items())
    return Check(
        "closed_loop[arm/float32]",
        worst <= 1.0,
        worst,
        1.0,
        f"{sc.name}: rms link error of the float32 C vs the float64 law in closed loop, as a "
        f"share of {rtol:g} of it or {ARM_FLOAT32_COUNTS:.3g} encoder counts "
        f"(worst joint {where})",
    )


def _pil(spec: Any, name: str, Y: np.ndarray, R: np.ndarray, d: Path, root: Path) -> Check:
    from seadesign.embedded.pil.run import run_pil
    from seadesign.embedded.sil import CompiledArmController

    arm = f"{name}_arm"
    res = run_pil(
        arm, (d / f"{arm}.h").read_text(), (d / f"{arm}.c").read_text(), Y, R, root / "pil_arm"
    )
    host, _ = _replay(CompiledArmController(name, spec, "float32"), Y, R)
    differ = int(np.count_nonzero(res.u != host.astype(np.float32)))
    n = len(spec.joints)
    ins = res.instructions_per_step
    return Check(
        "pil[arm/float32]",
        differ == 0,
        float(differ),
        0.0,
        f"{Y.shape[0]} steps on mps2-an386 == host float32 bit for bit; flash {res.text_bytes} B "
        f"({res.text_bytes / n:.0f} B/joint), state {res.state_bytes} B, stack "
        f"{res.stack_bytes} B, "
        + (f"{ins:.0f} instructions per step ({ins / n:.0f} per joint)" if ins else "not counted"),
    )


def check_moving(session: Session, sc: Any) -> Check:
    """``moving[scenario]``: the largest window growth rate of a perturbation along the
    scenario's run (``motion.perturbation_growth``, on the scenario's CasADi arm: the loop the
    simulations run, with ideal encoders) against ``motion.MOTION_RATE_LIMIT``."""
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.design.arm.motion import (
        MOTION_ERROR_SHARE,
        MOTION_RATE_LIMIT,
        MOTION_WINDOW,
        perturbation_growth,
    )

    d, plant = session.setup(sc, model=True)
    pair = (CollocatedController(d.spec), CollocatedController(d.spec))
    g = perturbation_growth(d.spec, pair, plant.arms[0], sc)
    rate, at = g.worst_rate, g.worst_rate_time
    return Check(
        f"moving[{sc.name}]",
        g.holds,
        rate,
        MOTION_RATE_LIMIT,
        f"growth rate of a perturbation along the run, windows of {1e3 * MOTION_WINDOW:.3g} ms: "
        f"worst {rate:.3g} 1/s at t = {at:.3g} s; {g.summary()}"
        + ("" if g.followed else f"; the run left its reference (> {MOTION_ERROR_SHARE:g} of it)"),
    )


def check_coupled_box(session: Session, sc: Any) -> Check:
    """``coupled_box[scenario]`` (module docstring)."""
    from seadesign.design.arm.box_certificate import RECHECK_TOL, box_certificate, recheck_worst
    from seadesign.design.arm.box_model import scenario_loops, tolerance_box
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.plants import PayloadSlot
    from seadesign.spec.arm_control import ArmControl

    name = f"coupled_box[{sc.name}]"
    spec = session.designs.for_scenario(sc).spec
    required = ArmControl.of(spec.data).min_damping
    if tolerance_box(spec).dim == 0:
        return Check(name, True, None, required, "no tolerance box declared (actual.uncertainty)")
    ctrl = CollocatedController(spec)
    loops = scenario_loops(spec, sc, ctrl)
    res = box_certificate(loops)
    gap = recheck_worst(loops, res, ctrl, tuple(PayloadSlot.of(p) for p in sc.payloads))
    agreed = gap <= RECHECK_TOL
    return Check(
        name,
        res.stable and agreed,
        math.log(res.worst_radius) / spec.sample_time if res.worst_radius > 0.0 else -math.inf,
        0.0,
        f"{res.summary()}; rule: every loop stable at the worst point found "
        f"({'holds' if res.stable else 'FAILS'}); its least damping "
        f"{'>=' if res.damped(required) else 'BELOW'} robot.control.min_damping {required:g}; "
        f"re-checked on an arm built there: {gap:.2g} apart"
        + ("" if agreed else f" (> {RECHECK_TOL:g}: the box model is wrong)"),
    )
