"""One rule for choosing scenarios (``cli.common.select_scenarios``), shared by simulate and
sweep: ``--all``, the named ones, or the only one; both options at once, an unknown name, or
neither among several scenarios is bad input naming ``--scenario``."""

from __future__ import annotations

import pytest

from seadesign.errors import EXIT_BAD_INPUT

from .test_cli import SPECS, assert_no_traceback, invoke

SPEC = SPECS / "planar3.yaml"  # several scenarios, an uncertainty box


@pytest.mark.parametrize("command", [["simulate"], ["sweep", "-n", "2"]])
@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            ["--all", "--scenario", "regulation"],
            "--scenario: give --scenario NAME or --all, not both",
        ),
        (["--scenario", "nope"], "--scenario: unknown scenario nope (the spec has: regulation"),
        ([], "--scenario: choose --scenario NAME or --all (scenarios: regulation"),
    ],
)
def test_simulate_and_sweep_refuse_alike(
    command: list[str], options: list[str], message: str
) -> None:
    result = invoke(*command, SPEC, *options)
    assert result.exit_code == EXIT_BAD_INPUT, result.stderr
    assert message in result.stderr
    assert_no_traceback(result)
