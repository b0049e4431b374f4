"""The coupled loop over the tolerance box (``design.arm.box_certificate``): the box's model
against direct builds, and the worst point found against simulations of the arm built there."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.design.arm.box_certificate import (
    RECHECK_TOL,
    BoxResult,
    box_certificate,
    recheck_worst,
)
from seadesign.design.arm.box_model import (
    box_arm_parameters,
    scenario_loops,
    tolerance_box,
)
from seadesign.design.arm.collocated_controller import CollocatedController
from seadesign.plants import Arm
from seadesign.sim.actual_plant import Plant
from seadesign.sim.runs import Designs
from seadesign.sim.simulate import simulate
from seadesign.spec.spec import Spec, validate_spec

from .conftest import SPECS

HELD = [0.6, 0.0, 0.0]
OFFSET = 0.02  # the arm starts this far off its held reference at the shoulder (rad)


def _spec(uncertainty: dict[str, float], control: dict[str, Any], duration: float) -> Spec:
    """planar3 holding ``HELD`` from ``OFFSET`` away (one posture: three loops), with the box
    ``uncertainty`` and ``robot.control`` updated by ``control``."""
    path = SPECS / "planar3.yaml"
    data = yaml.safe_load(path.read_text())
    data = copy.deepcopy(data)
    data["actual"]["uncertainty"] = uncertainty
    data["robot"]["control"].update(control)
    data["scenarios"] = [
        {
            "name": "held",
            "duration": duration,
            "settle": 0.1,
            "mode": "position",
            "initial": [HELD[0] + OFFSET, *HELD[1:]],
            "references": [{"type": "constant", "value": v} for v in HELD],
        }
    ]
    return validate_spec(data, str(path))


def _certify(spec: Spec) -> tuple[Spec, Any, Any, BoxResult]:
    sc = spec.scenarios[0]
    ds = Designs(spec).for_scenario(sc).spec
    ctrl = CollocatedController(ds)
    loops = scenario_loops(ds, sc, ctrl)
    res = box_certificate(loops)
    assert recheck_worst(loops, res, ctrl, ()) <= RECHECK_TOL  # an arm built at p*
    return ds, sc, loops, res


def _envelope(
    spec: Spec, sc: Any, p: np.ndarray, windows: list[tuple[float, float]]
) -> list[float]:
    """The shoulder's largest link error in each time window, simulated on the arm built at
    box point ``p`` (no friction: the linearisation's plant) under the collocated law."""
    arm = Arm(box_arm_parameters(spec, (), p), spec.sample_time)
    k = np.array([a.stiffness for a in arm.params.actuators])
    plant = Plant(arms=(arm,), joint_of_arm=((0, 1, 2),), stiffness=k, slots=())
    r = simulate(spec, sc, CollocatedController(spec), plant)
    err = np.abs(r.controlled[:, 0] - r.reference[:, 0])
    return [
        float(np.max(err[(r.t >= a) & (r.t < b)])) if np.isfinite(err).all() else np.inf
        for a, b in windows
    ]


def test_the_box_is_the_drawn_parameters() -> None:
    """One coordinate per joint and key with a spread; an explicit value is a point."""
    spec = _spec({"stiffness": 0.05, "link_mass": 0.1}, {}, 0.5)
    box = tolerance_box(spec)
    assert box.names() == [
        f"{j}.{k}" for k in ("stiffness", "link_mass") for j in ("shoulder", "elbow", "wrist")
    ]
    f = box.factors(np.array([1.0, 0.0, -1.0, 0.5, 0.0, 0.0]))
    assert f["stiffness"].tolist() == [1.05, 1.0, 0.95] and f["link_mass"][0] == 1.05
    data = copy.deepcopy(spec.data)
    data["actual"]["joints"][1]["stiffness"] = 3100.0
    pinned = tolerance_box(validate_spec(data, spec.source))
    assert "elbow.stiffness" not in pinned.names() and pinned.dim == 5


def test_a_certified_box_holds_at_its_worst_point() -> None:
    """planar3's own law and box: stable at the worst point found (its least damping is below
    min_damping there: the finding coupled_box reports), and the arm built there, simulated
    from 0.02 rad off, settles; the Lyapunov cell about it is confirmed at its vertices."""
    spec, sc, _, res = _certify(
        _spec(
            {
                "motor_inertia": 0.1,
                "motor_damping": 0.2,
                "stiffness": 0.05,
                "link_damping": 0.3,
                "link_mass": 0.1,
                "link_inertia": 0.2,
            },
            {},
            1.5,
        )
    )
    assert res.stable and res.nominal_damping > res.worst_damping > 0.0
    assert res.lyapunov_contraction < 1.0 and res.radius > 0.0 and res.radius_checked
    p = np.array(res.worst_point)
    assert np.abs(p).max() == 1.0  # a vertex: the damping falls towards the box's faces
    early, late = _envelope(spec, sc, p, [(0.0, 0.1), (1.3, 1.5)])
    assert late < 0.1 * early  # 27 to 1.6 mrad (the slowest mode, -0.93 1/s, the integral)


def test_a_rejected_box_diverges_at_its_worst_point() -> None:
    """No injected link damping and a box of +/-50 %: the nominal arm's loop is stable (least
    damping ~0.003), the worst point found is not, and there the arm simulated from 0.02 rad
    off rings up while the nominal arm's rings down."""
    box = {"stiffness": 0.5, "motor_inertia": 0.5, "link_mass": 0.5, "link_inertia": 0.5}
    weak = {"rayleigh_alpha": 0.0, "rayleigh_beta": 0.0, "min_damping": 0.0}
    spec, sc, _, res = _certify(_spec(box, weak, 6.0))
    assert res.nominal_damping > 0.0 and not res.stable and res.worst_radius > 1.0
    assert res.radius == 0.0 and res.lyapunov_contraction == float("inf")
    windows = [(1.0, 2.0), (5.0, 6.0)]
    worst = _envelope(spec, sc, np.array(res.worst_point), windows)
    nominal = _envelope(spec, sc, np.zeros(len(res.worst_point)), windows)
    assert worst[1] > 3.0 * worst[0]  # grows: e^(4 s * growth rate)
    assert nominal[1] < nominal[0]


@pytest.mark.parametrize("key", ["link_mass", "link_inertia"])
def test_the_link_side_is_affine_in_its_factors(key: str) -> None:
    """Eq. (1) of box_model: M and G at a random point of the box from the basis equal a
    direct build of the arm there (``LinkBasis.recheck`` raises otherwise)."""
    from seadesign.design.arm.box_model import LinkBasis

    spec = _spec({key: 0.3}, {}, 0.5)
    basis = LinkBasis(spec, (), tolerance_box(spec))
    assert basis.builds == 4
    assert basis.recheck(np.array(HELD), np.zeros(0)) < 1e-12


def test_synth_warns_where_the_box_is_damped_below_the_requirement(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """synth says where the box's worst point found falls below ``min_damping`` (verify's
    ``coupled[...]`` checks it on the drawn plant only), and where it is unstable."""
    from seadesign.cli.synth import _box_note

    _box_note("regulation", {"stable": True, "worst_damping": 0.0666, "summary": "s"}, 0.1)
    _box_note("tracking", {"stable": True, "worst_damping": 0.12, "summary": "s"}, 0.1)
    _box_note("step", {"stable": False, "worst_damping": -0.01, "summary": "s"}, 0.1)
    out = capsys.readouterr().err
    assert "regulation" in out and "0.0666, below robot.control.min_damping 0.1" in out
    assert "tracking" not in out
    assert "step: over actual.uncertainty's box the arm-level law is UNSTABLE" in out
