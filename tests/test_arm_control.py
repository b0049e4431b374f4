"""The arm-level collocated law (``robot.control.mode: collocated``): spec, law, linearisation,
the coupled check and the closed loop on the paper's arm, other plant draws included."""

from __future__ import annotations

import re
import warnings
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.spec.arm_control import ArmControl
from seadesign.spec.spec import SpecError, load_spec, validate_spec

from .conftest import SPECS, spec_data

#: The position requirements of planar3 (spec): max link error after settling, rad; and the
#: bound the issue sets for other draws of the actual plant and of the sensor noise.
MAX_ERROR = 0.01
OTHER_DRAWS_MAX_ERROR = 0.015
#: The wrist's time in saturation in regulation (s): the spec's requirement on the bundled draw;
#: on other draws the wrist's mass and inertia differ by up to 10 and 20 %, and with them how
#: long the landing of the payload needs more than its 40 N m (0.100-0.104 s with the law
#: without the injected link damping, 0.106-0.113 s with it): transient, not sustained.
WRIST_SATURATION = 0.1
OTHER_DRAWS_WRIST_SATURATION = 0.12


def _planar3(**changes: Any) -> Any:
    data = spec_data("planar3")
    for key, value in changes.items():
        section, field = key.split("__")
        data[section][field] = value
    return validate_spec(data)


def test_robot_control_is_validated_with_paths() -> None:
    data = spec_data("planar3")
    data["robot"]["control"] = {"mode": "cascade", "damping": 0.0, "payload_gain": "fast"}
    with pytest.raises(SpecError) as err:
        validate_spec(data, str(SPECS / "planar3.yaml"))
    text = str(err.value)
    assert "robot.control.mode: expected one of decentralised | collocated" in text
    assert "robot.control.damping: must be > 0" in text
    assert "robot.control.payload_gain" in text
    data["robot"].pop("control")
    assert (
        ArmControl.of(validate_spec(data, str(SPECS / "planar3.yaml")).data).mode == "decentralised"
    )
    assert ArmControl.of(load_spec(SPECS / "planar3.yaml").data).collocated


