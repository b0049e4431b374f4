"""nox sessions. They run with the interpreter that runs nox (``bash scripts/setup.sh`` makes
.venv; run ``.venv/bin/nox -s NAME``), so they need no network and see exactly what the CLI
sees."""

from __future__ import annotations

import sys

import nox

nox.options.default_venv_backend = "none"
nox.options.sessions = ["lint", "typecheck", "tests"]


@nox.session
def tests(session: nox.Session) -> None:
    """The whole test suite."""
    session.run(sys.executable, "-m", "pytest", *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff: lint and formatting."""
    session.run(sys.executable, "-m", "ruff", "check", ".")
    session.run(sys.executable, "-m", "ruff", "format", "--check", ".")


@nox.session
def typecheck(session: nox.Session) -> None:
    """mypy (strict) on the package."""
    session.run(sys.executable, "-m", "mypy")


@nox.session
def verify(session: nox.Session) -> None:
    """``seadesign verify`` on every bundled spec (all pass)."""
    from pathlib import Path

    failed = []
    for spec in sorted(Path("specs").glob("*.yaml")):
        try:
            session.run(
                sys.executable,
                "-m",
                "seadesign.cli.main",
                "verify",
                str(spec),
                "--junit",
                f"build/verify/{spec.stem}.xml",
            )
        except nox.command.CommandFailed:
            failed.append(spec.name)
    if failed:
        session.error(f"verify failed for {', '.join(failed)}")


@nox.session
def bench(session: nox.Session) -> None:
    """Wall times of whole commands, with a breakdown (not part of the tests)."""
    session.run(sys.executable, "bench/bench_cli.py", *session.posargs)
    session.run(sys.executable, "bench/bench_sim.py")
    session.run(sys.executable, "bench/bench_c.py")
    session.run(sys.executable, "bench/bench_sweep.py")
    session.run(sys.executable, "bench/bench_mujoco.py")
