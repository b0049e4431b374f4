"""The loop along the motion (``design.arm.motion``): the 2-joint chain whose loop diverged
while moving fails it with the payload estimate's floors off
(``payload_estimate.PAYLOAD_OBSERVABILITY`` and ``payload_mass_floor``, the law as it was before
the fixes) and passes it with them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from seadesign.design.actuation import Actuation
from seadesign.design.arm import payload_estimate
from seadesign.design.arm.collocated_controller import CollocatedController
from seadesign.design.arm.motion import (
    MOTION_ERROR_SHARE,
    MOTION_RATE_LIMIT,
    PERTURBATION,
    PerturbationGrowth,
    nominal_motion,
    perturbation_growth,
)
from seadesign.sim.actual_plant import build_plant
from seadesign.spec.spec import validate_spec
from tests.test_arm_c_spatial import spatial_spec

#: The gains synth designed for the bench's 2-joint chain (``bench/bench_joints.py``, ``robot.
#: control: {mode: collocated, min_damping: 0.02}``) with the payload floor off, as the law had
#: them when the chain's step diverged (least damping 0.06 on every frozen posture), printed
#: from ``CollocatedController(spec).gains`` and given here so that the test designs nothing.
DESIGNED = {
    "motor_stiffness": 3.0,
    "damping": 0.7059927515,
    "integral_rate": 1.0,
    "payload_gain": 3.0,
    "lag_stiffness": 3.01822689693,
    "lag_frequency": 2.0081740536823482,
    "rayleigh_alpha": 34.20755150348933,
    "rayleigh_beta": 6.687609507208893e-05,
}


def _growth(tmp_path: Path, gains: dict[str, float] | None = None) -> PerturbationGrowth:
    spec = spatial_spec(tmp_path, 2)
    if gains is not None:
        data = spec.data
        data["robot"]["control"] = {"mode": "collocated", **gains}
        spec = validate_spec(data, str(tmp_path / "designed.yaml"))
    sc = spec.scenarios[0]
    pair = (CollocatedController(spec), CollocatedController(spec))
    return perturbation_growth(spec, pair, build_plant(spec, sc).arms[0], sc)


def _without_payload_floors(monkeypatch: pytest.MonkeyPatch) -> None:
    """The law as it was before the fixes: neither the estimate's normalisation floor
    (``PAYLOAD_OBSERVABILITY``) nor its mass floor (``payload_mass_floor``), which alone also
    holds the chain's estimate up."""
    monkeypatch.setattr(payload_estimate, "PAYLOAD_OBSERVABILITY", 0.0)
    monkeypatch.setattr(payload_estimate, "PAYLOAD_INERTIA_SHARE", math.inf)
    monkeypatch.setattr(payload_estimate, "_FLOORS", {})


def test_the_chain_without_the_payload_floor_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _without_payload_floors(monkeypatch)
    g = _growth(tmp_path)
    # the run leaves its 0.2 rad step by radians (measured 2.4 rad)
    assert g.error_share > MOTION_ERROR_SHARE
    assert g.peak_error > 1.0


def test_the_designed_chain_without_the_payload_floor_grows_a_perturbation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _without_payload_floors(monkeypatch)
    g = _growth(tmp_path, DESIGNED)
    # measured: +101 1/s over the last 0.1 s window (the estimate driven to -1 kg), 2 rad off
    assert g.worst_rate > MOTION_RATE_LIMIT
    assert g.error_share > MOTION_ERROR_SHARE


@pytest.mark.parametrize("gains", [None, DESIGNED], ids=["planar3_gains", "designed"])
def test_the_chain_with_the_payload_floor_passes(
    tmp_path: Path, gains: dict[str, float] | None
) -> None:
    g = _growth(tmp_path, gains)
    assert g.worst_rate <= MOTION_RATE_LIMIT
    assert g.error_share <= MOTION_ERROR_SHARE
    # the perturbation starts at PERTURBATION and decays over the run (measured rates -15,
    # -2.8, -7.7 1/s with planar3's gains, -48, -5.4, -1.2 with the designed ones)
    assert g.ratio[0] == pytest.approx(1.0)
    assert np.all(g.rates < 0.0)
    assert PERTURBATION < 1e-3


def test_schedule_splits_the_period_where_a_fractional_delay_ends() -> None:
    T = 1e-3
    whole = Actuation.of([T, T], T)  # one sample: u_{k-1} over the whole period
    assert whole.whole.tolist() == [1, 1] and len(whole.segments) == 1
    assert [lag.tolist() for lag in whole.lags()] == [[1, 1]]
    frac = Actuation.of([0.25 * T, 1.5 * T], T)
    assert [round(length / T, 12) for length, _ in frac.segments] == [0.25, 0.25, 0.5]
    # joint 0 sees u_{k-1} until 0.25 T, then u_k; joint 1 u_{k-2} until 0.5 T, then u_{k-1}
    assert [lag.tolist() for lag in frac.lags()] == [[1, 2], [0, 2], [0, 1]]
    assert frac.depth == 2


def test_nominal_motion_is_the_check_on_the_nominal_arm(tmp_path: Path) -> None:
    """What synth can call: the chain has no ``actual`` section, so its nominal arm is the
    simulated one and the two agree (to the model's round-off: the nominal arm's parameters
    are built by another path)."""
    spec = spatial_spec(tmp_path, 2)
    g = nominal_motion(spec, spec.scenarios[0])
    ref = _growth(tmp_path)
    np.testing.assert_allclose(g.rates, ref.rates, rtol=1e-6)
    assert g.peak_error == pytest.approx(ref.peak_error, rel=1e-6)


def test_synth_warns_when_the_loop_fails_along_the_motion(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """synth records the check on the nominal arm in design.json and says on stderr that
    verify's ``moving[...]`` will fail: the chain with the law as it was before the floor."""
    import json

    from seadesign.cli.synth import _arm_notes
    from seadesign.design.arm.record import _moving

    _without_payload_floors(monkeypatch)
    spec = spatial_spec(tmp_path, 2)
    data = spec.data
    data["robot"]["control"] = {"mode": "collocated", **DESIGNED}
    spec = validate_spec(data, str(tmp_path / "designed.yaml"))
    sc = spec.scenarios[0]
    record = _moving(spec, sc)
    assert record["holds"] is False
    doc = json.loads(
        json.dumps({"arm_control": {"coupled_nominal_arm": {sc.name: {"moving": record}}}})
    )
    _arm_notes(doc)
    out = capsys.readouterr().err
    assert f"moving[{sc.name}] fails it" in out and "fails along the motion" in out