def test_linear_map_is_the_jacobian_of_the_step() -> None:
    """The exact Jacobians (CasADi) against central differences of the compiled step, at a
    posture with the state a reset leaves plus a payload estimate."""
    from seadesign.design.arm.collocated_controller import CollocatedController

    spec = load_spec(SPECS / "planar3.yaml")
    ctrl = CollocatedController(spec)
    rng = np.random.default_rng(3)
    y0 = rng.normal(scale=0.3, size=12)
    r0 = np.zeros(15)
    r0[0::5] = y0[2::4]
    ctrl.reset(y0)
    s0 = ctrl.state.copy()
    s0[ctrl.slices["m"]] = 1.5
    A, B, C, D = ctrl.linear_map(s0, y0, r0)
    law = ctrl._law  # the symbolic step, unclipped output "raw"
    if ctrl._slot is not None:  # with a preview: the delay line at the same jet (at rest)
        r0 = np.concatenate([r0, np.asarray(ctrl._slot(r0)).ravel()])

    def f(s: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, s1, raw, _, _ = law(s, y, r0, 0.0)
        return np.asarray(s1).ravel(), np.asarray(raw).ravel()

    for j in rng.choice(s0.size, 6, replace=False):
        h = 1e-6 * max(1.0, abs(float(s0[j])))  # the observer states are ~1e6
        e = np.zeros(s0.size)
        e[j] = h
        (sp, up), (sm, um) = f(s0 + e, y0), f(s0 - e, y0)
        np.testing.assert_allclose(A[:, j], (sp - sm) / (2 * h), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(C[:, j], (up - um) / (2 * h), rtol=1e-5, atol=1e-4)
    h = 1e-6
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        (sp, up), (sm, um) = f(s0, y0 + e), f(s0, y0 - e)
        np.testing.assert_allclose(B[:, j], (sp - sm) / (2 * h), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(D[:, j], (up - um) / (2 * h), rtol=1e-5, atol=1e-2)


def test_coupled_check_certifies_the_arm_law_where_the_papers_law_fails() -> None:
    """planar3, regulation: the arm-level law closed around the arm at every posture, payloads,
    gravity's stiffness and the delays: stable; its slowest mode the ~22 rad/s coupled mode."""
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.spec.modes import primary_controller

    spec = load_spec(SPECS / "planar3.yaml")
    sc = spec.scenarios[0]
    assert primary_controller(spec, sc) == "arm-collocated"
    assert primary_controller(spec, spec.scenarios[2]) == "arm-contact"  # force against the ball
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
    arm = build_plant(d.spec, sc).arms[0]
    res = sampled_scan(
        d.spec, linear_controller(d.spec, d, "arm-collocated"), arm, scenario_postures(d.spec, sc)
    )
    assert res.stable and res.worst.worst.real < -0.5, res.summary()


@pytest.mark.parametrize(("actual_seed", "sensor_seed"), [(7, 1), (3, 2), (11, 5)])
def test_arm_law_meets_the_position_targets_on_other_draws(
    actual_seed: int, sensor_seed: int
) -> None:
    """Both position scenarios with both payloads, on the bundled draw (the requirements) and on
    two other draws of the actual plant and the sensor noise (the issue's 15 mrad)."""
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.sim.metrics import metrics
    from seadesign.sim.simulate import simulate

    data = spec_data("planar3")
    data["actual"]["seed"], data["implementation"]["seed"] = actual_seed, sensor_seed
    spec = validate_spec(data)
    bundled = (actual_seed, sensor_seed) == (7, 1)
    limit = MAX_ERROR if bundled else OTHER_DRAWS_MAX_ERROR
    saturation = WRIST_SATURATION if bundled else OTHER_DRAWS_WRIST_SATURATION
    for sc in spec.scenarios[:2]:
        res = simulate(spec, sc, CollocatedController(spec))
        m = metrics(res)["joints"]
        assert max(j["max_error"] for j in m.values()) <= limit, (sc.name, m)
        assert m["shoulder"]["saturation_time"] == 0.0 and m["elbow"]["saturation_time"] == 0.0
        assert m["wrist"]["saturation_time"] <= (saturation if sc.name == "regulation" else 0.0)
        # The controller's internals are recorded: the payload estimate finds the tip payload.
        est = res.internals["payload_estimate"][:, 0]
        assert abs(est[0]) < 1e-9 and est[-1] > 1.0


@pytest.mark.slow
def test_simulate_runs_the_arm_law_and_the_papers_law_beside_it(tmp_path: Any) -> None:
    from typer.testing import CliRunner

    from seadesign.cli.main import app

    out = tmp_path / "m.json"
    res = CliRunner().invoke(
        app,
        [
            "simulate",
            str(SPECS / "planar3.yaml"),
            "-s",
            "tracking",
            "--baselines",
            "--json",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    import json

    doc = json.loads(out.read_text())["scenarios"]["tracking"]
    assert set(doc["controllers"]) == {"arm-collocated", "paper-per-joint", "pid", "dob-pd"}
    arm, paper = (
        doc["controllers"]["arm-collocated"]["joints"],
        doc["controllers"]["paper-per-joint"]["joints"],
    )
    for j in arm:  # the paper's law diverges on this arm; the arm law holds millimetres
        assert arm[j]["rms_error"] < 0.01
        assert paper[j]["rms_error"] is None or paper[j]["rms_error"] > 10 * arm[j]["rms_error"]
    assert doc["coupled_linear_check"]["stable"]


def test_arm_c_is_strict_reproducible_and_the_law_bit_for_bit(tmp_path: Any) -> None:
    """``<name>_arm.c``: the same bytes twice, strict C99 in both precisions (SIL builds with
    the strict flags), float64 equal to the CasADi law bit for bit along a closed loop, a NaN
    held and flagged; float32 host equal to the Cortex-M4F (when the toolchain is there)."""
    import shutil

    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.design.controller import FLAG_NONFINITE
    from seadesign.embedded.codegen.arm import render_arm
    from seadesign.embedded.sil import CompiledArmController
    from seadesign.sim.simulate import simulate

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    spec = load_spec(SPECS / "planar3.yaml")
    assert render_arm("planar3", spec, "float32", "a", "b") == render_arm(
        "planar3", spec, "float32", "a", "b"
    )
    run = simulate(spec, spec.scenarios[0], CollocatedController(spec))
    Y, R = run.y[:3000].copy(), run.r[:3000]
    Y[1500, 6] = np.nan
    out = []
    for ctrl in (CompiledArmController("planar3", spec, "float64"), CollocatedController(spec)):
        ctrl.reset(Y[0])
        U = np.array([ctrl.step(Y[k], R[k]) for k in range(Y.shape[0])])
        out.append(U)
        if isinstance(ctrl, CompiledArmController):
            assert ctrl.returned == 0  # the last step: no flag
    assert np.array_equal(out[0], out[1])
    assert np.array_equal(out[0][1500], out[0][1499])  # held over the NaN

    from seadesign.embedded.pil.run import available, run_pil

    c32 = CompiledArmController("planar3", spec, "float32")
    c32.reset(Y[0])
    flags = []
    for k in range(1400, 1600):
        c32.step(Y[k], R[k])
        flags.append(c32.returned)
    assert flags[100] & FLAG_NONFINITE and not any(f & FLAG_NONFINITE for f in flags[101:])
    if not available():
        return
    h, c = render_arm("planar3", spec, "float32", "a", "b")
    pil = run_pil("planar3_arm", h, c, run.y[:600], R[:600], tmp_path / "pil")
    c32.reset(run.y[0])
    host = np.array([c32.step(run.y[k], R[k]) for k in range(600)]).astype(np.float32)
    assert np.array_equal(pil.u.view(np.uint32), host.view(np.uint32))
    assert pil.instructions_per_step is not None and pil.stack_bytes > 0


@pytest.mark.parametrize("declared", ["force", "position"])
def test_codegen_exports_the_arm_law_beside_the_joints(tmp_path: Any, declared: str) -> None:
    """A collocated spec's firmware: the joints, the arm law and the contact-force law around
    the joints in force mode. planar3 declares its joints in force mode (design.json carries
    and certifies that inner loop); a spec that declares them in position mode gets them
    designed in force mode as ``<name>_force``."""
    from typer.testing import CliRunner

    from seadesign.cli.main import app

    data = spec_data("planar3")
    if declared == "position":
        for j in data["joints"]:
            j["mode"] = "position"
    spec_file = tmp_path / "planar3.yaml"
    spec_file.write_text(yaml.safe_dump(data))
    runner = CliRunner()
    res = runner.invoke(app, ["synth", str(spec_file), "-o", str(tmp_path / "d"), "--no-report"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app, ["codegen", str(tmp_path / "d" / "design.json"), "-o", str(tmp_path / "fw")]
    )
    assert res.exit_code == 0, res.output
    fw = tmp_path / "fw"
    files = sorted(p.name for p in fw.iterdir())
    inner = "planar3" if declared == "force" else "planar3_force"
    expected = [f"planar3{x}.{e}" for x in ("", "_arm", "_arm_force") for e in ("c", "h")]
    if declared == "position":
        expected += ["planar3_force.c", "planar3_force.h"]
    assert files == sorted(expected)
    assert "int planar3_arm_step(planar3_arm_state *s" in (fw / "planar3_arm.h").read_text()
    assert (
        f'#include "{inner}.h"'
        in (fw / "planar3_arm_force.h").read_text() + (fw / "planar3_arm_force.c").read_text()
    )
    # The firmware's contact build: the force-mode joints and the law around them, strict C99.
    import shutil
    import subprocess

    from seadesign.embedded.codegen.emit import STRICT_CFLAGS

    if shutil.which("gcc") is None:
        return
    for src in sorted({f"{inner}.c", "planar3_arm_force.c", "planar3_arm.c", "planar3.c"}):
        out = tmp_path / "x.o"
        r = subprocess.run(
            ["gcc", *STRICT_CFLAGS, "-I", str(fw), "-c", str(fw / src), "-o", str(out)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert r.returncode == 0, (src, r.stderr)


@pytest.mark.parametrize("ball", ["force_soft", "force_stiff"])
def test_arm_force_law_holds_the_contact_force_and_is_certified(ball: str) -> None:
    """The contact-force law on both balls: the coupled check with the pressed contact stable
    (where the per-joint force law is not), the contact force within 1 N of its reference
    after settling, no saturation; its C in the loop agrees with the Python loop."""
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.design.pipeline import discretise
    from seadesign.embedded.sil import CompiledArmForceController
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.metrics import metrics
    from seadesign.sim.registry import make_controller
    from seadesign.sim.runs import Designs
    from seadesign.sim.simulate import simulate

    spec = load_spec(SPECS / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == ball)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
    plant = build_plant(d.spec, sc)
    postures = scenario_postures(d.spec, sc)
    arm = sampled_scan(
        d.spec, linear_controller(d.spec, d, "arm-contact", sc), plant.arms[0], postures
    )
    paper = sampled_scan(
        d.spec, linear_controller(d.spec, d, "paper-per-joint"), plant.arms[0], postures
    )
    assert arm.stable and arm.least_damped.damping > 0.1, arm.summary()
    assert not paper.stable
    py = metrics(simulate(d.spec, sc, make_controller("arm-contact", d, sc), plant))
    assert py["contact_force"]["contact_force_max_error"] <= 1.0, py["contact_force"]
    assert all(j["saturation_time"] == 0.0 for j in py["joints"].values())
    joints = [discretise(jd, d.spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    ctrl = CompiledArmForceController(spec.name, d.spec, joints, (sc.ball.x, sc.ball.y), "float64")
    c = metrics(simulate(d.spec, sc, ctrl, plant))
    for j, m in py["joints"].items():
        assert abs(c["joints"][j]["rms_error"] - m["rms_error"]) <= 1e-2 * m["rms_error"]


@pytest.mark.parametrize(
    "off",
    [
        {"integral_rate": 0.0},
        {"payload_gain": 0.0},
        {"disturbance_observer": False},
        {"lag_frequency": 0.0},
        {"rayleigh_alpha": 0.0, "rayleigh_beta": 0.0},
    ],
    ids=["no-integral", "no-payload-estimate", "no-observer", "no-lag", "no-injected-damping"],
)
def test_switched_off_features_leave_no_false_marginal_mode(off: dict[str, Any]) -> None:
    """A feature switched off leaves states that keep their value and touch nothing; the
    coupled check drops them (``arm_loop.without_idle_states``) instead of failing on their
    eigenvalue 1, and still judges everything else with no exemption."""
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_check
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs

    data = spec_data("planar3")
    data["robot"]["control"].update(off)
    spec = validate_spec(data)
    sc = spec.scenarios[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
    arm = build_plant(d.spec, sc).arms[0]
    ctrl = linear_controller(d.spec, d, "arm-collocated", sc)
    p = scenario_postures(d.spec, sc)[10]
    lin = ctrl(arm, p)
    assert lin.marginal == 0
    chk = sampled_check(d.spec, lin, arm, p, spec.sample_time)
    assert chk.stable, chk


def test_arm_c_compiles_without_observers_and_lag(tmp_path: Any) -> None:
    """Without the observers and the lag the law does not read ``first``: the C still
    compiles strictly (an unused parameter is a warning, an error under -Werror)."""
    import shutil
    import subprocess

    from seadesign.embedded.codegen.arm import render_arm
    from seadesign.embedded.codegen.emit import STRICT_CFLAGS

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    data = spec_data("planar3")
    data["robot"]["control"].update({"disturbance_observer": False, "lag_frequency": 0.0})
    data["implementation"].pop("preview")  # the preview's bang reads first
    spec = validate_spec(data)
    for prec in ("float32", "float64"):
        h, c = render_arm("planar3", spec, prec, "a", "b")
        assert "(void)first;" in c
        (tmp_path / "planar3_arm.h").write_text(h)
        (tmp_path / "planar3_arm.c").write_text(c)
        src, obj = str(tmp_path / "planar3_arm.c"), str(tmp_path / "a.o")
        cmd = ["gcc", *STRICT_CFLAGS, "-c", src, "-o", obj]
        r = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stderr


def test_arm_c_compiles_for_joints_without_a_torque_limit(tmp_path: Any) -> None:
    """No limit: the joint is not clipped (no infinite literal, which C99 does not have)."""
    import shutil
    import subprocess

    from seadesign.embedded.codegen.arm import render_arm
    from seadesign.embedded.codegen.emit import STRICT_CFLAGS

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    data = spec_data("planar3")
    for j in data["joints"]:
        j.pop("torque_limit")
    for sc in data["scenarios"]:
        sc.pop("requirements", None)
    # Without the URDF's <limit effort> too: it would be the joints' torque limit.
    urdf = (SPECS / "robots" / "planar3.urdf").read_text()
    spec = validate_spec(data, "", re.sub(r' effort="[^"]*"', "", urdf))
    assert all(j.torque_limit == float("inf") for j in spec.joints)
    for prec in ("float32", "float64"):
        h, c = render_arm("planar3", spec, prec, "a", "b")
        assert not re.search(r"\binf|INFINITY|HUGE_VAL", c)  # fminf is not a literal
        (tmp_path / "planar3_arm.h").write_text(h)
        (tmp_path / "planar3_arm.c").write_text(c)
        r = subprocess.run(
            [
                "gcc",
                *STRICT_CFLAGS,
                "-c",
                str(tmp_path / "planar3_arm.c"),
                "-o",
                str(tmp_path / "a.o"),
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        assert r.returncode == 0, r.stderr
