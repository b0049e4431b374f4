"""Closed-loop simulation: references, sensors, metrics, traces and the paper's claim on a bench."""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from seadesign.cli.main import app
from seadesign.errors import SpecError
from seadesign.sim.runs import run_scenarios
from seadesign.sim.sensors import SensorModel, Sensors
from seadesign.spec.references import sample, smoothstep
from seadesign.spec.scenarios import Reference
from seadesign.spec.spec import validate_spec

from .conftest import SPECS

#: Finite-difference check of analytic reference derivatives (step 1e-5 s): relative 1e-3.
DERIVATIVE_RTOL = 1e-3
#: Nominal plant, ideal sensors: tracking error of the proposed controller (measured ~4e-8 rad).
NOMINAL_TRACKING_TOL = 1e-5
#: The paper's claim as a measured ratio on the bench tracking scenario (measured ~1600x/1600x).
MIN_BASELINE_RATIO = 10.0


@pytest.fixture(scope="module")
def scen_data() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((SPECS / "bench_scenarios.yaml").read_text())
    return data


def _runs(data: dict[str, Any], names: list[str], controllers: tuple[str, ...]) -> Any:
    s = validate_spec(data, "test")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_scenarios(s, [sc for sc in s.scenarios if sc.name in names], controllers)


def test_smoothstep_is_c4() -> None:
    s = smoothstep(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s[0], [0.0, 1.0], atol=1e-12)  # value 0 -> 1
    np.testing.assert_allclose(s[1:], 0.0, atol=1e-12)  # derivatives 1-4 vanish at both ends


@pytest.mark.parametrize(
    "ref",
    [
        pytest.param(
            Reference(type="step", steps=((0.2, 1.0), (1.0, -0.5)), transition=0.4), id="step"
        ),
        pytest.param(Reference(type="sine", amplitude=0.3, frequency=0.7, phase=0.2), id="sine"),
    ],
)
def test_reference_derivatives_are_consistent(ref: Reference) -> None:
    h = 1e-5
    t = np.linspace(0.0, 1.5, 301)
    v, vp, vm = sample(ref, t, 0.0), sample(ref, t + h, 0.0), sample(ref, t - h, 0.0)
    for k in range(4):
        fd = (vp[:, k] - vm[:, k]) / (2 * h)
        scale = max(float(np.max(np.abs(v[:, k + 1]))), 1e-9)
        assert np.max(np.abs(fd - v[:, k + 1])) <= DERIVATIVE_RTOL * scale


def test_sensors_quantise_and_difference() -> None:
    model = SensorModel(
        encoder_bits=(12,),
        motor_angle_noise=(0.0,),
        link_angle_noise=(0.0,),
        velocity=("difference",),
        velocity_filter=(math.inf,),  # no filter: the raw backward difference
    )
    sens = Sensors(model, 1, 0.001, 10)
    x = np.array([0.1, 0.0, 0.2, 0.0])
    y0 = sens.reset(x)
    res = 2 * math.pi / 4096
    assert abs(y0[0] - 0.1) <= res / 2 and abs(y0[0] / res - round(y0[0] / res)) < 1e-9
    y1 = sens.measure(np.array([0.1 + 10 * res, 0.0, 0.2, 0.0]))
    assert y1[1] == pytest.approx(10 * res / 0.001, rel=1e-9)


def test_nominal_plant_ideal_sensors_tracks_tightly(scen_data: dict[str, Any]) -> None:
    data = copy.deepcopy(scen_data)
    data.pop("actual")
    data["implementation"] = {"encoder_bits": 32, "velocity": "measured", "max_delay": 0.0}
    run = _runs(data, ["tracking"], ("paper-per-joint",))[0]
    assert run.metrics["joints"]["joint1"]["max_error"] < NOMINAL_TRACKING_TOL
    # The DOb sees (almost) nothing on the nominal plant.
    assert np.max(np.abs(run.result.estimate[run.result.t > 1.0][:, [0, 3]])) < 1.0


