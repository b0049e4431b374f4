"""The Python API (``seadesign.api``, re-exported by ``seadesign``): from a spec file to a
verified design and its C files without the command line; typed results with ``to_json`` and
a readable ``repr``; the documented exceptions, never ``SystemExit``; a light import."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import seadesign as sd

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"


@pytest.fixture(scope="module")
def bench_design() -> sd.Design:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sd.synthesize(SPECS / "bench_sea.yaml")


def test_spec_to_verified_design_and_c(bench_design: sd.Design, tmp_path: Path) -> None:
    """The whole path through the API alone: load, synthesise, write, read back, export the C
    and verify what was written; the file's SHA-256 is the in-memory design's, so the C from
    either is the same bytes."""
    spec = sd.load_spec(SPECS / "bench_sea.yaml")
    assert isinstance(spec, sd.Spec) and spec.name == "bench_sea"
    d = bench_design
    assert d.holds and {c.name for c in d.certificates} == {"lmi[joint1]", "sampled[joint1]"}
    d.write(tmp_path / "design")
    loaded = sd.load_design(tmp_path / "design" / "design.json")
    assert loaded.sha256 == d.sha256 and loaded.document == d.document
    fw = sd.generate_c(loaded)
    assert fw.files == sd.generate_c(d).files
    written = fw.write(tmp_path / "c")
    assert sorted(p.name for p in written) == ["bench_sea.c", "bench_sea.h"]
    assert b"bench_sea_step" in (tmp_path / "c" / "bench_sea.c").read_bytes()
    v = sd.verify(loaded)
    assert v.passed, [c.name for c in v.failed]
    assert v.check("sampled[joint1]").passed and v.check("running[joint1]").passed
    doc = json.loads(v.to_json())
    assert doc["passed"] and len(doc["checks"]) == len(v.checks)
    assert "<testsuite" in v.to_junit()


def test_results_say_what_they_hold(bench_design: sd.Design) -> None:
    """Readable reprs, and ``to_json`` that parses (the design's is its canonical text)."""
    assert repr(bench_design).startswith("<Design 'bench_sea': 1 joint(s), 2/2 certificates hold")
    assert json.loads(bench_design.to_json()) == bench_design.document
    fw = sd.generate_c(bench_design, "float64")
    assert repr(fw) == "<Firmware 'bench_sea' float64: bench_sea.c, bench_sea.h>"
    assert json.loads(fw.to_json())["files"]["bench_sea.c"]["bytes"] > 0


def test_simulate_without_scenarios_runs_the_default_step_and_sine() -> None:
    """A spec without scenarios simulates the default references verify closes joints on."""
    sim = sd.simulate(SPECS / "bench_sea.yaml")
    assert sim.defaulted
    assert [r.scenario.name for r in sim.runs] == ["default_step", "default_sine"]
    step = sim.metrics["scenarios"]["default_step"]["controllers"]
    (metrics,) = step.values()
    m = metrics["joints"]["joint1"]
    # The step is 0.05 rad: after the certified settling time its error is a small fraction.
    assert m["max_error"] < 0.02 * 0.05 + 1e-4
    assert json.loads(sim.to_json()) == sim.metrics
    assert repr(sim).startswith("<Simulation 'bench_sea': 2 run(s)")


def test_errors_are_exceptions_not_exits(tmp_path: Path) -> None:
    """Bad input raises ``SpecError`` (a ``ValueError``) naming the field; an option out of
    range too; nothing raises ``SystemExit``."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: 1\nname: x\nsample_time: -1\njoints: []\n")
    with pytest.raises(sd.SpecError) as e:
        sd.load_spec(bad)
    assert "sample_time" in str(e.value) and isinstance(e.value, ValueError)
    with pytest.raises(sd.SpecError, match="engine"):
        sd.simulate(SPECS / "bench_sea.yaml", engine="bullet")
    with pytest.raises(sd.SpecError, match="draws"):
        sd.sweep(SPECS / "bench_scenarios.yaml", 0)
    with pytest.raises(sd.SpecError, match="precision"):
        sd.generate_c(SPECS / "bench_sea.yaml", "float16")
    with pytest.raises(sd.SpecError, match="unknown scenario"):
        sd.simulate(SPECS / "bench_scenarios.yaml", ["nope"])


def test_import_is_light_and_the_api_loads_on_first_use() -> None:
    """``import seadesign`` loads none of the numerics; the first use of an API name does."""
    code = (
        "import sys, seadesign\n"
        "print('numpy' in sys.modules, 'seadesign.api' in sys.modules)\n"
        "seadesign.load_spec\n"
        "print('seadesign.api' in sys.modules)\n"
        "print(sorted(n for n in seadesign.__all__ if n not in dir(seadesign)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split("\n")
    assert out[:3] == ["False False", "True", "[]"]
    # No stage package shares a name with the API: importing every stage (as the commands do)
    # leaves ``seadesign.verify`` and ``seadesign.sweep`` the functions.
    import seadesign.verification.gate

    assert callable(sd.verify) and callable(sd.sweep) and callable(sd.simulate)
    import seadesign.api

    assert set(seadesign.api.__all__) == sd.API and set(sd.__all__) >= sd.API
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        sd.nope  # noqa: B018
