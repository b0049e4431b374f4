"""Public robot descriptions as they come (example-robot-data, the extra ``seadesign[robots]``,
in the lock): ``check`` passes and ``simulate`` runs a short position scenario on a two-joint
arm (the double pendulum), UR5 (massless frame links, 6 spatial joints), Panda (7 of 9 movable
joints, massless link8) and Z1 (its tip at the last joint's origin, a gripper joint outside the
chain); the MuJoCo plant loads UR5 without its meshes; the two adam-robotics 0.5.0 failures
worked around (``urdf_text``, ``urdf_dynamics.frame_jacobian``) are pinned, so that a release
that fixes them is noticed; the Panda's arm-level gains: at 3000 N m/rad everywhere the mode no
gains damp is named (``gain_limits``), with SEAs sized for its drives they are designed. The
specs are built here (``public_robots``)."""

from __future__ import annotations

import importlib.metadata
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.errors import SpecError
from seadesign.spec.spec import validate_spec

from .public_robots import PACKAGE, ROBOTS, needs_robots, panda_for_seas, robot_spec, sized_spec
from .test_cli import assert_no_traceback, invoke

pytestmark = needs_robots

#: The adam-robotics release whose two failures are worked around here.
ADAM_VERSION = "0.5.0"
#: Central differences of the kinematics, step (rad) and agreement (the truncation error
#: ~h^2 |d^3 p| ~ 1e-10 on arms of ~1 m, round-off ~1e-16 / h).
FD_STEP = 1e-6
FD_TOL = 1e-7


def urdf_file(robot: str) -> Path:
    from seadesign.spec.urdf_package import installed_share_dirs, resolve_uri

    path = resolve_uri(f"{PACKAGE}/{ROBOTS[robot][0]}", installed_share_dirs(), Path("."))
    assert path is not None
    return path


def write(tmp_path: Path, data: dict[str, Any]) -> Path:
    spec = tmp_path / f"{data['name']}.yaml"
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    return spec