def test_proposed_beats_both_baselines_on_tracking_with_mismatch(
    scen_data: dict[str, Any],
) -> None:
    runs = {
        r.result.controller: r
        for r in _runs(scen_data, ["tracking"], ("paper-per-joint", "pid", "dob-pd"))
    }
    prop = runs["paper-per-joint"].metrics["joints"]["joint1"]["rms_error"]
    for name in ("pid", "dob-pd"):
        assert runs[name].metrics["joints"]["joint1"]["rms_error"] > MIN_BASELINE_RATIO * prop


def test_force_regulation_on_a_ball(scen_data: dict[str, Any]) -> None:
    run = _runs(scen_data, ["force_stiff"], ("paper-per-joint",))[0]
    m = run.metrics["joints"]["joint1"]
    # 5 % stiffness uncertainty of an 8 N m target bounds what any controller can do with a
    # nominal-stiffness torque measurement.
    assert m["rms_error"] < 0.5 and m["saturation_time"] == 0.0
    assert np.max(np.linalg.norm(run.result.contact_force, axis=1)) > 15.0


def test_rrd_trace_reads_back(scen_data: dict[str, Any], tmp_path: Path) -> None:
    from seadesign.sim.trace import read_scalars, write_rrd

    run = _runs(scen_data, ["regulation"], ("paper-per-joint",))[0]
    path = tmp_path / "reg.rrd"
    write_rrd(run.result, path)
    series = read_scalars(path)
    ref = series["/joints/joint1/controlled/reference"]
    np.testing.assert_allclose(ref, run.result.reference[:, 0])
    np.testing.assert_allclose(series["/joints/joint1/motor_torque"], run.result.motor_torque[:, 0])
    assert "/joints/joint1/disturbance/mismatched_estimate" in series
    # What exact tracking of the reference needs of the drive, beside what it got.
    assert run.result.demand is not None
    np.testing.assert_allclose(series["/joints/joint1/demand/reference"], run.result.demand[:, 0])
    # The controller's internals: the torque it asked for before the clip.
    asked = run.result.internals["commanded_torque"][:, 0]
    np.testing.assert_allclose(series["/joints/joint1/internals/commanded_torque"], asked)
    peak = float(np.max(np.abs(run.result.motor_torque[:, 0])))
    assert np.all(np.abs(run.result.motor_torque[:, 0]) <= np.abs(asked) + 1e-9 * peak)


