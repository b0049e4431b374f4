"""``seadesign codegen DESIGN -o DIR``: export the controller as C99 (<name>.h, <name>.c; and
<name>_arm.h, <name>_arm.c, the arm-level law, for a spec whose robot.control is collocated).
Given a spec instead of a design, it synthesises the spec first (as ``synth`` would, refusing
what synth refuses) and says so."""

from __future__ import annotations

import warnings
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from seadesign.cli.common import guarded, note, say, single_threaded_blas


class Precision(StrEnum):
    float32 = "float32"
    float64 = "float64"


def codegen(
    design: Annotated[
        Path,
        typer.Argument(
            help="design.json written by synth (or a spec, synthesised first).",
            metavar="DESIGN|SPEC",
            show_default=False,
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path("firmware"),
    precision: Annotated[Precision, typer.Option(help="C real type.")] = Precision.float32,
) -> None:
    """Export the discrete controller of DESIGN as C99: one header and one source named after
    the spec, every symbol prefixed, no dynamic memory, byte-for-byte reproducible."""
    single_threaded_blas()
    with guarded():
        from seadesign.api import generate_c, load_design, synthesize
        from seadesign.api.designs import is_design_file
        from seadesign.outputs import check_destination

        check_destination(out)
        if is_design_file(design):
            d = load_design(design)
        else:
            note(
                f"note: {design} is a spec, not a design: synthesising it first (as "
                "`seadesign synth` does; the design itself is not written)"
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d = synthesize(design)
        fw = generate_c(d, precision.value)
        fw.write(out)
    say(f"wrote {', '.join(str(out / f) for f in fw.files)} ({precision.value})")
