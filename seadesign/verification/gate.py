"""``seadesign verify``: the gate a team runs in CI. Every check recomputes from the numbers it is
given, so an edited design fails on the numerical check the edit breaks, not on a checksum.

Checks (each with a measured value and the limit it is held to):

1. ``certificate[j]``: K, X, mu and the disturbance map of the design re-checked with numpy
   against the spec's pole region (``synthesis.recheck``), the stored closed-loop poles against
   eig(Lambda - beta K), and Eq. (18) with the stored P and Q.
2. ``law[j]``: the stored law against its definition from K and T (``Fx = -K T``), and the
   stored discrete matrices against a fresh discretisation of the stored continuous observer
   and law (a changed observer gain or a hand-edited discrete gain shows here).
3. ``compile[precision]``: the generated C under ``-std=c99 -Wall -Wextra -Werror -pedantic``.
4. ``symbols``: every exported symbol carries the spec's prefix (``nm``).
5. ``sanitizers``: an ASan+UBSan build steps through a sequence with a NaN in it cleanly.
6. ``back_to_back[precision]``: the C controller against the interpreted program it was
   printed from, bit for bit at every step (float32 and float64), and the program against the
   matrix reference (float64, to round-off).
7. ``coupled[scenario]`` (arms): the controllers as they run on the coupled arm - sampled,
   with the actuation delay at 0, half and all of ``max_delay``, the velocity estimators,
   gravity's stiffness, the payloads and, in a force scenario, the pressed contact (normal
   spring and damper, the normal's rotation, the friction's sticking slope at the intended
   contact force; ``arm_loop.contact_stiffness``) - must be stable at postures sampled
   along the scenario (``design.arm.postures.scenario_postures``: 41 times plus both sides of
   every payload attachment; ``design.arm.sampled_scan``); the detail gives the slowest and the
   least damped mode, and for a failure the continuous check's comparison of the spread of
   ``eig(m_n^-1 M)`` with the link inertia ratio each joint tolerates alone.
   With ``robot.control.mode: collocated`` also ``energy[arm]``: the energy certificate of the
   nonlinear arm under the design's motor PD (``arm_energy``: the potential of springs, PD and
   gravity strictly convex, ``K_s + dg/dq > 0``, at every posture or in the scenarios' box,
   for every mass vertex of the declared ranges, with the grid's Lipschitz bound), and
   ``moving[scenario]``: the loop along the scenario's motion (``design.arm.motion``: a
   renormalised 1e-6 rad perturbation's growth rate per 0.1 s window between two lockstep
   runs with ideal encoders, and the run's error against its reference's excursion), which
   frozen postures cannot see.
8. ``closed_loop[scenario]``: the C controller in the loop with the plant (SIL) against the
   Python closed loop, per scenario of the spec.
9. ``requirements[scenario]``: the compiled controller's closed-loop metrics against the
   scenario's ``requirements`` (max and rms error after settling, settling time, peak torque,
   time in saturation).
10. ``bound[j]``: the certified ultimate bound where its assumptions hold - the continuous
   nominal loop with disturbances at the spec's third-derivative bounds (``boundcheck``). In
   the scenarios they do not hold (sampling, encoders, friction and payload steps have
   unbounded derivatives), so there the bound is reported, not required.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

from seadesign.design.controller import DiscreteJoint
from seadesign.embedded.codegen.emit import render
from seadesign.embedded.codegen.load import discrete_joints
from seadesign.spec.spec import validate_spec
from seadesign.verification.check import Check, Session, timed
from seadesign.verification.code_checks import (
    check_back_to_back,
    check_compile,
    check_pil,
    check_sanitizers,
    check_symbols,
    trajectory,
)
from seadesign.verification.design_checks import check_bound, check_certificate, check_law
from seadesign.verification.loop_checks import (
    check_closed_loop,
    check_coupled,
    check_energy,
    check_requirements,
)
from seadesign.verification.running_checks import check_running, check_sampled


def _design_checks(doc: dict[str, Any], session: Session) -> list[Check]:
    """Per joint the design's numbers re-checked: the bound, the certificate and the law."""
    spec = session.spec
    checks: list[Check] = []
    for i, j in enumerate(spec.joints):  # named by joint, as the checks name themselves
        checks.append(timed(f"bound[{j.name}]", lambda i=i: check_bound(session, i)))
        checks.append(timed(f"certificate[{j.name}]", lambda i=i: check_certificate(doc, i, spec)))
        checks.append(timed(f"law[{j.name}]", lambda i=i: check_law(doc, i, spec.sample_time)))
    return checks


