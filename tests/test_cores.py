"""The default number of worker processes (``seadesign.cores``)."""

from __future__ import annotations

import os

import pytest

from seadesign.cores import WORKERS_ENV, available_cores
from seadesign.errors import EXIT_BAD_INPUT, SpecError

from .test_cli import SPECS, assert_no_traceback, invoke


def test_the_cap_is_taken(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(WORKERS_ENV, " 3 ")
    assert available_cores() == 3


def test_without_a_cap_the_usable_cores_count(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(WORKERS_ENV, raising=False)
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert available_cores() == usable >= 1


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5"])
def test_a_bad_cap_is_bad_input(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv(WORKERS_ENV, value)
    with pytest.raises(SpecError, match=f"{WORKERS_ENV}: must be a positive integer"):
        available_cores()


def test_a_bad_cap_reaches_the_user_as_exit_2(
    monkeypatch: pytest.MonkeyPatch, tmp_path: object
) -> None:
    monkeypatch.setenv(WORKERS_ENV, "many")
    result = invoke("synth", SPECS / "bench_sea.yaml", "-o", f"{tmp_path}/d", "--no-report")
    assert result.exit_code == EXIT_BAD_INPUT
    assert f"{WORKERS_ENV}: must be a positive integer, got 'many'" in result.stderr
    assert_no_traceback(result)