@pytest.mark.slow
@pytest.mark.parametrize("robot", list(ROBOTS))
def test_check_and_simulate(robot: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """check passes, simulate runs the 0.2 s scenario: one row of metrics per joint, finite."""
    monkeypatch.setenv("SEADESIGN_COMPILE", "0")  # a short run: compiling would dominate
    spec = write(tmp_path, sized_spec(robot))
    result = invoke("check", spec)
    assert result.exit_code == 0, result.output
    assert "valid seadesign spec" in result.stdout
    result = invoke("simulate", spec, "--json", tmp_path / "m.json")
    assert_no_traceback(result)
    assert result.exit_code == 0, result.output
    metrics = (tmp_path / "m.json").read_text()
    for joint in ROBOTS[robot][3]:
        assert joint in metrics
    assert "NaN" not in metrics and "Infinity" not in metrics


def test_urdf_effort_is_the_torque_limit_and_check_says_so(tmp_path: Path) -> None:
    spec = write(tmp_path, robot_spec("ur5"))
    result = invoke("check", spec)
    assert result.exit_code == 0, result.output
    assert "note: joint wrist_1_joint: torque_limit 28 N m from the URDF's <limit effort>" in (
        result.stdout
    )
    s = validate_spec(robot_spec("ur5"), str(spec))
    assert [j.torque_limit for j in s.joints] == [150.0] * 3 + [28.0] * 3


def test_simulate_says_the_spec_notes_too(capsys: pytest.CaptureFixture[str]) -> None:
    """The commands that run a spec print its notes on stderr (``cli.common.spec_notes``)."""
    from seadesign.cli.common import spec_notes

    s = validate_spec(robot_spec("ur5"), "ur5.yaml")
    spec_notes(s)
    err = capsys.readouterr().err
    assert "note: joint wrist_1_joint: torque_limit 28 N m" in err
    assert err.count("note:") == len(s.notes) == 6


def test_a_reference_beyond_the_urdf_limits_is_a_warning(tmp_path: Path) -> None:
    data = robot_spec("panda")
    data["scenarios"][0]["references"][3] = {"type": "constant", "value": 0.5}
    s = validate_spec(data, str(tmp_path / "p.yaml"))
    (warning,) = [n for n in s.notes if n.startswith("warning:")]
    assert "panda_joint4's reference spans [0.5, 0.5] rad" in warning
    assert "[-3.0718, -0.0698]" in warning


def refused(data: dict[str, Any], tmp_path: Path) -> list[str]:
    with pytest.raises(SpecError) as err:
        validate_spec(data, str(tmp_path / "spec.yaml"))
    return [str(p) for p in err.value.problems]


def test_payload_on_a_zero_length_link_needs_an_offset(tmp_path: Path) -> None:
    """Z1's link06 is at joint6's origin: a position along it is refused (pointing to offset),
    an offset in its frame is accepted and places the payload there."""
    data = robot_spec("z1")
    data["scenarios"][0]["payloads"] = [{"link": 5, "position": 0.05, "mass": 0.5, "time": 0.1}]
    (problem,) = refused(data, tmp_path)
    assert problem.startswith("scenarios[0].payloads[0].position: link 5 ('link06'")
    assert "offset: [x, y, z]" in problem
    data["scenarios"][0]["payloads"] = [
        {"link": 5, "offset": [0.05, 0.0, 0.0], "mass": 0.5, "time": 0.1}
    ]
    s = validate_spec(data, str(tmp_path / "spec.yaml"))
    assert s.scenarios[0].payloads[0].offset == (0.05, 0.0, 0.0)


def test_contact_on_a_non_planar_arm_is_refused(tmp_path: Path) -> None:
    data = robot_spec("ur5")
    data["scenarios"][0]["ball"] = {
        "center": [0.5, 0.2],
        "radius": 0.05,
        "stiffness": 1e4,
        "damping": 10.0,
    }
    (problem,) = refused(data, tmp_path)
    assert problem.startswith("scenarios[0].ball: contact needs an arm that moves in the world's")


def test_unresolvable_package_and_bad_locked_joints(tmp_path: Path) -> None:
    data = robot_spec("panda")
    data["robot"]["urdf"] = "package://no-such-package/robots/arm.urdf"
    (problem,) = refused(data, tmp_path)
    assert problem.startswith("robot.urdf: package://no-such-package/robots/arm.urdf: package")
    assert "searched:" in problem and "pip install seadesign[robots]" in problem
    data = robot_spec("panda")
    data["robot"]["locked_joints"] = {
        "panda_finger_joint1": 0.5,
        "panda_joint3": 0.0,
        "thumb": 0.0,
    }
    problems = refused(data, tmp_path)
    assert any(
        p.startswith("robot.locked_joints.panda_finger_joint1: 0.5 is outside") for p in problems
    )
    assert any(p.startswith("robot.locked_joints.panda_joint3: joint") for p in problems)
    assert any(p.startswith("robot.locked_joints.thumb: no joint") for p in problems)


def test_a_locked_finger_moves_its_link(tmp_path: Path) -> None:
    """``locked_joints: {panda_finger_joint1: 0.02}``: the left finger's origin moves 0.02 m
    along its axis (the hand's y) in the engines' text, against the URDF at zero."""
    from adam.casadi import KinDynComputations

    data = robot_spec("panda")
    data["robot"]["locked_joints"] = {"panda_finger_joint1": 0.02}
    at = {}
    for locked in (True, False):
        if not locked:
            del data["robot"]["locked_joints"]
        urdf = validate_spec(data, str(tmp_path / "s.yaml")).urdf
        assert urdf is not None
        kd = KinDynComputations(urdf.scaled_text(), list(urdf.joints))
        T = np.array(kd.forward_kinematics_fun("panda_leftfinger")(np.eye(4), np.zeros(7)))
        hand = np.array(kd.forward_kinematics_fun("panda_hand")(np.eye(4), np.zeros(7)))
        at[locked] = (T[:3, 3], hand[:3, 1])
    np.testing.assert_allclose(at[True][0] - at[False][0], 0.02 * at[False][1], atol=1e-12)


def test_adam_fails_on_movable_joints_left_out() -> None:
    """adam-robotics 0.5.0's mass matrix raises for the Panda with its 7 arm joints listed and
    its finger joints not (why ``urdf_text`` fixes every joint outside the chain). When this
    test fails, a new adam fixed it: check and drop the workaround."""
    import casadi as ca
    from adam.casadi import KinDynComputations

    assert importlib.metadata.version("adam-robotics") == ADAM_VERSION
    kd = KinDynComputations(urdf_file("panda").read_text(), list(ROBOTS["panda"][3]))
    with pytest.raises(RuntimeError, match="incompatible dimensions"):
        kd.mass_matrix(ca.SX.eye(4), ca.SX.sym("q", 7))


def test_adam_jacobian_fails_for_two_joints() -> None:
    """adam-robotics 0.5.0's ``jacobian`` raises for exactly two listed joints (why
    ``frame_jacobian`` computes it)."""
    import casadi as ca
    from adam.casadi import KinDynComputations

    assert importlib.metadata.version("adam-robotics") == ADAM_VERSION
    kd = KinDynComputations(urdf_file("double_pendulum").read_text(), ["joint1", "joint2"])
    with pytest.raises(RuntimeError, match="Mismatching number of columns"):
        kd.jacobian("link2", ca.SX.eye(4), ca.SX.sym("q", 2))


def _fd_jacobian(fk: Any, q: np.ndarray) -> np.ndarray:
    """Central differences: linear rows of the frame's position, angular rows
    ``vee(dR/dq_j R^T)``."""
    n = len(q)
    J = np.zeros((6, n))
    R = np.array(fk(q))[:3, :3]
    for j in range(n):
        e = np.zeros(n)
        e[j] = FD_STEP
        Tp, Tm = np.array(fk(q + e)), np.array(fk(q - e))
        J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * FD_STEP)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * FD_STEP) @ R.T
        J[3:, j] = (W[2, 1], W[0, 2], W[1, 0])
    return J


