"""``generate_c``: a design's controller as C99 for a microcontroller (``Firmware``).

One header and one source named after the spec (``<name>.h``, ``<name>.c``: the per-joint law
of Eqs. (15)-(16) with the DOb of Eqs. (9)-(12), discretised); for a spec whose robot.control is
collocated also the arm-level law (``<name>_arm.h/.c``) and its contact-force law
(``<name>_arm_force.h/.c``, around ``<name>_force.h/.c`` where the spec's joints are not in
force mode). Every symbol is prefixed, there is no dynamic memory, and the bytes are
reproducible: they depend on the design and the precision only.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from seadesign.api.designs import Design, as_design

if TYPE_CHECKING:
    from seadesign.spec.spec import Spec

#: The C real types the exporter writes.
PRECISIONS = ("float32", "float64")


@dataclass(frozen=True)
class Firmware:
    """The generated C files (name -> bytes) of one design at one precision."""

    name: str
    precision: str
    files: dict[str, bytes] = field(repr=False)

    def write(self, directory: str | Path) -> list[Path]:
        """Write every file into ``directory`` atomically; the paths written."""
        from seadesign.outputs import write_files

        return write_files(Path(directory), self.files)

    def to_json(self) -> str:
        """The files' names, sizes and SHA-256s as JSON (the C itself is in ``files``)."""
        import hashlib
        import json

        listing = {
            n: {"bytes": len(b), "sha256": hashlib.sha256(b).hexdigest()}
            for n, b in sorted(self.files.items())
        }
        return json.dumps({"name": self.name, "precision": self.precision, "files": listing})

    def __repr__(self) -> str:
        return f"<Firmware {self.name!r} {self.precision}: {', '.join(sorted(self.files))}>"


def generate_c(design: Design | Spec | str | Path, precision: str = "float32") -> Firmware:
    """Export the discrete controller of ``design`` (a ``Design``, a design.json, or a spec,
    which is synthesised first) as C99 of ``precision`` (``float32`` or ``float64``).

    >>> import seadesign as sd
    >>> fw = sd.generate_c(sd.synthesize("specs/bench_sea.yaml"))
    >>> sorted(fw.files)
    ['bench_sea.c', 'bench_sea.h']
    """
    from seadesign.errors import Problem, SpecError

    if precision not in PRECISIONS:
        raise SpecError([Problem("precision", f"must be one of {', '.join(PRECISIONS)}")])
    d = as_design(design)
    from seadesign.embedded.codegen.emit import render
    from seadesign.embedded.codegen.load import discrete_joints

    doc, name = d.document, d.name
    stamps = (d.sha256[:16], doc["spec_sha256"][:16])
    h, c = render(name, discrete_joints(doc, d.source), precision, *stamps)
    files = {f"{name}.h": h.encode(), f"{name}.c": c.encode()}
    from seadesign.spec.arm_control import ArmControl

    spec = d.spec
    if ArmControl.of(spec.data).collocated:
        files.update(_arm_files(name, spec, doc["arm_control"]["settings"], precision, stamps))
    return Firmware(name, precision, files)


def _arm_files(
    name: str, spec: Spec, settings: dict[str, Any], precision: str, stamps: tuple[str, str]
) -> dict[str, bytes]:
    """The arm-level law's C with the gains synth designed (design.json's, not designed
    again), and its contact-force law around the joints in force mode: ``<name>`` itself when
    the spec declares them so (the design carries and certifies them), else designed here in
    force mode as ``<name>_force``."""
    from seadesign.design.arm.gains import spec_with_control
    from seadesign.design.pipeline import design as design_joints
    from seadesign.design.pipeline import discretise
    from seadesign.embedded.codegen.arm import render_arm, render_arm_force
    from seadesign.embedded.codegen.emit import render
    from seadesign.spec.modes import spec_for_modes
    from seadesign.spec.spec import Mode

    spec = spec_with_control(spec, settings)
    ha, ca = render_arm(name, spec, precision, *stamps)
    files = {f"{name}_arm.h": ha.encode(), f"{name}_arm.c": ca.encode()}
    inner = name
    if any(j.mode is not Mode.FORCE for j in spec.joints):
        inner = f"{name}_force"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            force = design_joints(spec_for_modes(spec, (Mode.FORCE,) * len(spec.joints)))
        fj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in force.joints]
        hf, cf = render(inner, fj, precision, *stamps)
        files.update({f"{inner}.h": hf.encode(), f"{inner}.c": cf.encode()})
    hw, cw = render_arm_force(name, spec, precision, stamps, inner)
    files.update({f"{name}_arm_force.h": hw.encode(), f"{name}_arm_force.c": cw.encode()})
    return files
