"""``seadesign verify SPEC|DESIGN``: certificates, codegen, compile, sanitizers, SIL; exit 0 only
if every check holds (1 if one fails, 2 on bad input)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from seadesign.cli.common import err, guarded, require_plant, single_threaded_blas, table

if TYPE_CHECKING:  # types only: the checks load when the command runs
    from seadesign.verify.check import Check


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
    pil: Annotated[
        bool, typer.Option("--pil", help="Fail (not skip) without the Cortex-M toolchain/QEMU.")
    ] = False,
    sweep: Annotated[
        int | None,
        typer.Option(
            "--sweep",
            help="Also sweep N drawn plants (seed: the spec's actual.seed) and gate each "
            "requirement's yield on its min_yield (yield[scenario.joint]).",
        ),
    ] = None,
    plant: Annotated[
        str,
        typer.Option(
            help="Engine of the closed-loop checks (closed_loop, requirements): casadi or "
            "mujoco (needs seadesign[mujoco]; exit 2 without it).",
        ),
    ] = "casadi",
) -> None:
    """Verify a design end to end: re-checked certificates and law, generated C compiled strictly
    and under sanitizers, back-to-back and closed-loop SIL against the Python reference."""
    single_threaded_blas()
    with guarded():
        from seadesign.verify.gate import verify as run_verify

        require_plant(plant)
        doc, sha = _design_document(target)
        yields = _yield_checks(doc, target, sweep)
        checks = run_verify(doc, sha, out, require_pil=pil, plant=plant) + yields
        print(_checks_table(checks))
        _write_formats(checks, doc, junit, json_out)
        failed = [c for c in checks if not c.passed]
        if failed:
            err(
                f"verify: {len(failed)} of {len(checks)} checks failed: "
                + ", ".join(c.name for c in failed)
            )
            raise typer.Exit(code=1)
        print(f"verify: all {len(checks)} checks passed")


def _design_document(target: Path) -> tuple[dict[str, Any], str]:
    """The design document to verify and its SHA-256: a design.json as written (of its bytes),
    or the document of a spec designed here, fragile joints kept (of its JSON text)."""
    from seadesign.embedded.codegen.load import load_design

    if target.suffix == ".json":
        doc, sha = load_design(target)
    else:
        import hashlib

        from seadesign.design.adjustment import robust_design
        from seadesign.design.document import document, dumps
        from seadesign.spec.spec import load_spec

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # A joint whose sampled loop does not hold is designed anyway and marked
            # fragile, so that every check runs and sampled[...] fails with the others.
            text = dumps(document(robust_design(load_spec(target), "fragile")))
        import json

        doc, sha = json.loads(text), hashlib.sha256(text.encode()).hexdigest()
    return doc, sha


def _yield_checks(doc: dict[str, Any], target: Path, sweep: int | None) -> list[Check]:
    """``--sweep N``: the yield checks of N drawn plants (seed: the spec's actual.seed, one
    worker per core); none without it, a ``SpecError`` (exit 2) on N <= 0."""
    if sweep is not None and sweep <= 0:
        from seadesign.errors import Problem, SpecError

        raise SpecError([Problem("--sweep", f"must be a positive integer, got {sweep}")])
    yields = []
    if sweep is not None:  # first: a spec without a min_yield is refused before the rest
        from seadesign.spec.spec import validate_spec
        from seadesign.verify.sweep import yield_checks

        s = validate_spec(doc["spec"], str(target), doc.get("robot_urdf"))
        seed = s.actual_seed
        from seadesign.cores import available_cores

        yields = yield_checks(s, sweep, seed, available_cores())
    return yields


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


def _write_formats(
    checks: list[Check], doc: dict[str, Any], junit: Path | None, json_out: Path | None
) -> None:
    """The checks as JUnit XML (``--junit``) and as JSON (``--json``), where asked for."""
    from seadesign.outputs import write_files
    from seadesign.verify.formats import as_json
    from seadesign.verify.formats import junit as to_junit

    if junit is not None:
        write_files(junit.parent, {junit.name: to_junit(checks, doc["spec"]["name"]).encode()})
    if json_out is not None:
        write_files(json_out.parent, {json_out.name: as_json(checks).encode()})
