"""Shared plumbing of the commands: turning seadesign errors into messages and exit codes."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, TypeVar

import typer

from seadesign.cli.internal import quiet_requested
from seadesign.errors import SeadesignError

T = TypeVar("T")

if TYPE_CHECKING:
    from seadesign.spec.scenarios import Scenario
    from seadesign.spec.spec import Spec


def err(text: str) -> None:
    """Print to stderr: errors and warnings (also under ``--quiet``)."""
    sys.stderr.write(text.rstrip("\n") + "\n")


def note(text: str) -> None:
    """Print to stderr what informs without asking for action (notes, timings, progress):
    nothing under ``--quiet``."""
    if not quiet_requested():
        err(text)


def say(text: str) -> None:
    """Print a command's report to stdout (tables, what was written): nothing under
    ``--quiet``, where the exit code and the files are the answer."""
    if not quiet_requested():
        sys.stdout.write(text.rstrip("\n") + "\n")


def spec_notes(spec: Spec) -> None:
    """The spec's notes and warnings (``Spec.notes``: a torque limit taken from the URDF, a
    reference outside its joint limits) on stderr, as ``check`` prints them on stdout; the
    notes are left out under ``--quiet``, the warnings are not."""
    for line in spec.notes:
        (err if line.startswith("warning") else note)(line)


def renamed(old: str, new: str, old_value: T | None, value: T, default: T) -> tuple[T, str]:
    """An option renamed from ``old`` to ``new`` (the old name is kept as a hidden alias): the
    value given and the name it was given under. Using the old name prints a one-line
    deprecation note; giving both with different values is refused (exit 2)."""
    from seadesign.errors import Problem, SpecError

    if old_value is None:
        return value, new
    if value not in (default, old_value):
        raise SpecError([Problem(old, f"is the old name of {new}: give one of them")])
    err(f"note: {old} is deprecated, use {new}")
    return old_value, old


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


def select_scenarios(spec: Spec, scenario: list[str] | None, all_: bool) -> list[Scenario]:
    """The scenarios a command runs, in the spec's order: ``--all``, the ``--scenario`` ones,
    or the spec's only one. Both options at once, an unknown name, or neither with several
    scenarios to choose from are refused (exit 2), each naming the option and the spec's
    scenarios; so is a spec without scenarios. (simulate and sweep share this rule.)"""
    from seadesign.errors import Problem, SpecError

    names = [sc.name for sc in spec.scenarios]
    if not names:
        raise SpecError([Problem("scenarios", "the spec defines no scenarios")], spec.source)
    listed = ", ".join(names)
    if scenario and all_:
        message = f"give --scenario NAME or --all, not both (scenarios: {listed})"
        raise SpecError([Problem("--scenario", message)], spec.source)
    if scenario:
        unknown = [n for n in scenario if n not in names]
        if unknown:
            message = f"unknown scenario {', '.join(unknown)} (the spec has: {listed})"
            raise SpecError([Problem("--scenario", message)], spec.source)
        return [sc for sc in spec.scenarios if sc.name in scenario]
    if all_ or len(names) == 1:
        return list(spec.scenarios)
    message = f"choose --scenario NAME or --all (scenarios: {listed})"
    raise SpecError([Problem("--scenario", message)], spec.source)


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
