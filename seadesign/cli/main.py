"""The ``seadesign`` command. Each command lives in its own module and imports what it needs
only when it runs, so that ``seadesign --help`` stays instant."""

from __future__ import annotations

import gc

import typer

from seadesign.cli import check, codegen, schema, simulate, sweep, synth, verify

app = typer.Typer(
    name="seadesign",
    help=(
        "Robust motion controller synthesis for compliant robots driven by series elastic "
        "actuators: spec -> Brunovsky form -> second-order DOb -> LMI-certified gains.\n\n"
        "Exit codes: 0 success, 1 design failed or a certificate did not re-check, 2 bad input."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("check")(check.check)
app.command("schema")(schema.schema)
app.command("synth")(synth.synth)
app.command("simulate")(simulate.simulate)
app.command("codegen")(codegen.codegen)
app.command("verify")(verify.verify)
app.command("sweep")(sweep.sweep)


def run() -> None:
    try:
        app()
    finally:
        # Exempt everything alive from the collector: the interpreter's collections at exit would
        # otherwise traverse every object the heavy libraries made (~0.2 s after synth's imports).
        gc.freeze()


if __name__ == "__main__":
    run()
