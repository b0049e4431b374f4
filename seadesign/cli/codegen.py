"""``seadesign codegen DESIGN -o DIR``: export the controller as C99 (<name>.h, <name>.c; and
<name>_arm.h, <name>_arm.c, the arm-level law, for a spec whose robot.control is collocated)."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from seadesign.cli.common import guarded


class Precision(StrEnum):
    float32 = "float32"
    float64 = "float64"


def codegen(
    design: Annotated[
        Path,
        typer.Argument(help="design.json written by synth.", metavar="DESIGN", show_default=False),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path("firmware"),
    precision: Annotated[Precision, typer.Option(help="C real type.")] = Precision.float32,
) -> None:
    """Export the discrete controller of DESIGN as C99: one header and one source named after
    the spec, every symbol prefixed, no dynamic memory, byte-for-byte reproducible."""
    with guarded():
        from seadesign.embedded.codegen.emit import render
        from seadesign.embedded.codegen.load import discrete_joints, load_design
        from seadesign.outputs import write_files

        doc, sha = load_design(design)
        joints = discrete_joints(doc, str(design))
        name = doc["spec"]["name"]
        h, c = render(name, joints, precision.value, sha[:16], doc["spec_sha256"][:16])
        files = {f"{name}.h": h.encode(), f"{name}.c": c.encode()}
        from seadesign.spec.arm_control import ArmControl
        from seadesign.spec.spec import validate_spec

        spec = validate_spec(doc["spec"], str(design), doc.get("robot_urdf"))
        if ArmControl.of(spec.data).collocated:
            from seadesign.design.arm.gains import spec_with_control

            # the gains synth designed (design.json), not designed again
            spec = spec_with_control(spec, doc["arm_control"]["settings"])
            import warnings

            from seadesign.design.pipeline import design as design_joints
            from seadesign.design.pipeline import discretise
            from seadesign.embedded.codegen.arm import render_arm, render_arm_force
            from seadesign.spec.modes import spec_for_modes
            from seadesign.spec.spec import Mode

            stamps = (sha[:16], doc["spec_sha256"][:16])
            ha, ca_ = render_arm(name, spec, precision.value, *stamps)
            files.update({f"{name}_arm.h": ha.encode(), f"{name}_arm.c": ca_.encode()})
            # Contact tasks: the contact-force law (<name>_arm_force) around the joints in
            # force mode: <name> itself when the spec declares them so (design.json carries
            # and certifies them), else designed here in force mode as <name>_force.
            inner = name
            if any(j.mode is not Mode.FORCE for j in spec.joints):
                inner = f"{name}_force"
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    modes = (Mode.FORCE,) * len(spec.joints)
                    force = design_joints(spec_for_modes(spec, modes))
                fj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in force.joints]
                hf, cf = render(inner, fj, precision.value, *stamps)
                files.update({f"{inner}.h": hf.encode(), f"{inner}.c": cf.encode()})
            hw, cw = render_arm_force(name, spec, precision.value, stamps, inner)
            files.update({f"{name}_arm_force.h": hw.encode(), f"{name}_arm_force.c": cw.encode()})
        write_files(out, files)
    print(f"wrote {', '.join(str(out / f) for f in files)} ({precision.value})")
