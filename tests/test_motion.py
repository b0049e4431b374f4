"""The loop along the motion (``design.arm.motion``): the 2-joint chain whose loop diverged
while moving fails it with the payload estimate's floor off (``law.PAYLOAD_OBSERVABILITY``, the
law as it was before the fix) and passes it with the floor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from seadesign.design.arm import law
from seadesign.design.arm.collocated_controller import CollocatedController
from seadesign.design.arm.motion import (
    MOTION_ERROR_SHARE,
    MOTION_RATE_LIMIT,
    PERTURBATION,
    Schedule,
    perturbation_growth,
)
from seadesign.sim.actual_plant import build_plant
from tests.test_arm_c_spatial import spatial_spec


def _growth(tmp_path: Path) -> object:
    spec = spatial_spec(tmp_path, 2)
    sc = spec.scenarios[0]
    pair = (CollocatedController(spec), CollocatedController(spec))
    return perturbation_growth(spec, pair, build_plant(spec, sc).arms[0], sc)


def test_the_chain_without_the_payload_floor_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(law, "PAYLOAD_OBSERVABILITY", 0.0)
    g = _growth(tmp_path)
    # the run leaves its 0.2 rad step by radians (measured 2.4 rad)
    assert g.error_share > MOTION_ERROR_SHARE  # type: ignore[attr-defined]
    assert g.peak_error > 1.0  # type: ignore[attr-defined]


def test_the_chain_with_the_payload_floor_passes(tmp_path: Path) -> None:
    g = _growth(tmp_path)
    assert g.worst_rate <= MOTION_RATE_LIMIT  # type: ignore[attr-defined]
    assert g.error_share <= MOTION_ERROR_SHARE  # type: ignore[attr-defined]
    # the perturbation starts at PERTURBATION and decays over the run (measured 0.9x after
    # the last renormalisation, rates -15, -2.8, -7.7 1/s)
    assert g.ratio[0] == pytest.approx(1.0)  # type: ignore[attr-defined]
    assert np.all(g.rates < 0.0)  # type: ignore[attr-defined]
    assert PERTURBATION < 1e-3


def test_schedule_splits_the_period_where_a_fractional_delay_ends() -> None:
    T = 1e-3
    whole = Schedule.of([T, T], T)  # one sample: u_{k-1} over the whole period
    assert whole.whole.tolist() == [1, 1] and len(whole.segments) == 1
    assert [lag.tolist() for lag in whole.lags()] == [[1, 1]]
    frac = Schedule.of([0.25 * T, 1.5 * T], T)
    assert [round(length / T, 12) for length, _ in frac.segments] == [0.25, 0.25, 0.5]
    # joint 0 sees u_{k-1} until 0.25 T, then u_k; joint 1 u_{k-2} until 0.5 T, then u_{k-1}
    assert [lag.tolist() for lag in frac.lags()] == [[1, 2], [0, 2], [0, 1]]
    assert frac.depth == 2
