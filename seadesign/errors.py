"""Exceptions of seadesign and the exit codes the command line maps them to.

Every domain exception also subclasses a builtin so that callers who do not know seadesign can
still catch it sensibly (``SpecError`` is a ``ValueError``).

Exit codes (documented in the README and used by every command):

* ``EXIT_OK`` (0): success.
* ``EXIT_DESIGN_FAILED`` (1): the input was valid but a design could not be found, or a
  certificate did not re-check.
* ``EXIT_BAD_INPUT`` (2): the input was refused (bad spec, unreadable file, bad option).
* ``EXIT_INTERNAL_ERROR`` (3): an unexpected exception, a bug of seadesign or of a library
  under it (``seadesign.cli.internal``: one line, and the traceback in a report file).
* 130: interrupted (Ctrl-C).
* ``EXIT_BROKEN_PIPE`` (141, 128 + SIGPIPE, what a shell reports for a writer the signal
  ended): the reader of the output went away (``seadesign schema | head``); nothing printed.
"""

from __future__ import annotations

from dataclasses import dataclass

EXIT_OK = 0
EXIT_DESIGN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL_ERROR = 3
EXIT_BROKEN_PIPE = 141


@dataclass(frozen=True)
class Problem:
    """One problem found in an input, located by the path of the field it concerns."""

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class SeadesignError(Exception):
    """Base class of every error seadesign raises on purpose."""

    exit_code = EXIT_DESIGN_FAILED


class SpecError(SeadesignError, ValueError):
    """A spec (or another input file) was refused; carries every problem found at once."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, problems: list[Problem], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        lines = "\n".join(f"  {p}" for p in self.problems)
        n = len(self.problems)
        super().__init__(f"{head}{n} problem{'s' if n != 1 else ''}:\n{lines}")

    def __reduce__(self) -> tuple[type, tuple[list[Problem], str]]:
        return (type(self), (self.problems, self.source))


class OutputError(SeadesignError, OSError):
    """An output could not be written (exit code 2: the destination is the user's to fix)."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: cannot write: {reason}")

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class MissingDependencyError(SeadesignError, ImportError):
    """An option needs an optional dependency that is not installed (exit code 2: a bad option
    for this installation); the message names the extra that provides it."""

    exit_code = EXIT_BAD_INPUT


class ModelError(SpecError):
    """A joint's parameters give a model that cannot be trusted numerically (refused as input)."""


class DesignError(SeadesignError, RuntimeError):
    """A valid spec for which no design satisfying its requirements was found."""

    exit_code = EXIT_DESIGN_FAILED

    def __init__(self, joint: str, message: str, diagnosis: str = "") -> None:
        self.joint = joint
        self.diagnosis = diagnosis
        text = f"joint {joint}: {message}"
        if diagnosis:
            text += f"\n  diagnosis: {diagnosis}"
        self.message = message
        super().__init__(text)

    def __reduce__(self) -> tuple[type, tuple[str, str, str]]:
        return (type(self), (self.joint, self.message, self.diagnosis))


class CertificateError(DesignError):
    """A solver returned a result whose certificate did not re-check independently."""
