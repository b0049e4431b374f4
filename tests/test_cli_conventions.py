"""The command line's conventions: ``--version``, ``--quiet``, renamed options with their old
names as deprecated aliases, ``codegen`` given a spec, ``simulate`` without scenarios, and no
colour under ``NO_COLOR``."""

from __future__ import annotations

import os
import pty
import re
import subprocess
import sys
import warnings
from pathlib import Path

from typer.testing import CliRunner, Result

from seadesign import __version__
from seadesign.cli.main import app

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
runner = CliRunner()


def invoke(*args: str | Path) -> Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return runner.invoke(app, [str(a) for a in args])


def test_version() -> None:
    r = invoke("--version")
    assert r.exit_code == 0 and r.stdout == f"seadesign {__version__}\n"


def test_quiet_prints_nothing_but_writes(tmp_path: Path) -> None:
    """``-q``: no table, no notes, no 'wrote' line, only the warnings; the files are the
    answer."""
    r = invoke("-q", "synth", SPECS / "bench_sea.yaml", "-o", tmp_path / "d", "--no-report")
    assert r.exit_code == 0, r.stderr
    assert r.stdout == ""
    assert all(line.startswith("warning:") for line in r.stderr.splitlines())
    assert (tmp_path / "d" / "design.json").is_file()
    loud = invoke("synth", SPECS / "bench_sea.yaml", "-o", tmp_path / "e", "--no-report")
    assert "wrote" in loud.stdout and "joint1" in loud.stdout


def test_quiet_keeps_errors(tmp_path: Path) -> None:
    r = invoke("-q", "sweep", SPECS / "bench_scenarios.yaml", "--draws", "0", "--all")
    assert r.exit_code == 2 and "--draws" in r.stderr and r.stdout == ""


def test_old_option_names_work_with_a_note() -> None:
    """An old name is accepted, says it is deprecated, and its errors name the option the user
    typed; the old and the new name with different values are refused."""
    r = invoke("sweep", SPECS / "bench_scenarios.yaml", "--samples", "0", "--all")
    assert r.exit_code == 2
    assert "note: --samples is deprecated, use --draws" in r.stderr
    assert "--samples: must be a positive integer" in r.stderr
    r = invoke("verify", SPECS / "bench_sea.yaml", "--sweep", "0")
    assert r.exit_code == 2 and "--sweep: must be a positive integer" in r.stderr
    assert "use --yield-draws" in r.stderr
    r = invoke("simulate", SPECS / "bench_sea.yaml", "--engine", "mujoco", "--plant", "casadi")
    assert r.exit_code == 2 and "--plant: is the old name of --engine" in r.stderr
    r = invoke("simulate", SPECS / "bench_scenarios.yaml", "--sample", "-1", "--all")
    assert r.exit_code == 2 and "--sample: must be >= 0" in r.stderr
    helps = invoke("simulate", "--help").stdout + invoke("verify", "--help").stdout
    assert "--engine" in helps and "--require-pil" in helps and "--yield-draws" in helps
    assert "--plant" not in helps and "--pil " not in helps and "--sweep" not in helps


def test_codegen_given_a_spec_synthesises_it_first(tmp_path: Path) -> None:
    """The C from a spec is the C from synth's design.json of it, byte for byte."""
    r = invoke("codegen", SPECS / "bench_sea.yaml", "-o", tmp_path / "from_spec")
    assert r.exit_code == 0, r.stderr
    assert "is a spec, not a design: synthesising it first" in r.stderr
    invoke("synth", SPECS / "bench_sea.yaml", "-o", tmp_path / "d", "--no-report")
    r = invoke("codegen", tmp_path / "d" / "design.json", "-o", tmp_path / "from_design")
    assert r.exit_code == 0 and "synthesising" not in r.stderr
    for name in ("bench_sea.c", "bench_sea.h"):
        a = (tmp_path / "from_spec" / name).read_bytes()
        assert a == (tmp_path / "from_design" / name).read_bytes()


def test_simulate_without_scenarios_says_it_runs_the_defaults(tmp_path: Path) -> None:
    r = invoke("simulate", SPECS / "bench_sea.yaml", "--json", tmp_path / "m.json")
    assert r.exit_code == 0, r.stderr
    assert "the spec defines no scenarios: running the default step and sine" in r.stderr
    assert "default_step" in r.stdout and "default_sine" in r.stdout
    r = invoke("simulate", SPECS / "bench_sea.yaml", "--scenario", "x")
    assert r.exit_code == 2 and "--scenario: the spec defines no scenarios" in r.stderr


def test_synth_report_directory(tmp_path: Path) -> None:
    """``synth --report DIR`` puts report.md there and design.json in ``--out``."""
    out, rep = tmp_path / "d", tmp_path / "r"
    r = invoke("synth", SPECS / "bench_sea.yaml", "-o", out, "--report", rep)
    assert r.exit_code == 0, r.stderr
    assert (out / "design.json").is_file() and (rep / "report.md").is_file()
    assert not (out / "report.md").exists()
    r = invoke("synth", SPECS / "bench_sea.yaml", "-o", out, "--report", rep, "--no-report")
    assert r.exit_code == 2


#: SGR colour parameters: 30-37, 39, 40-47, 49, 90-97, 100-107, and 38/48 (256 and RGB).
COLOUR = re.compile(r"\x1b\[(?:[0-9;]*;)?(?:3[0-9]|4[0-9]|9[0-7]|10[0-7])(?:;[0-9;]*)?m")


def _help_on_a_terminal(env: dict[str, str]) -> str:
    """``seadesign --help`` with a pseudo-terminal as its stdout (where colour is allowed)."""
    master, slave = pty.openpty()
    cmd = [sys.executable, "-m", "seadesign.cli.main", "--help"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=slave, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed its side
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=60)
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def test_no_color_is_respected() -> None:
    """No colour on a terminal with ``NO_COLOR`` (no-color.org), nor on a pipe; the help is
    plain text, so brackets in it survive (rich markup took ``[mujoco]`` for a tag)."""
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "FORCE_COLOR")}
    env["TERM"] = "xterm-256color"
    on_tty = _help_on_a_terminal({**env, "NO_COLOR": "1"})
    assert "Usage:" in on_tty and not COLOUR.search(on_tty)
    piped = subprocess.run(
        [sys.executable, "-m", "seadesign.cli.main", "simulate", "--help"],
        cwd=ROOT, env=env, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "\x1b[" not in piped
    assert "seadesign[mujoco]" in " ".join(piped.split())


def test_a_closed_pipe_is_not_an_internal_error() -> None:
    """``seadesign schema | head``: the reader leaving early ends the command quietly with
    ``EXIT_BROKEN_PIPE``, not with an internal error's report."""
    from seadesign.errors import EXIT_BROKEN_PIPE

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte
    cmd = [sys.executable, "-m", "seadesign.cli.main", "schema"]
    proc = subprocess.run(cmd, cwd=ROOT, stdout=write, stderr=subprocess.PIPE, check=False)
    os.close(write)
    assert proc.returncode == EXIT_BROKEN_PIPE, proc.stderr
    assert b"internal error" not in proc.stderr and b"Traceback" not in proc.stderr