@pytest.mark.parametrize(("robot", "link"), [("double_pendulum", "link2"), ("ur5", "tool0")])
def test_frame_jacobian(robot: str, link: str, tmp_path: Path) -> None:
    """``frame_jacobian`` against central differences (any n) and against adam's own (n != 2)
    at random postures."""
    import casadi as ca

    from seadesign.plants.urdf_dynamics import frame_jacobian, kindyn

    urdf = validate_spec(robot_spec(robot), str(tmp_path / "s.yaml")).urdf
    assert urdf is not None
    kd = kindyn(urdf, 9.81)
    q = ca.SX.sym("q", urdf.n)
    T, J = frame_jacobian(urdf, kd, link, q)
    f = ca.Function("f", [q], [T, J])
    fk = ca.Function("fk", [q], [T])
    adam = None if urdf.n == 2 else ca.Function("a", [q], [kd.jacobian(link, ca.SX.eye(4), q)])
    rng = np.random.default_rng(3)
    for _ in range(5):
        qv = rng.uniform(-np.pi, np.pi, urdf.n)
        ours = np.array(f(qv)[1])
        np.testing.assert_allclose(ours, _fd_jacobian(fk, qv), atol=FD_TOL)
        if adam is not None:
            np.testing.assert_allclose(ours, np.array(adam(qv))[:, 6:], atol=1e-12)


def test_mujoco_loads_ur5_without_its_meshes(tmp_path: Path) -> None:
    """UR5 with its mesh URIs pointing at a package that is not on the machine loads (its
    geometry dropped); given package_dirs where the meshes are, they are kept (for viewing,
    never colliding) and the model still loads."""
    pytest.importorskip("mujoco")
    from seadesign.plants.mujoco_model import build_spec
    from seadesign.plants.nominal import nominal_arm

    text = urdf_file("ur5").read_text().replace("package://example-robot-data/", "package://gone/")
    (tmp_path / "ur5.urdf").write_text(text)
    (tmp_path / "empty").mkdir()
    data = robot_spec("ur5")
    data["robot"].update(urdf="ur5.urdf", package_dirs=["empty"])
    model = build_spec(nominal_arm(validate_spec(data, str(tmp_path / "s.yaml"))))[0].compile()
    assert model.nmesh == 0 and model.njnt == 12  # 6 link hinges, 6 rotors
    meshes = urdf_file("ur5").parents[1] / "meshes" / "ur5"  # ur_description/meshes/ur5
    shutil.copytree(meshes, tmp_path / "gone" / "robots" / "ur_description" / "meshes" / "ur5")
    data["robot"]["package_dirs"] = ["."]
    model = build_spec(nominal_arm(validate_spec(data, str(tmp_path / "s.yaml"))))[0].compile()
    assert model.nmesh > 0 and model.njnt == 12


def _panda_loop(data: dict[str, Any], tmp_path: Path) -> tuple[Any, Any, Any, np.ndarray]:
    """The Panda's coupled sampled loop at the zero posture and the largest delay, the
    collocated law with every gain free, at the search's start (``Space.start``)."""
    from seadesign.design.arm.gain_models import ParametricLaw, link_arms, make_models
    from seadesign.design.arm.gain_space import Space
    from seadesign.design.arm.law import LawParts
    from seadesign.design.arm.postures import Posture
    from seadesign.spec.arm_control import ArmControl

    data["robot"]["control"] = {"mode": "collocated"}
    spec = validate_spec(data, str(tmp_path / "panda.yaml"))
    given = ArmControl.of(spec.data)
    law = ParametricLaw(spec, given, given.free, LawParts(True, True, True))
    arm = link_arms(spec, ())[(1.0, 1.0)]
    p = Posture(0.0, np.zeros(7), np.zeros(0))
    delay = spec.joints[0].implementation.max_delay
    (m,) = make_models(law, spec, ((1.0, 1.0), arm), [(1.0, 1.0)], p, [delay])
    space = Space(given.free, (30.0, 760.0), 0.2)  # the Rayleigh terms start at 0: band unused
    return spec, law, m, space.theta(space.start())


