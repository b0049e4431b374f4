"""``seadesign verify SPEC|DESIGN``: certificates, codegen, compile, sanitizers, SIL; exit 0 only
if every check holds (1 if one fails, 2 on bad input)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from seadesign.cli.common import err, guarded, renamed, say, single_threaded_blas, table
from seadesign.errors import Problem, SpecError

if TYPE_CHECKING:  # types only: the checks load when the command runs
    from seadesign.api import Verification
    from seadesign.verification.check import Check


def verify(
    target: Annotated[
        Path,
        typer.Argument(
            help="A spec (YAML) or a design.json.", metavar="SPEC|DESIGN", show_default=False
        ),
    ],
    junit: Annotated[Path | None, typer.Option(help="Write JUnit XML.")] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write the checks as JSON.")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Keep the generated C here.")] = None,
    require_pil: Annotated[
        bool,
        typer.Option(
            "--require-pil",
            help="Fail (not skip) the processor-in-the-loop checks without the Cortex-M "
            "toolchain and QEMU.",
        ),
    ] = False,
    pil: Annotated[bool, typer.Option("--pil", hidden=True)] = False,
    yield_draws: Annotated[
        int | None,
        typer.Option(
            "--yield-draws",
            help="Also sweep N drawn plants (seed: the spec's actual.seed) and gate each "
            "requirement's yield on its min_yield (yield[scenario.joint]).",
        ),
    ] = None,
    sweep: Annotated[int | None, typer.Option("--sweep", hidden=True)] = None,
    engine: Annotated[
        str,
        typer.Option(
            "--engine",
            help="Engine of the closed-loop checks (closed_loop, requirements): casadi or "
            "mujoco (needs seadesign[mujoco]; exit 2 without it).",
        ),
    ] = "casadi",
    plant: Annotated[str | None, typer.Option("--plant", hidden=True)] = None,
) -> None:
    """Verify a design end to end: re-checked certificates and law, generated C compiled strictly
    and under sanitizers, back-to-back and closed-loop SIL against the Python reference."""
    single_threaded_blas()
    with guarded():
        from seadesign.api import verify as run
        from seadesign.api.engines import require_engine

        engine, engine_option = renamed("--plant", "--engine", plant, engine, "casadi")
        require_engine(engine, engine_option)
        require_pil, _ = renamed("--pil", "--require-pil", pil or None, require_pil, False)
        draws, draws_option = renamed("--sweep", "--yield-draws", sweep, yield_draws, None)
        if draws is not None and draws <= 0:
            message = f"must be a positive integer, got {draws}"
            raise SpecError([Problem(draws_option, message)])
        v = run(target, keep_c=out, require_pil=bool(require_pil), engine=engine,
                yield_draws=draws)  # fmt: skip
        say(_checks_table(list(v.checks)))
        _write_formats(v, junit, json_out)
        if not v.passed:
            failed = v.failed
            err(
                f"verify: {len(failed)} of {len(v.checks)} checks failed: "
                + ", ".join(c.name for c in failed)
            )
            raise typer.Exit(code=1)
        say(f"verify: all {len(v.checks)} checks passed")


def _checks_table(checks: list[Check]) -> str:
    """Every check's result, value against its limit, time and detail, as verify prints it."""
    rows = [
        [
            c.name,
            "ok" if c.passed else "FAIL",
            "-" if c.value is None else f"{c.value:.3g}",
            "-" if c.limit is None else f"{c.limit:.3g}",
            f"{c.seconds:.2f}",
            c.detail[:70],
        ]
        for c in checks
    ]
    return table(["check", "result", "value", "limit", "s", "detail"], rows)


def _write_formats(v: Verification, junit: Path | None, json_out: Path | None) -> None:
    """The checks as JUnit XML (``--junit``) and as JSON (``--json``), where asked for."""
    from seadesign.outputs import write_files

    if junit is not None:
        write_files(junit.parent, {junit.name: v.to_junit().encode()})
    if json_out is not None:
        write_files(json_out.parent, {json_out.name: v.to_json().encode()})
