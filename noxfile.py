"""nox sessions. They run with the interpreter that runs nox (``bash scripts/setup.sh`` makes
.venv, exactly uv.lock; run ``.venv/bin/nox -s NAME``), so they need no network and see exactly
what the CLI sees. The exception is ``latest``: it resolves the newest releases that
pyproject.toml admits into .nox/latest (network needed) and runs the checks there; it is how the
lock gets refreshed (README, "Refreshing the lock"), not part of CI."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import nox

nox.options.default_venv_backend = "none"
nox.options.sessions = ["lint", "typecheck", "docs", "tests"]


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
def docs(session: nox.Session) -> None:
    """The documentation site (docs/), with warnings as errors (a broken link, reference,
    anchor or toctree entry fails): the HTML in build/docs/html, then every example on the
    pages and in the docstrings run as doctests. ``-E`` reads every page again, so the
    generated references follow the code."""
    for builder in ("html", "doctest"):
        session.run(
            sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", builder,
            "docs", f"build/docs/{builder}",
        )  # fmt: skip


@nox.session
def verify(session: nox.Session) -> None:
    """``seadesign verify`` on every bundled spec; a spec whose requirements have a
    ``min_yield`` with ``--yield-draws 200`` (the yield gate over 200 drawn plants)."""
    from pathlib import Path

    failed = []
    for spec in sorted(Path("specs").glob("*.yaml")):
        gate = ["--yield-draws", "200"] if "min_yield" in spec.read_text() else []
        try:
            session.run(
                sys.executable,
                "-m",
                "seadesign.cli.main",
                "verify",
                str(spec),
                *gate,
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
    session.run(sys.executable, "bench/bench_joints.py")


#: The extras the lock covers, so the newest resolution covers the same.
EXTRAS = ".[dev,mujoco,dask,docs]"


def _lock_versions() -> dict[str, set[str]]:
    """Package name -> the versions uv.lock pins (several where markers fork)."""
    lock = tomllib.loads(Path("uv.lock").read_text())
    out: dict[str, set[str]] = {}
    for p in lock["package"]:
        if "version" in p:
            out.setdefault(p["name"], set()).add(p["version"])
    return out


def _newer_than_lock(freeze: str) -> list[str]:
    """The installed packages (``uv pip freeze`` lines) whose version the lock does not pin."""
    pinned, rows = _lock_versions(), []
    for line in freeze.splitlines():
        name, sep, version = line.partition("==")
        if not sep:
            continue
        key = name.strip().lower().replace("_", "-")
        if version not in pinned.get(key, set()):
            was = ", ".join(sorted(pinned.get(key, set()))) or "not in the lock"
            rows.append(f"  {key}: {was} -> {version}")
    return rows


@nox.session
def latest(session: nox.Session) -> None:
    """The newest releases pyproject.toml admits, in .nox/latest: lint, type check, tests.

    Prints every package whose newest version differs from uv.lock, then runs each check and
    reports all of them. Green here means ``uv lock --upgrade`` is safe to commit."""
    uv = str(Path(sys.executable).parent / "uv")  # the lock's own uv
    env = Path(".nox", "latest")
    py = str(env / "bin" / "python")
    session.run(uv, "venv", "--quiet", "--clear", "--python", sys.executable, str(env))
    session.run(
        uv, "pip", "install", "--quiet", "--compile-bytecode", "--python", py, "--upgrade",
        "-e", EXTRAS,
    )  # fmt: skip
    freeze = session.run(uv, "pip", "freeze", "--python", py, silent=True) or ""
    rows = _newer_than_lock(str(freeze))
    session.log("newest releases that differ from uv.lock:\n" + ("\n".join(rows) or "  none"))
    checks = {
        "ruff check": [py, "-m", "ruff", "check", "."],
        "ruff format": [py, "-m", "ruff", "format", "--check", "."],
        "mypy": [py, "-m", "mypy"],
        "pytest": [py, "-m", "pytest", "-n", "auto", *session.posargs],
    }
    failed = []
    for name, command in checks.items():
        try:
            session.run(*command)
        except nox.command.CommandFailed:
            failed.append(name)
    if failed:
        session.error(f"on the newest releases, failed: {', '.join(failed)}")
    session.log("all checks pass on the newest releases: refresh with .venv/bin/uv lock --upgrade")
