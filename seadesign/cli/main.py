"""The ``seadesign`` command. Each command lives in its own module and imports what it needs
only when it runs, so that ``seadesign --help`` stays instant."""

from __future__ import annotations

import gc
from typing import Annotated

import typer

from seadesign.cli import check, codegen, schema, simulate, sweep, synth, verify
from seadesign.cli.internal import (
    DEBUG_ENV,
    guarded_command,
    set_debug_option,
    set_quiet_option,
)

app = typer.Typer(
    name="seadesign",
    help=(
        "Robust motion controller synthesis for compliant robots driven by series elastic "
        "actuators: spec -> Brunovsky form -> second-order DOb -> LMI-certified gains.\n\n"
        "Exit codes: 0 success, 1 design failed or a certificate did not re-check, 2 bad input, "
        "3 internal error (a bug: the message says where its report is), 130 interrupted.\n\n"
        "Shell completion: seadesign --install-completion (bash, zsh, fish, PowerShell)."
    ),
    no_args_is_help=True,
    add_completion=True,
    # Plain help, as click prints it: with rich's markup "seadesign[mujoco]" and
    # "yield[scenario.joint]" lost their brackets' content (taken for style tags), and rich
    # is not imported for --help (faster). No colour at all, so NO_COLOR holds by itself.
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
)


def _print_version(value: bool) -> None:
    """``--version``: the version, then exit (eager: before any command's options)."""
    if value:
        from seadesign import __version__

        typer.echo(f"seadesign {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    debug: Annotated[
        bool,
        typer.Option(
            "--debug",
            help=f"On an internal error, print the full traceback (as {DEBUG_ENV}=1 does).",
        ),
    ] = False,
    quiet: Annotated[
        bool,
        typer.Option(
            "--quiet",
            "-q",
            help="Print only errors and warnings (on stderr): for scripts, which read the "
            "exit code and the files written.",
        ),
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_version,
            is_eager=True,
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """Options of every command (before the command's name: seadesign -q synth SPEC)."""
    set_debug_option(debug)
    set_quiet_option(quiet)


app.command("check")(guarded_command(check.check))
app.command("schema")(guarded_command(schema.schema))
app.command("synth")(guarded_command(synth.synth))
app.command("simulate")(guarded_command(simulate.simulate))
app.command("codegen")(guarded_command(codegen.codegen))
app.command("verify")(guarded_command(verify.verify))
app.command("sweep")(guarded_command(sweep.sweep))


def run() -> None:
    try:
        app(prog_name="seadesign")  # also under python -m seadesign.cli.main
    finally:
        # Exempt everything alive from the collector: the interpreter's collections at exit would
        # otherwise traverse every object the heavy libraries made (~0.2 s after synth's imports).
        gc.freeze()


if __name__ == "__main__":
    run()
