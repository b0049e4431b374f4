"""The preview (``implementation.preview``): the spec field, the bang ahead of a predicted
excess of the wrist's torque on a drawn planar3 whose regulation reference needs 45 N m of its
40, and the motor identification it predicts with (``design.arm.preview``)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.design.arm import preview
from seadesign.design.arm.collocated_controller import CollocatedController
from seadesign.design.arm.preview import BANG_STATES, STATE_PER_JOINT
from seadesign.errors import SpecError
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.simulate import simulate
from seadesign.sim.sweep_samples import drawn_parameters, sample_spec
from seadesign.spec.spec import load_spec, validate_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"

#: planar3's draw (campaign seed 7) whose wrist needs the most torque at its last regulation
#: step: 45.2 N m of its 40 for 0.092 s (the engineering notes' worst draw).
WORST_DRAW = 5
#: The wrist's share of the error without preview that the bang must at least remove.
REQUIRED_CUT = 0.4
#: How close the identified motor inertia must come to the draw's (relative): the regression
#: on the matched estimate along the first steps recovers it to ~0.1 % here; the friction and
#: hysteresis the model leaves out bias it by less than this.
INERTIA_TOL = 0.02


def _planar3(preview: float) -> Any:
    data = yaml.safe_load((SPECS / "planar3.yaml").read_text())
    data["robot"]["urdf"] = str(SPECS / data["robot"]["urdf"])
    data["implementation"]["preview"] = preview
    data["scenarios"] = [s for s in data["scenarios"] if s["name"] == "regulation"]
    return validate_spec(data, str(SPECS / "planar3.yaml"))


def test_preview_is_a_whole_number_of_samples() -> None:
    """A preview between samples names the field and the nearest whole number of samples."""
    with pytest.raises(SpecError) as e:
        _planar3(0.04035)
    text = str(e.value)
    assert "implementation.preview" in text and "0.0405" in text
    with pytest.raises(SpecError, match=r"implementation\.preview"):
        _planar3(-0.01)
    assert _planar3(0.04).preview == 80
    assert load_spec(SPECS / "bench_sea.yaml").preview == 0


def _run(spec: Any) -> tuple[Any, CollocatedController, np.ndarray]:
    """The worst draw's regulation with the Python law, and the law's preview state per step."""
    sp = sample_spec(spec, 7, WORST_DRAW)
    sc = sp.scenarios[0]
    ctrl = CollocatedController(spec)
    states: list[np.ndarray] = []
    step = ctrl.step

    def recording(y: np.ndarray, r: np.ndarray) -> np.ndarray:
        u = step(y, r)
        if ctrl.preview:
            states.append(ctrl.state[ctrl.slices["pv"]].copy())
        return u

    ctrl.step = recording  # type: ignore[method-assign]
    res = simulate(sp, sc, ctrl, build_plant(sp, sc))
    return res, ctrl, np.array(states)


@pytest.fixture(scope="module")
def runs() -> dict[float, Any]:
    return {h: _run(_planar3(h)) for h in (0.0, 0.04)}


def test_the_bang_cuts_the_worst_draws_wrist_error(runs: dict[float, Any]) -> None:
    """Without preview the wrist's error at its infeasible step is what no causal law without
    preview avoids (18 mrad); 40 ms ahead the bang shares the deficit before and after, and
    the other joints do not get worse."""
    errors = {}
    for h, (res, _, _) in runs.items():
        after = res.t >= res.settle_time
        errors[h] = np.abs(res.error[after]).max(axis=0)
    assert errors[0.04][2] < (1.0 - REQUIRED_CUT) * errors[0.0][2]
    assert np.all(errors[0.04][:2] <= errors[0.0][:2] * (1.0 + 1e-3))
    _, ctrl, pv = runs[0.04]
    wrist = pv[:, STATE_PER_JOINT * 2 : STATE_PER_JOINT * 3]
    fired = np.flatnonzero(np.diff((wrist[:, 2] >= 0).astype(int)) == 1)
    assert fired.size >= 1  # the excess was seen ahead: a bang was planned
    assert ctrl.preview == 80


def test_the_motor_identification_recovers_the_draw(runs: dict[float, Any]) -> None:
    """The identified wrist motor inertia is the draw's; the shoulder, whose reference never
    asks more than it has, gets no bang."""
    _, _, pv = runs[0.04]
    spec = _planar3(0.04)
    drawn = drawn_parameters(sample_spec(spec, 7, WORST_DRAW))
    J_nominal = spec.joints[2].nominal.motor_inertia
    theta = pv[-1, STATE_PER_JOINT * 2 + BANG_STATES]
    assert abs(J_nominal * (1.0 + theta) / drawn["wrist.motor_inertia"] - 1.0) < INERTIA_TOL
    shoulder = pv[:, :STATE_PER_JOINT]
    assert np.all(shoulder[:, 2] < 0)  # no bang pending, ever


#: How far the law with a preview (its bang off) may differ from the law without one, per step
#: on the same measurements, N m: the delay line's ``tau_0 + m tau_1`` against ``tau(m)`` is a
#: different order of the same sums (measured 1e-9 N m after 2 s of motion).
ROUND_OFF = 1e-7


def test_with_the_bang_off_the_delay_line_changes_nothing(
    runs: dict[float, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Given the jet ``P`` samples ahead, the law's torques equal those of the law given the jet
    of ``t`` to round-off (``reference_delay``): the delay line carries the inverse dynamics
    exactly, the payload estimate of ``t`` included."""
    monkeypatch.setattr(preview, "LEAD_SHARE", 0.0)  # no lead: the bang never fires
    res, _, _ = runs[0.0]
    spec0, spec = _planar3(0.0), _planar3(0.04)
    plain, ahead = CollocatedController(spec0), CollocatedController(spec)
    P = ahead.preview
    Y, R = res.y, res.r
    plain.reset(Y[0])
    ahead.reset(Y[0])
    worst = 0.0
    for k in range(0, Y.shape[0] - P):
        worst = max(worst, float(np.abs(plain.step(Y[k], R[k]) - ahead.step(Y[k], R[k + P])).max()))
    assert worst < ROUND_OFF


def test_the_yardstick_is_below_the_law(runs: dict[float, Any]) -> None:
    """The report's yardstick: on the worst draw the least any law with the preview reaches
    (an LP) is below what the law reached, and below the bound without preview."""
    from seadesign.sim.torque_bound import yardstick_notes

    res, _, _ = runs[0.04]
    notes = yardstick_notes(sample_spec(_planar3(0.04), 7, WORST_DRAW), [res])
    assert len(notes) == 1 and "wrist" in notes[0]
    law, bound, without = (float(w) for w in re.findall(r"([\d.]+) (?:mrad|without)", notes[0]))
    assert bound < law < without


def test_a_preview_no_law_uses_is_noted() -> None:
    """The per-joint laws take the reference at ``t``: a preview on such a spec is said, not
    silently ignored."""
    data = yaml.safe_load((SPECS / "bench_sea.yaml").read_text())
    data.setdefault("implementation", {})["preview"] = 10 * data["sample_time"]
    spec = validate_spec(data, str(SPECS / "bench_sea.yaml"))
    assert any("implementation.preview" in n for n in spec.notes)
    assert not any("preview" in n for n in _planar3(0.04).notes)