def _compile_checks(
    doc: dict[str, Any],
    name: str,
    joints: list[DiscreteJoint],
    design_sha: str,
    root: Path,
    has_cc: bool,
) -> list[Check]:
    """The C of both precisions written to ``root/<precision>`` and compiled strictly (a
    failed check per precision without a C compiler)."""
    checks: list[Check] = []
    for prec in ("float32", "float64"):
        d = root / prec
        d.mkdir(parents=True, exist_ok=True)
        h, c = render(name, joints, prec, design_sha[:16], doc["spec_sha256"][:16])
        (d / f"{name}.h").write_text(h)
        (d / f"{name}.c").write_text(c)
        if not has_cc:
            checks.append(Check(f"compile[{prec}]", False, None, None, "no C compiler (gcc)"))
            continue

        checks.append(
            timed(f"compile[{prec}]", lambda d=d, prec=prec: check_compile(d, name, prec))
        )
    return checks


def _code_checks(
    session: Session,
    name: str,
    joints: list[DiscreteJoint],
    root: Path,
    require_pil: bool,
) -> list[Check]:
    """The written C's symbols, its sanitizer run, back to back against the interpreted
    program in both precisions, and on the Cortex-M4F (skipped, and failed only with
    ``require_pil``, without the toolchain)."""
    from seadesign.embedded.pil.run import available

    spec = session.spec
    checks = [
        timed("symbols", lambda: check_symbols(root / "float32", name)),
        timed("sanitizers", lambda: check_sanitizers(root / "float64", name)),
    ]
    Y, R = trajectory(spec, len(joints), session)
    for prec in ("float64", "float32"):
        checks.append(
            timed(
                f"back_to_back[{prec}]",
                lambda prec=prec: check_back_to_back(
                    name, joints, spec, prec, Y, R, (root / prec / f"{name}.c").read_text()
                ),
            )
        )
    if available():
        checks.append(timed("pil[float32]", lambda: check_pil(name, joints, Y, R, root)))
    else:
        checks.append(
            Check(
                "pil[float32]",
                not require_pil,
                None,
                None,
                "SKIPPED: no arm-none-eabi-gcc / qemu-system-arm (install them, "
                "see scripts/setup.sh)",
            )
        )
    return checks


def _loop_checks(
    doc: dict[str, Any],
    session: Session,
    name: str,
    joints: list[DiscreteJoint],
    root: Path,
    require_pil: bool,
) -> list[Check]:
    """The compiled controllers in their loops: the arm-level law's own C and the energy
    certificate (collocated arms), each joint on its bench, and per scenario the coupled arm,
    the closed loop and the requirements."""
    from seadesign.embedded.pil.run import available
    from seadesign.spec.arm_control import ArmControl

    spec = session.spec
    checks: list[Check] = []
    if ArmControl.of(spec.data).collocated:  # the arm-level law's own C (arm_checks)
        from seadesign.verification.arm_checks import arm_checks

        checks += arm_checks(session, name, root, available(), require_pil)
        checks.append(timed("energy[arm]", lambda: check_energy(doc, session)))
    for i, joint in enumerate(joints):
        checks.append(
            timed(
                f"running[{spec.joints[i].name}]",
                lambda i=i, joint=joint: check_running(i, session, joint, name),
            )
        )
    for sc in spec.scenarios:
        if spec.data.get("robot") is not None and len(spec.joints) > 1:
            checks.append(timed(f"coupled[{sc.name}]", lambda sc=sc: check_coupled(session, sc)))
        checks.append(
            timed(f"closed_loop[{sc.name}]", lambda sc=sc: check_closed_loop(session, sc))
        )
        if sc.requirements:
            checks.append(
                timed(f"requirements[{sc.name}]", lambda sc=sc: check_requirements(session, sc))
            )
    return checks


def verify(
    doc: dict[str, Any],
    design_sha: str,
    out: Path | None = None,
    require_pil: bool = False,
    plant: str = "casadi",
) -> list[Check]:
    """Run every check on a design document; generated code goes to ``out`` (or a temp dir).
    ``plant``: the engine of the closed loops (``closed_loop[...]``, ``requirements[...]``,
    ``closed_loop[arm/float32]``); the coupled checks linearise the CasADi model."""
    warnings.simplefilter("ignore")
    spec = validate_spec(doc["spec"], "design.json", doc.get("robot_urdf"))
    name = spec.name
    session = Session(spec, plant)
    checks = _design_checks(doc, session)
    joints = discrete_joints(doc)
    for i, joint in enumerate(joints):
        checks.append(
            timed(
                f"sampled[{spec.joints[i].name}]",
                lambda i=i, joint=joint: check_sampled(doc, i, session, joint),
            )
        )
    tmp = tempfile.TemporaryDirectory(prefix="seadesign-verify-")
    root = out if out is not None else Path(tmp.name)
    has_cc = shutil.which("gcc") is not None
    checks += _compile_checks(doc, name, joints, design_sha, root, has_cc)
    if has_cc:
        checks += _code_checks(session, name, joints, root, require_pil)
        checks += _loop_checks(doc, session, name, joints, root, require_pil)
    tmp.cleanup()
    return checks
