"""The one guard for unexpected errors: every command runs inside it.

A ``SeadesignError`` is an answer (exit 1 or 2, handled by ``common.guarded``); anything else
that escapes a command is a bug of seadesign or of a library under it. The user then gets one
line, ``internal error: <type>: <message>``, the path of a report holding the full traceback
(under ``seadesign.cache.cache_dir("errors")``), how to report it, and exit code
``EXIT_INTERNAL_ERROR`` (3). With ``seadesign --debug`` or ``SEADESIGN_DEBUG=1`` the traceback
is printed instead of written. typer's own exceptions (bad options, ``typer.Exit``, Ctrl-C)
pass through untouched: they are not errors of ours.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import ParamSpec, TypeVar

import typer

from seadesign.cache import cache_dir
from seadesign.errors import EXIT_BROKEN_PIPE, EXIT_INTERNAL_ERROR

P = ParamSpec("P")
R = TypeVar("R")

#: The environment variable that asks for tracebacks on the console (any of these values).
DEBUG_ENV = "SEADESIGN_DEBUG"
DEBUG_VALUES = ("1", "true", "yes", "on")
#: Libraries whose versions go into a report: the ones whose behaviour the numbers depend on.
REPORTED_PACKAGES = (
    "numpy", "scipy", "casadi", "cvxpy", "clarabel", "control", "adam-robotics",
    "mujoco", "rerun-sdk", "typer", "dask",
)  # fmt: skip
#: The command line's own exceptions (an exit, a usage error, Ctrl-C): answers, not bugs.
PASS_THROUGH = (typer.Exit, typer.Abort, typer.BadParameter)
#: Where to report.
REPORT_TO = "please report it to the seadesign maintainers with that file and your spec"


#: ``--debug`` of the current invocation (set by the app's callback before every command, so an
#: in-process caller running several commands does not carry one command's flag into the next).
_debug_option = [False]


def set_debug_option(value: bool) -> None:
    _debug_option[0] = value


#: ``--quiet`` of the current invocation (set by the app's callback, as ``--debug``).
_quiet_option = [False]


def set_quiet_option(value: bool) -> None:
    _quiet_option[0] = value


def quiet_requested() -> bool:
    """Whether the user asked for ``--quiet``: only errors and warnings, on stderr."""
    return _quiet_option[0]


def debug_requested() -> bool:
    """Whether the user asked for tracebacks: ``--debug`` or ``SEADESIGN_DEBUG``."""
    return _debug_option[0] or os.environ.get(DEBUG_ENV, "").strip().lower() in DEBUG_VALUES


def _versions() -> str:
    lines = []
    for name in ("seadesign", *REPORTED_PACKAGES):
        try:
            lines.append(f"  {name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            lines.append(f"  {name} (not installed)")
    return "\n".join(lines)


def write_report(text: str) -> Path:
    """Write ``text`` to a new file under the cache's ``errors`` folder; its path. Raises
    ``OSError`` if it cannot be written (the caller then prints the traceback instead)."""
    folder = cache_dir("errors")
    folder.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    path = folder / f"{stamp}-{os.getpid()}.txt"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def report(exc: BaseException, argv: list[str]) -> None:
    """Tell the user about an unexpected exception, on stderr (``EXIT_INTERNAL_ERROR`` follows)."""
    tb = "".join(traceback.format_exception(exc))
    message = str(exc).strip().splitlines()
    head = f"internal error: {type(exc).__name__}: {message[0] if message else '(no message)'}"
    if debug_requested():
        sys.stderr.write(tb)
        sys.stderr.write(f"{head}\n  this is a bug in seadesign: {REPORT_TO}\n")
        return
    now = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    body = (
        f"seadesign internal error report, {now}\n"
        f"command: seadesign {' '.join(argv)}\n"
        f"python {platform.python_version()} on {platform.platform()}\n"
        f"versions:\n{_versions()}\n\n{tb}"
    )
    try:
        where = f"the full traceback is in {write_report(body)}"
    except OSError as err:
        sys.stderr.write(tb)
        where = f"the traceback is above (no report could be written: {err})"
    sys.stderr.write(
        f"{head}\n  {where} (run with --debug or {DEBUG_ENV}=1 to see it here)\n"
        f"  this is a bug in seadesign: {REPORT_TO}\n"
    )


def _quiet_stdout() -> None:
    """After the reader closed stdout: point it at the null device, so that the interpreter's
    flush at exit does not fail again (Python's documentation, signal module, "Note on
    SIGPIPE"). Nothing to do where stdout is no file (a test runner's buffer)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def guarded_command(command: Callable[P, R]) -> Callable[P, R]:
    """``command`` run inside the guard: an unexpected exception becomes ``report`` and exit
    code 3, whichever way the app is run (console script, ``python -m``, typer's test runner).
    ``functools.wraps`` keeps the signature typer reads the options from."""

    @functools.wraps(command)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except PASS_THROUGH:
            raise
        except BrokenPipeError:
            _quiet_stdout()
            raise typer.Exit(EXIT_BROKEN_PIPE) from None
        except Exception as exc:
            report(exc, sys.argv[1:])
            raise typer.Exit(EXIT_INTERNAL_ERROR) from None

    return run