@pytest.mark.parametrize(
    ("change", "path", "phrase"),
    [
        pytest.param(
            lambda d: d["scenarios"][0].update(settle=9.0),
            "scenarios[0].settle",
            "must be < duration",
            id="settle-after-end",
        ),
        pytest.param(
            lambda d: d["scenarios"][0]["references"].append({"type": "constant"}),
            "scenarios[0].references",
            "one per joint",
            id="reference-count",
        ),
        pytest.param(
            lambda d: d["scenarios"][1]["references"][0].update(
                steps=[{"time": 0.5, "value": 1.0}]
            ),
            "scenarios[1].references[0].steps",
            "not a field",
            id="field-of-other-type",
        ),
        pytest.param(
            lambda d: d["scenarios"][0].update(name="tracking"),
            "scenarios[1].name",
            "duplicate scenario",
            id="duplicate-name",
        ),
        pytest.param(
            lambda d: d["scenarios"][1]["references"][0].update(frequency=200.0),
            "scenarios[1].references[0].frequency",
            "1/20 of the sample rate",
            id="sine-too-fast",
        ),
        pytest.param(
            lambda d: d["scenarios"][0]["references"][0]["steps"].__setitem__(
                1, {"time": 0.6, "value": 0.0}
            ),
            "scenarios[0].references[0].steps[1].time",
            "time order",
            id="steps-overlap",
        ),
        pytest.param(
            lambda d: d["robot"]["links"].append(d["robot"]["links"][0]),
            "robot.links",
            "one link per joint",
            id="link-count",
        ),
        pytest.param(
            lambda d: d["scenarios"][3]["ball"].update(friction={"coefficient": -0.2}),
            "scenarios[3].ball.friction.coefficient",
            "must be >= 0",
            id="friction-negative",
        ),
        pytest.param(
            lambda d: d["scenarios"][3]["ball"].update(
                friction={"coefficient": 0.5, "slip_velocity": 0.0}
            ),
            "scenarios[3].ball.friction.slip_velocity",
            "must be > 0 m/s",
            id="slip-velocity-zero",
        ),
        pytest.param(
            lambda d: d["scenarios"][3]["ball"].update(friction={"slip_velocity": 0.01}),
            "scenarios[3].ball.friction.coefficient",
            "missing required field",
            id="friction-without-coefficient",
        ),
        pytest.param(
            lambda d: d["scenarios"][3]["ball"].update(friction={"coefficient": 0.5, "mu": 1}),
            "scenarios[3].ball.friction.mu",
            "unknown key",
            id="friction-unknown-key",
        ),
        pytest.param(
            lambda d: d["scenarios"][3]["ball"].update(friction=0.5),
            "scenarios[3].ball.friction",
            "expected a mapping",
            id="friction-not-a-mapping",
        ),
        pytest.param(
            lambda d: d["scenarios"][0].update(contact_force={"type": "constant", "value": 5.0}),
            "scenarios[0].contact_force",
            "needs a ball",
            id="contact-force-without-ball",
        ),
        pytest.param(
            lambda d: d["scenarios"][3].update(contact_force={"type": "ramp"}),
            "scenarios[3].contact_force.type",
            "expected one of step | sine | constant",
            id="contact-force-type",
        ),
        pytest.param(
            lambda d: d["scenarios"][3].update(contact_force={"type": "step"}),
            "scenarios[3].contact_force.steps",
            "required for type step",
            id="contact-force-steps-missing",
        ),
        pytest.param(
            lambda d: d["scenarios"][3].update(contact_force={"type": "constant", "value": "ten"}),
            "scenarios[3].contact_force.value",
            "expected a number (in N)",
            id="contact-force-value",
        ),
        pytest.param(
            lambda d: d["scenarios"][3].update(
                contact_force={
                    "type": "step",
                    "steps": [{"time": 0.5, "value": 10.0}, {"time": 0.6, "value": 20.0}],
                }
            ),
            "scenarios[3].contact_force.steps[1].time",
            "time order",
            id="contact-force-steps-overlap",
        ),
    ],
)
def test_bad_scenarios_are_refused(
    scen_data: dict[str, Any], change: Any, path: str, phrase: str
) -> None:
    data = copy.deepcopy(scen_data)
    change(data)
    with pytest.raises(SpecError) as info:
        validate_spec(data)
    assert any(p.path == path and phrase in p.message for p in info.value.problems), (
        info.value.problems
    )