def test_panda_mode_no_gains_damp_is_named(tmp_path: Path) -> None:
    """The Panda at 3000 N m/rad everywhere (``sized_spec``), 1 ms sample and delay,
    differenced velocities: the loop's unstable mode at the upright posture is the links of
    the coaxial joints 1, 3 and 5 ringing on their springs at ~530 rad/s with the motors still
    (not the wrist), and the diagnosis says so with the lags; measured velocities (the lag
    cut from 76 to 46 deg) make the same loop stable: the velocity path's lag is the cause."""
    from seadesign.design.arm.gain_limits import explain, least_damped_mode
    from seadesign.design.arm.gain_models import least_damping

    spec, law, m, theta = _panda_loop(sized_spec("panda"), tmp_path)
    cause = least_damped_mode(spec, law, m, theta)
    assert cause.damping == pytest.approx(least_damping(spec, law, m, theta), abs=1e-9)
    assert cause.damping < 0.0 and cause.locked_motor
    assert set(cause.links) == {"panda_joint1", "panda_joint3", "panda_joint5"}
    assert 500.0 < cause.frequency < 560.0
    assert 70.0 < cause.velocity_lag < 80.0 and 40.0 < cause.position_lag < 50.0
    text = explain(spec, cause)
    assert text.startswith("the least damped mode (-0.0")
    assert "softer springs at panda_joint3, panda_joint5, panda_joint1" in text
    data = sized_spec("panda")
    data["robot"]["control"] = {"mode": "collocated"}
    data["implementation"] = {"velocity": "measured"}  # the law is the same (it reads max_delay)
    measured = validate_spec(data, str(tmp_path / "panda.yaml"))
    assert least_damping(measured, law, m, theta) > 0.0


#: The gains the full design of all eight found for ``panda_for_seas`` (``design_gains``: least
#: damping 0.0599 on its 33 loops, 153 evaluations, 6 min of CPU), rounded; the test leaves
#: ``damping`` to the design.
PANDA_GAINS = {
    "motor_stiffness": 3.0,
    "integral_rate": 1.0,
    "lag_stiffness": 1.3,
    "lag_frequency": 1.4,
    "rayleigh_alpha": 0.0,
    "rayleigh_beta": 1e-4,
    "payload_gain": 3.0,
}


@pytest.mark.slow
def test_panda_gains_designed_for_plausible_seas(tmp_path: Path) -> None:
    """The Panda with SEAs sized for its drives (``panda_for_seas``), held at the upright
    posture (where the coaxial joints ring fastest; the loops are its three delays: with the
    0.2 s step's 33 loops the same design took 137 s of CPU, least damping 0.0592): synth's
    gain design (the motor damping free) holds its loops at the design's floor, and the
    designed gains, given to a law with no free gain, hold every loop of the bank again (a
    numeric law, not the searched Function of the gains)."""
    from seadesign.design.arm.gain_models import ParametricLaw, least_damping, model_bank
    from seadesign.design.arm.gains import DAMPING_FLOOR, design_gains, spec_with_control
    from seadesign.design.arm.law import LawParts
    from seadesign.spec.arm_control import ArmControl

    data = panda_for_seas()
    data["scenarios"][0]["references"] = [  # held at the upright posture
        {"type": "constant", "value": 0.0, "relative": True} for _ in range(7)
    ]
    data["robot"]["control"] = {"mode": "collocated", **PANDA_GAINS}
    spec = validate_spec(data, str(tmp_path / "panda.yaml"))
    g = design_gains(spec)
    assert g.designed == ("damping",)
    assert g.least_damping >= DAMPING_FLOOR, g.summary()
    fixed = spec_with_control(spec, g.settings)
    given = ArmControl.of(fixed.data)
    assert given.free == ()
    law = ParametricLaw(fixed, given, (), LawParts.of(given))
    bank = model_bank(fixed, law)
    assert len(bank) == g.loops
    worst = min(least_damping(fixed, law, m, np.zeros(0)) for m in bank)
    assert worst == pytest.approx(g.least_damping, abs=1e-6)
    print(g.summary(), f"{g.evaluations} evaluations, {g.seconds:.1f} s")
