"""The CLI reference, generated from the typer application when the site is built.

``typer.main.get_command(seadesign.cli.main.app)`` is the command tree the shell runs; this
module walks it (the group's own options, then every command and sub-group in the order the
group lists them) and prints, per command, its help text, its usage line and a table of its
parameters with the help records the command's own ``--help`` prints (names, value type,
default, required). A hidden command or parameter is left out, as ``--help`` leaves it out; a
deprecated one is marked. The page ``reference/cli.md`` holds the marker line :data:`MARKER`,
which the ``source-read`` hook below replaces with the generated text."""

from __future__ import annotations

import inspect
from typing import Any

from spec_reference import escape

#: The line of a page that the generated reference replaces.
MARKER = "<!-- generated: CLI reference -->"
#: The page that holds it.
DOCNAME = "reference/cli"


def label(path: list[str]) -> str:
    """The reference target of a command's section, e.g. ``cli-synth``."""
    return "cli-" + ("-".join(path[1:]) or "global")


def paragraphs(text: str | None) -> list[str]:
    """A help text as Markdown paragraphs: click's conventions (blank lines part paragraphs,
    a ``\\b`` line keeps its paragraph's line breaks) with every line's markup escaped."""
    out = []
    for block in inspect.cleandoc(text or "").split("\n\n"):
        lines = [line for line in block.splitlines() if line.strip()]
        if lines and lines[0].strip() == "\b":
            out.append("  \n".join(escape(line) for line in lines[1:]))
        elif lines:
            out.append(" ".join(escape(line.strip()) for line in lines))
    return out


def _cell(text: str) -> str:
    return escape(" ".join(text.split()))


def parameter_rows(command: Any, ctx: Any) -> list[str]:
    """The table rows of a command's parameters: what ``--help`` shows for each one that is
    not hidden, marked when deprecated."""
    rows = []
    for param in command.get_params(ctx):
        record = param.get_help_record(ctx)
        if record is None or getattr(param, "hidden", False):
            continue
        names, help_text = record
        if getattr(param, "deprecated", False):
            help_text = f"**Deprecated.** {help_text}"
        kind = "argument" if param.param_type_name == "argument" else "option"
        rows.append(f"| `{names.replace('|', chr(92) + '|')}` | {kind} | {_cell(help_text)} |")
    return rows


def command_section(command: Any, ctx: Any, path: list[str]) -> list[str]:
    """One command's section: heading, help, usage, parameters; then its sub-commands."""
    name = " ".join(path)
    title = f"`{name}`" + (" (deprecated)" if getattr(command, "deprecated", False) else "")
    level = "#" * min(len(path), 4)
    lines = [f"({label(path)})=", f"{level} {title}" if len(path) > 1 else "## Global options"]
    lines += ["", *(p + "\n" for p in paragraphs(command.help))]
    usage = " ".join(command.collect_usage_pieces(ctx))
    lines += [f"Usage: `{name} {usage}`", ""]
    rows = parameter_rows(command, ctx)
    if rows:
        lines += ["| parameter | kind | help |", "|---|---|---|", *rows, ""]
    for sub_name in getattr(command, "list_commands", lambda _ctx: [])(ctx):
        sub = command.get_command(ctx, sub_name)
        if sub is None or getattr(sub, "hidden", False):
            continue
        sub_ctx = sub.context_class(sub, info_name=sub_name, parent=ctx)
        lines += command_section(sub, sub_ctx, [*path, sub_name])
    return lines


def render(app: Any, prog: str = "seadesign") -> str:
    """The whole generated reference of a typer application."""
    import typer  # noqa: TID251 (the reference reads typer's command tree; it imports no CLI)

    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name=prog)
    return "\n".join(command_section(root, ctx, [prog]))


def _cli_page() -> str:
    from seadesign.cli.main import app as cli_app

    return render(cli_app)


def setup(app: Any) -> dict[str, Any]:
    from generated_page import register

    return register(app, DOCNAME, MARKER, _cli_page)