def test_simulate_cli(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "m.json"
    res = runner.invoke(
        app,
        [
            "simulate",
            str(SPECS / "bench_scenarios.yaml"),
            "-s",
            "regulation",
            "--json",
            str(out),
            "--rrd",
            str(tmp_path / "r.rrd"),
        ],
    )
    assert res.exit_code == 0, res.stderr
    import json

    doc = json.loads(out.read_text())
    joint = doc["scenarios"]["regulation"]["controllers"]["paper-per-joint"]["joints"]["joint1"]
    assert {
        "rms_error",
        "max_error",
        "settling_time",
        "overshoot_percent",
        "peak_torque",
        "rms_torque",
        "saturation_time",
    } <= set(joint)
    assert (tmp_path / "r.rrd").exists()
    bad = runner.invoke(app, ["simulate", str(SPECS / "bench_scenarios.yaml"), "-s", "nope"])
    assert bad.exit_code == 2 and "unknown scenario nope" in bad.stderr
    assert "Traceback" not in bad.stderr
    # A spec without scenarios runs the default step and sine, and says so
    # (tests/test_cli_conventions.py); asking it for a scenario is refused.
    none = runner.invoke(app, ["simulate", str(SPECS / "bench_sea.yaml"), "-s", "regulation"])
    assert none.exit_code == 2 and "no scenarios" in none.stderr


def test_coupled_arm_check_flags_the_planar3_design_unstable() -> None:
    """A recorded finding: the paper's decentralised law is unstable on the coupled 3-link arm,
    and the linear check says so before the (diverging, saturating) simulation shows it."""
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.spec.spec import load_spec

    s = load_spec(SPECS / "planar3.yaml")
    sc = s.scenarios[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = run_scenarios(s, [sc], ("paper-per-joint",))[0]
        d = Designs(s).for_scenario(sc)
    plant = build_plant(d.spec, sc)
    chk = sampled_scan(
        d.spec,
        linear_controller(d.spec, d, "paper-per-joint"),
        plant.arms[0],
        scenario_postures(d.spec, sc),
    )
    assert not chk.stable
    assert chk.worst.worst.real > 0 and chk.least_damped.damping < 0
    assert max(m["saturation_time"] for m in run.metrics["joints"].values()) > 1.0


def test_actuation_splits_the_period_at_each_fractional_delay() -> None:
    from seadesign.design.actuation import Actuation

    T = 0.001
    a = Actuation.of([0.0, 0.001, 0.0025, 0.0004], T)
    assert list(a.whole) == [0, 1, 2, 0]
    lengths = [seg[0] for seg in a.segments]
    assert lengths == pytest.approx([0.0004, 0.0001, 0.0005])
    # In each segment a joint is on its older torque until its fraction of the period passed.
    assert [list(seg[1]) for seg in a.segments] == [
        [False, False, True, True],
        [False, False, True, False],
        [False, False, False, False],
    ]
    assert Actuation.of([0.0, 0.0], T).immediate and not a.immediate


@pytest.mark.parametrize("delay_samples", [0.0, 0.5, 1.0, 1.5])
def test_scenario_simulation_applies_the_delay(
    scen_data: dict[str, Any], delay_samples: float
) -> None:
    """The arm plant (RK4) with the torque arriving ``delay`` after each sample agrees with the
    exactly discretised bench (``sim.bench``) closed around the same controller."""
    from seadesign.design.controller import ProposedController
    from seadesign.design.pipeline import design, discretise
    from seadesign.design.sampled import LinearSEA
    from seadesign.sim import bench
    from seadesign.sim.simulate import simulate

    data = copy.deepcopy(scen_data)
    data.pop("actual")
    T = data["sample_time"]
    data["implementation"] = {
        "encoder_bits": 32,
        "velocity": "measured",
        "max_delay": delay_samples * T,
    }
    spec = validate_spec(data, "test")
    sc = next(s for s in spec.scenarios if s.name == "tracking")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = design(spec)
    dj = [discretise(jd, T, jd.spec.torque_limit) for jd in d.joints]
    res = simulate(spec, sc, ProposedController(dj))
    j = spec.joints[0]
    ref = bench.run(
        ProposedController(dj),
        LinearSEA.free(j.nominal),
        j.implementation,
        j.implementation.max_delay,
        T,
        res.r,
        np.eye(4)[2],
    )
    scale = float(np.max(np.abs(ref.x[:, 2])))
    assert np.max(np.abs(res.x[:, 2] - ref.x[:, 2])) <= 1e-6 * scale


def _hand_result(normal: np.ndarray, reference: np.ndarray, settle: float) -> Any:
    """A SimulationResult of one force joint with the given normal contact force (N) and its
    reference, at 1 ms samples; the tip on the +x side of a ball at the origin."""
    from seadesign.results import SimulationResult

    N = normal.size
    t = np.arange(N) * 1e-3
    zeros = np.zeros((N, 1))
    points = np.zeros((N, 2, 2))
    points[:, 1] = [0.06, 0.0]
    force = np.stack([normal, 3.0 * np.ones(N)], axis=1)  # tangential 3 N: not counted
    return SimulationResult(
        scenario="s",
        controller="paper-per-joint",
        joint_names=("j",),
        modes=("force",),
        t=t,
        reference=zeros,
        controlled=zeros,
        measured_controlled=zeros,
        motor_torque=zeros,
        saturated=np.zeros((N, 1), dtype=bool),
        y=np.zeros((N, 4)),
        x=np.zeros((N, 4)),
        disturbance=np.zeros((N, 2)),
        estimate=None,
        points=points,
        contact_force=force,
        ball=(0.0, 0.0, 0.05),
        settle_time=settle,
        contact_normal_force=normal,
        contact_force_reference=reference,
    )


def test_contact_force_metrics_against_a_hand_computation() -> None:
    from seadesign.sim.metrics import metrics
    from seadesign.sim.simulate import normal_force

    # Samples 0..9 at 1 ms, settle 5 ms: samples 5..9 count. Errors there: 1, -2, 0, 0.5, 1.5.
    ref = np.full(10, 10.0)
    normal = ref + np.array([50.0, 50.0, 50.0, 50.0, 50.0, 1.0, -2.0, 0.0, 0.5, 1.5])
    res = _hand_result(normal, ref, settle=0.005)
    # The normal component of the logged force vector (tangential 3 N dropped).
    np.testing.assert_allclose(normal_force(res.points[:, -1], res.contact_force, res.ball), normal)
    m = metrics(res)["contact_force"]
    assert m["unit"] == "N"
    assert m["contact_force_rms_error"] == pytest.approx(math.sqrt((1 + 4 + 0 + 0.25 + 2.25) / 5))
    assert m["contact_force_max_error"] == pytest.approx(2.0)
    assert m["mean_normal_force"] == pytest.approx(10.0 + 1.0 / 5)
    no_ref = _hand_result(normal, ref, 0.005)
    object.__setattr__(no_ref, "contact_force_reference", None)
    assert "contact_force" not in metrics(no_ref)


def test_contact_force_reference_in_a_force_scenario(scen_data: dict[str, Any]) -> None:
    # The one-link bench arm pressing down on the stiff ball: 0.4 m lever, so the joint's 4 and
    # 8 N m steps are 10 and 20 N (the same transitions); with friction it is the same problem
    # (the tip cannot slide on a one-link arm pressing along the normal).
    data = copy.deepcopy(scen_data)
    sc = data["scenarios"][3]
    sc["contact_force"] = {
        "type": "step",
        "relative": True,
        "steps": [{"time": 0.5, "value": 10.0}, {"time": 2.5, "value": 20.0}],
        "transition": 0.3,
    }
    sc["ball"]["friction"] = {"coefficient": 0.5}
    run = _runs(data, ["force_stiff"], ("paper-per-joint",))[0]
    res = run.result
    assert res.contact_force_reference is not None and res.contact_normal_force is not None
    assert res.contact_force_reference[-1] == pytest.approx(res.contact_normal_force[0] + 20.0)
    m = run.metrics["contact_force"]
    # Measured 0.44 N rms, 0.63 N max: the 5 % stiffness uncertainty of the torque measurement
    # alone allows ~1 N at 20 N.
    assert m["contact_force_rms_error"] < 1.0 and m["contact_force_max_error"] < 1.5, m


def test_a_plant_state_that_turns_non_finite_is_reported_with_its_time() -> None:
    """A diverging run driven past what the substeps resolve ends in NaN: the result says when
    (``plant_nonfinite_at``), which simulate prints and the report states; a finite run has
    no such entry."""
    from seadesign.sim.simulate import _info

    t = np.arange(10) * 0.5e-3
    X = np.zeros((10, 4))
    assert "plant_nonfinite_at" not in _info(t, X, 1.0)
    X[6:, 2] = np.nan
    assert _info(t, X, 1.0)["plant_nonfinite_at"] == t[6]
