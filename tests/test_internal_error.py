"""The guard for unexpected errors (``seadesign.cli.internal``): one line, a report file holding
the traceback, exit code 3; ``--debug`` and ``SEADESIGN_DEBUG=1`` print the traceback instead;
bad input stays exit 2 with its path-precise message."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from seadesign.errors import EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR

from .test_cli import SPECS, assert_no_traceback, invoke

SPEC = SPECS / "bench_sea.yaml"
REPORT_RE = re.compile(r"the full traceback is in (\S+\.txt)")


@pytest.fixture
def broken_stage(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """A spec loader that fails as a bug would; the cache in ``tmp_path``; returns the cache."""
    import seadesign.spec.spec

    def load_spec(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("float division by zero\nsecond line")

    monkeypatch.setattr(seadesign.spec.spec, "load_spec", load_spec)
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("SEADESIGN_DEBUG", raising=False)
    return tmp_path / "cache"


def test_an_unexpected_exception_is_one_line_a_report_and_exit_3(broken_stage: Path) -> None:
    result = invoke("check", SPEC)
    assert result.exit_code == EXIT_INTERNAL_ERROR == 3
    lines = result.stderr.splitlines()
    assert lines[0] == "internal error: ZeroDivisionError: float division by zero"
    assert "report it" in result.stderr and "--debug" in result.stderr
    assert_no_traceback(result)
    found = REPORT_RE.search(result.stderr)
    assert found is not None, result.stderr
    report = Path(found.group(1))
    assert report.parent == broken_stage / "errors"
    text = report.read_text()
    assert "Traceback (most recent call last)" in text
    assert "ZeroDivisionError: float division by zero" in text
    assert "in load_spec" in text  # the frame that raised
    assert re.search(r"^  numpy \d", text, re.MULTILINE)  # the versions, for the bug report
    assert [p.name for p in report.parent.iterdir()] == [report.name]  # no temporary left


@pytest.mark.parametrize("how", ["option", "environment"])
def test_debug_prints_the_traceback(
    broken_stage: Path, monkeypatch: pytest.MonkeyPatch, how: str
) -> None:
    if how == "environment":
        monkeypatch.setenv("SEADESIGN_DEBUG", "1")
        result = invoke("check", SPEC)
    else:
        result = invoke("--debug", "check", SPEC)
    assert result.exit_code == EXIT_INTERNAL_ERROR
    assert "Traceback (most recent call last)" in result.stderr
    assert "internal error: ZeroDivisionError: float division by zero" in result.stderr
    assert not (broken_stage / "errors").exists()
    if how == "option":  # the option belongs to that invocation only
        again = invoke("check", SPEC)
        assert "Traceback" not in again.stderr and REPORT_RE.search(again.stderr)


def test_an_unwritable_cache_prints_the_traceback(
    broken_stage: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("SEADESIGN_CACHE", str(blocker))
    result = invoke("check", SPEC)
    assert result.exit_code == EXIT_INTERNAL_ERROR
    assert "Traceback (most recent call last)" in result.stderr
    assert "no report could be written" in result.stderr


def test_the_console_entry_point_exits_3(
    broken_stage: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from seadesign.cli.main import run

    monkeypatch.setattr(sys, "argv", ["seadesign", "check", str(SPEC)])
    with pytest.raises(SystemExit) as exit_:
        run()
    assert exit_.value.code == EXIT_INTERNAL_ERROR
    err = capsys.readouterr().err
    assert err.startswith("internal error: ZeroDivisionError:")
    found = REPORT_RE.search(err)
    assert found is not None
    assert f"command: seadesign check {SPEC}" in Path(found.group(1)).read_text()


def test_bad_input_stays_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(SPEC.read_text().replace("stiffness:", "stiffness: -5.0 #", 1))
    result = invoke("check", bad)
    assert result.exit_code == EXIT_BAD_INPUT
    assert "stiffness: must be > 0" in result.stderr
    assert "internal error" not in result.stderr
    assert_no_traceback(result)


def test_usage_errors_are_not_internal_errors() -> None:
    result = invoke("synth", SPEC, "--no-such-option")
    assert result.exit_code == 2
    assert "internal error" not in result.stderr
