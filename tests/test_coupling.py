"""The coupled-arm checks: single-joint inertia tolerance, inertia spread, posture scan."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from seadesign.design.arm.coupling import (
    TOLERANCE_BISECTIONS,
    TOLERANCE_RANGE,
    TOLERANCE_STEPS_PER_DECADE,
    coupled_check,
    fixed_inertia_arm,
    inertia_ratios,
    link_inertia_tolerance,
    scan,
    single_joint_stable,
)
from seadesign.design.arm.postures import scenario_postures
from seadesign.design.pipeline import Design

from .conftest import SPECS

#: Bisection resolution of the tolerance edges on the log scale (ln of the ratio).
EDGE_STEP = np.log(10.0) / TOLERANCE_STEPS_PER_DECADE / 2**TOLERANCE_BISECTIONS


def test_tolerance_edges_are_edges(bench_design: Design) -> None:
    """Just inside each edge the single joint is stable, just outside it is not; and the
    interval is the measured one (0.19-1.65 for the bench design)."""
    lo, hi = link_inertia_tolerance(bench_design, 0)
    assert 0.1 < lo < 0.5 and 1.3 < hi < 2.0, (lo, hi)
    step = np.exp(max(4 * EDGE_STEP, 1e-4))
    d = bench_design
    assert single_joint_stable(d, 0, lo * step) and not single_joint_stable(d, 0, lo / step)
    assert single_joint_stable(d, 0, hi / step) and not single_joint_stable(d, 0, hi * step)


def test_decoupled_arm_is_stable_exactly_inside_the_tolerances(bench_design: Design) -> None:
    """With a diagonal M the joints do not interact: the arm is stable iff every ratio
    M_ii / m_n,i lies inside that joint's tolerance."""
    d = Design(bench_design.spec, (bench_design.joints[0], bench_design.joints[0]))
    lo, hi = link_inertia_tolerance(d, 0)
    m = d.joints[0].spec.nominal.link_inertia
    for r1, r2 in ((1.0, 1.0), (0.9 * hi, 1.1 * lo), (1.1 * hi, 1.0), (1.0, 0.9 * lo)):
        inside = lo <= r1 <= hi and lo <= r2 <= hi
        chk = coupled_check(d, fixed_inertia_arm(d, np.diag([r1 * m, r2 * m])), np.zeros(2))
        assert chk.stable == inside, (r1, r2, chk.worst)


def test_inertia_ratios_are_the_generalised_eigenvalues(bench_design: Design) -> None:
    d = Design(bench_design.spec, (bench_design.joints[0],) * 3)
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    M = A @ A.T + 0.1 * np.eye(3)
    mn = np.array([jd.spec.nominal.link_inertia for jd in d.joints])
    want = np.sort(np.linalg.eigvals(np.diag(1.0 / mn) @ M).real)
    assert np.allclose(inertia_ratios(d, M), want, rtol=1e-12)


@pytest.fixture(scope="module")
def planar3() -> Any:
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "planar3.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        designs = Designs(spec)
        sc = spec.scenarios[0]
        return spec, sc, designs.for_scenario(sc), build_plant(spec, sc)


def test_postures_follow_the_reference_and_attach_payloads(planar3: Any) -> None:
    spec, sc, _, _ = planar3
    ps = scenario_postures(spec, sc)
    times = np.array([p.time for p in ps])
    assert times[0] == 0.0 and times[-1] == sc.duration and np.all(np.diff(times) > 0)
    attach = sc.payloads[0].time
    before = max((p for p in ps if p.time < attach), key=lambda p: p.time)
    after = min((p for p in ps if p.time > attach), key=lambda p: p.time)
    assert not before.payload.any() and np.all(after.payload == [p.mass for p in sc.payloads])
    end = ps[-1].q  # the steps' final values
    assert np.allclose(end, [ref.steps[-1][1] for ref in sc.references])


def test_planar3_scan_finds_the_light_direction_unstable(planar3: Any) -> None:
    spec, sc, d, plant = planar3
    res = scan(d, plant.arms[0], scenario_postures(spec, sc))
    assert not res.stable and res.check.worst.real > 0
    assert res.ratio_range[0] < res.tolerance[0] < 1.0 < res.tolerance[1] < res.ratio_range[1]
    assert "tolerate" in res.summary()


def test_stiff_arm_ratios_lie_inside_the_tolerance() -> None:
    """planar3_stiff: every eigenvalue of diag(m_n)^-1 M over the scenarios is inside what the
    joints tolerate alone, and the coupled loop is stable, as the reduction predicts."""
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "planar3_stiff.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        designs = Designs(spec)
    for sc in spec.scenarios:
        res = scan(
            designs.for_scenario(sc), build_plant(spec, sc).arms[0], scenario_postures(spec, sc)
        )
        (a, b), (lo, hi) = res.ratio_range, res.tolerance
        # No light-side edge down to the search bound; the heavy side is a real edge.
        assert lo == TOLERANCE_RANGE[0] and a > lo, res.summary()
        assert 1.0 < b <= hi < TOLERANCE_RANGE[1], res.summary()
        assert res.stable, res.summary()


def test_tolerance_is_the_piece_around_one(planar3: Any) -> None:
    """The planar3 wrist is stable on ~0.048-1.69 and again below ~0.0045: the tolerance is the
    stable interval containing 1, not what a bisection from the search bound would find."""
    _, _, d, _ = planar3
    lo, hi = link_inertia_tolerance(d, 2)
    assert 0.03 < lo < 0.07 and 1.5 < hi < 1.9, (lo, hi)
    step = np.exp(max(4 * EDGE_STEP, 1e-4))
    assert single_joint_stable(d, 2, lo * step) and not single_joint_stable(d, 2, lo / step)
    # The island further out:
    assert not single_joint_stable(d, 2, 0.01) and single_joint_stable(d, 2, 0.002)


@pytest.mark.parametrize("regulariser", [(200.0, 20.0), (0.0, 0.0)], ids=["spring", "none"])
def test_force_joints_report_zero_modes_apart(
    planar3: Any, regulariser: tuple[float, float]
) -> None:
    """Force control on the free arm (no contact in the linearisation) leaves zero eigenvalues;
    they are counted apart and the rightmost reported eigenvalue is a real decay. With a
    regulariser spring each force joint has one marginal mode (its anchor) and the arm two more
    zero modes; without one (the bundled spec, whose ball friction holds the tip) each force
    joint has two marginal modes and nothing else is left at zero."""
    from seadesign.sim.runs import Designs
    from seadesign.spec.spec import validate_spec

    data = planar3[0].data
    for j in data["joints"]:
        j["force_regulariser"] = {"stiffness": regulariser[0], "damping": regulariser[1]}
    spec = validate_spec(data, str(SPECS / "planar3.yaml"))
    sc = next(s for s in spec.scenarios if s.mode == "force")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
    _, _, _, plant = planar3
    chk = coupled_check(d, plant.arms[0], np.array(sc.initial))
    if regulariser[0] > 0:
        assert chk.stable and chk.zero_modes == 2 and chk.worst.real < -1.0, chk
    else:  # measured: rightmost -0.034 (the generators' slow link drift), real
        assert chk.stable and chk.zero_modes == 0, chk
        assert chk.worst.imag == 0.0 and chk.worst.real < -0.01, chk
