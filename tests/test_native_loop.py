"""The closed loop in C (``sim.native_loop``) is the Python loop of ``simulate``: the same run of
a compiled controller on a compiled plant, bit for bit, with payloads landing mid-run, a
fractional actuation delay (two segments per period), float32 firmware arithmetic, the
contact-force law and progress reports (the stretches between them)."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.sim import simulate as simulate_mod
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.sweep_samples import sample_spec
from seadesign.spec.spec import Spec, validate_spec
from seadesign.verification.sweep import task

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")

ROOT = Path(__file__).resolve().parents[1]
#: Seconds each scenario runs here (its payloads land at half of it).
DURATION = 2.5
#: Arrays of a result compared bit for bit.
FIELDS = (
    "x",
    "y",
    "motor_torque",
    "saturated",
    "controlled",
    "measured_controlled",
    "disturbance",
    "points",
    "contact_force",
    "contact_normal_force",
    "demand",
)


def _short(name: str, scenario: str) -> tuple[Spec, Any]:
    """The bundled spec ``name`` with only ``scenario``, cut to DURATION s."""
    path = ROOT / "specs" / name
    data = yaml.safe_load(path.read_text())
    data["scenarios"] = [sc for sc in data["scenarios"] if sc["name"] == scenario]
    sc = data["scenarios"][0]
    sc["duration"], sc["settle"] = DURATION, DURATION / 2
    for p in sc.get("payloads", []):
        p["time"] = DURATION / 2
    for ref in [*sc["references"], *([sc["contact_force"]] if "contact_force" in sc else [])]:
        if ref["type"] == "step":  # the steps that end within the run
            ref["steps"] = [s for s in ref["steps"] if s["time"] + ref["transition"] < DURATION]
    spec = validate_spec(data, str(path))
    return spec, spec.scenarios[0]


@pytest.mark.parametrize(
    ("name", "scenario", "precision"),
    [
        ("planar3.yaml", "tracking", "float64"),
        ("planar3.yaml", "force_soft", "float32"),
        ("planar3_stiff.yaml", "regulation", "float64"),
    ],
)
def test_native_loop_is_the_python_loop(
    name: str, scenario: str, precision: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    warnings.simplefilter("ignore")
    spec, sc = _short(name, scenario)
    job = task.prepare(spec, [sc], seed=5, precision=precision)
    sj = job.scenarios[0]
    sample = sample_spec(sj.spec, job.seed, 2)
    ctrl = task._controller(job, sj)
    used: list[bool] = []
    original = simulate_mod.native_loop

    def spy(*args: Any) -> Any:
        loop = original(*args)
        used.append(loop is not None)
        return loop

    monkeypatch.setattr(simulate_mod, "native_loop", spy)
    reports: list[float] = []
    fast = simulate_mod.simulate(
        sample, sc, ctrl, build_plant(sample, sc), progress=reports.append, native=True
    )
    after = (ctrl.flags.copy(), ctrl.returned)
    slow = simulate_mod.simulate(sample, sc, ctrl, build_plant(sample, sc), native=False)
    assert used == [True]  # the first run was the C loop, the second the Python one
    assert reports[-1] == 1.0 and len(reports) > 50
    for field in FIELDS:
        a, b = getattr(fast, field), getattr(slow, field)
        assert (a is None) == (b is None), field
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=field)
    np.testing.assert_array_equal(after[0], ctrl.flags)
    assert after[1] == ctrl.returned
    assert np.isfinite(fast.x).all() and np.abs(fast.motor_torque).max() > 0.0


def test_a_python_controller_keeps_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """Controllers without a compiled step (here the arm-level law in CasADi) run as before."""
    from seadesign.sim.registry import make_controller
    from seadesign.sim.runs import Designs

    warnings.simplefilter("ignore")
    spec, sc = _short("planar3.yaml", "regulation")
    d = Designs(spec).for_scenario(sc)
    used: list[bool] = []
    original = simulate_mod.native_loop
    monkeypatch.setattr(
        simulate_mod, "native_loop", lambda *a: used.append(original(*a) is not None)
    )
    simulate_mod.simulate(d.spec, sc, make_controller("arm-collocated", d, sc))
    assert used == [False]
