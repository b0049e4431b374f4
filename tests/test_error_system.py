"""The error system behind the certificate, checked against a simulation of the whole loop.

The nominal plant of Eq. (7) with smooth matched and mismatched disturbances, the continuous
two-channel DOb and the law of Eqs. (15)-(16) are integrated together with the predicted error
system ``e' = (Lambda - beta K) e + M G`` driven by the actual zeroth-order estimation errors
``G``. The two errors must agree, and after the transients the controlled error must stay inside
the certified ultimate bound computed for the disturbances' actual third-derivative bounds.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest

from seadesign.design.boundcheck import bound_holds, simulate
from seadesign.design.pipeline import JointDesign, design_joint
from seadesign.spec.spec import validate_spec

#: Agreement between simulated and predicted Brunovsky error, relative to the error's peak.
PREDICTION_TOL = 1e-5
#: Time after which observer and tracking transients have decayed (slowest pole >= 25 rad/s).
SETTLE = 0.6


def _joint(
    bench_dict: dict[str, Any], mode: str, d3: tuple[float, float], reg: tuple[float, float]
) -> JointDesign:
    bench_dict["joints"][0]["mode"] = mode
    if mode == "force":
        bench_dict["joints"][0]["force_regulariser"] = {"stiffness": reg[0], "damping": reg[1]}
    bench_dict["joints"][0]["disturbance_bounds"] = {"matched": d3[0], "mismatched": d3[1]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_joint(validate_spec(bench_dict), 0)


@pytest.mark.parametrize(
    ("mode", "reg"),
    [
        pytest.param("position", (0.0, 0.0), id="position"),
        pytest.param("force", (0.0, 0.0), id="force"),
        pytest.param("force", (50.0, 5.0), id="force-regularised"),
    ],
)
def test_error_system_matches_simulation_and_bound_holds(
    bench_dict: dict[str, Any], mode: str, reg: tuple[float, float]
) -> None:
    # Matched 2 N m at 3 Hz, mismatched 1.5 N m at 2 Hz: sup |tau'''| = amp * w^3.
    dist = (2.0, 2 * math.pi * 3, 1.5, 2 * math.pi * 2)
    d3 = (dist[0] * dist[1] ** 3, dist[2] * dist[3] ** 3)
    jd = _joint(bench_dict, mode, d3, reg)
    res = simulate(jd, dist)
    peak = np.max(np.abs(res["e"]), axis=0)
    diff = np.max(np.abs(res["e"] - res["ep"]), axis=0)
    assert np.all(diff <= PREDICTION_TOL * np.maximum(peak, 1e-300)), (diff, peak)
    after = res["t"] >= SETTLE
    worst = float(np.max(np.abs(res["out"][after])))
    bound = jd.synthesis.output_bound
    assert 0.0 < worst <= bound, (worst, bound)
    # The bound is not vacuous: within three decades of what the loop actually does.
    assert bound < 1e3 * worst


def test_bound_holds_at_the_spec_disturbance_bounds(bench_dict: dict[str, Any]) -> None:
    jd = _joint(bench_dict, "position", (1000.0, 1000.0), (0.0, 0.0))
    ok, worst, bound = bound_holds(jd)
    assert ok and 0 < worst <= bound


def test_cancelled_gains_are_exact_zeros_and_others_are_kept() -> None:
    """``law._cancelled``: a sum whose terms cancel to round-off becomes an exact zero (no term
    in the exported C); a small gain that is meant to be there, a zero and a large one stay."""
    from seadesign.design.law import CANCELLATION_RTOL, _cancelled

    terms = np.array([[1e-6, -1e-6 + 4e-22, 0.0], [2.78, 0.0, 0.0], [1e-9, 0.0, 0.0]])
    total, magnitude = terms.sum(axis=1), np.abs(terms).sum(axis=1)
    total = np.append(total, [0.0, 1e-10])
    magnitude = np.append(magnitude, [0.0, 1.0])
    out = _cancelled(total, magnitude)
    assert out[0] == 0.0 and abs(total[0]) <= CANCELLATION_RTOL * magnitude[0]
    assert out[1] == 2.78 and out[2] == 1e-9 and out[3] == 0.0 and out[4] == 1e-10


def test_force_joint_feedforward_has_no_round_off_gain(bench_dict: dict[str, Any]) -> None:
    """A force joint's gain on the mismatched estimate's rate cancels exactly (analytically
    zero; 4e-22 of round-off before): the law holds 0.0 there, and the error system still
    matches a simulation (``test_error_system_matches_simulation_and_bound_holds``)."""
    jd = _joint(bench_dict, "force", (1000.0, 1000.0), (0.0, 0.0))
    fd = jd.law.Fd
    assert fd[4] == 0.0, fd
    assert np.count_nonzero(fd) >= 2
