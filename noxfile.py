"""nox sessions. They run in the active environment (``bash scripts/setup.sh`` makes .venv;
run ``.venv/bin/nox -s NAME``), so they need no network and see exactly what the CLI sees."""

from __future__ import annotations

import nox

nox.options.default_venv_backend = "none"
nox.options.sessions = ["lint", "typecheck", "tests"]


@nox.session
def tests(session: nox.Session) -> None:
    """The whole test suite."""
    session.run("python", "-m", "pytest", *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff: lint and formatting."""
    session.run("ruff", "check", ".")
    session.run("ruff", "format", "--check", ".")


@nox.session
def typecheck(session: nox.Session) -> None:
    """mypy (strict) on the package."""
    session.run("mypy")


@nox.session
def bench(session: nox.Session) -> None:
    """Wall times of whole commands, with a breakdown (not part of the tests)."""
    session.run("python", "bench/bench_cli.py", *session.posargs)
