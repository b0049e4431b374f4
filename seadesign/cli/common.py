"""Shared plumbing of the commands: turning seadesign errors into messages and exit codes."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

import typer

from seadesign.errors import SeadesignError


def err(text: str) -> None:
    """Print to stderr."""
    sys.stderr.write(text.rstrip("\n") + "\n")


@contextmanager
def guarded() -> Iterator[None]:
    """Report a SeadesignError on stderr and exit with its code, without a traceback."""
    try:
        yield
    except SeadesignError as e:
        err(f"error: {e}")
        raise typer.Exit(code=e.exit_code) from None
    except KeyboardInterrupt:
        err("interrupted")
        raise typer.Exit(code=130) from None


def table(headers: list[str], rows: list[list[str]]) -> str:
    """A plain, aligned text table."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def line(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    out = [line(headers), line(["-" * w for w in widths])]
    out += [line(r) for r in rows]
    return "\n".join(out)


def require_plant(plant: str) -> None:
    """Refuse a ``--plant`` that names no engine of ``plants.engines.PLANTS``, and the MuJoCo
    engine without its extra (``mujoco_plant.require``): both exit 2."""
    from seadesign.errors import Problem, SpecError
    from seadesign.plants.engines import PLANTS

    if plant not in PLANTS:
        raise SpecError([Problem("--plant", f"must be one of {', '.join(PLANTS)}, got {plant!r}")])
    if plant == "mujoco":
        from seadesign.plants.mujoco_plant import require

        require()


def single_threaded_blas() -> None:
    """One OpenBLAS thread per process, unless the user set it: the commands' matrices are small
    and their processes already fill the cores (LMI, figure and simulation workers), so a
    second BLAS thread only spins against them; the sampled certificate of planar3 took 0.5-5 s
    with two threads and 0.08 s with one (same bytes). Read when numpy loads, so only effective
    before that (not when the command runs in a process that has numpy already)."""
    import os
    import sys

    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
