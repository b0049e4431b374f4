"""The MuJoCo plant (``seadesign.plants.mujoco_plant``) against the CasADi plant, and the
``--plant`` option with and without MuJoCo installed.

Cross-check tolerances (planar3 both as its URDF and as a planar ``robot.links`` chain of the
same values, its arm-level controller, both plants integrated by RK4, each with its own
substep suggestion: 4 per period for the CasADi plant, 1 (position) and 3 (contact) for MuJoCo;
measured differences in the comments). What differs between the engines:

* joint friction: MuJoCo's ``frictionloss`` (a constraint: the joint sticks below the Coulomb
  level) against the CasADi plant's tanh-smoothed law (it creeps below ``v_eps``); the
  Stribeck excess is the same law in both, evaluated at every RK4 stage;
* Dahl hysteresis: at every stage the exact solution over the rotor's increment since the
  step's start in MuJoCo, RK4 of the differential law in CasADi;
* contact: MuJoCo's soft constraint (calibrated to the static K delta; the damping holds up
  to the ~1 % of the applied force the impedance lets through; friction a cone with a linear
  sticking slope) against Kelvin-Voigt with tanh friction.

Without friction and hysteresis the closed loops agree to 1.1e-6 rad (the encoders' quantum
is 7.5e-7 rad): the rigid-body, spring, damping, gravity and payload models match.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys

import numpy as np
import pytest

from seadesign.spec.spec import Spec, load_spec, validate_spec

from .conftest import spec_data
from .test_cli import SPECS, assert_no_traceback, invoke

#: Regulation (4 s, payloads at 3 s): link angles, rad. Measured 2.0e-4 (the friction models
#: around the reversals); a quarter of the requirement's 1e-2 rad would still be far above it.
POSITION_ANGLE_TOL = 5e-4
#: Force (force_soft, 5 s): link angles, rad (measured 9.3e-4: the tip's tangential creep under
#: the tanh friction against MuJoCo's cone) and the normal contact force, N (measured 0.033 N of
#: the 20 N reference: the contact models' damping and friction coupling).
FORCE_ANGLE_TOL = 2.5e-3
FORCE_NORMAL_TOL = 0.1
#: Relative difference of the rms control errors (measured 0.4 % position, 7.3 % force).
RMS_RTOL = 0.15
#: A bench spec scenario for the command-line runs (4 s, no robot: one bench per joint).
SCENARIO = "regulation"


#: planar3's links as a planar chain (``robot.links``): the values of its URDF
#: (specs/robots/planar3.urdf), so both robot forms run the same arm.
PLANAR3_LINKS = [
    {"length": 0.40, "mass": 2.0, "com": 0.200, "inertia": 0.026667},
    {"length": 0.35, "mass": 1.5, "com": 0.175, "inertia": 0.015313},
    {"length": 0.30, "mass": 1.0, "com": 0.150, "inertia": 0.007500},
]

#: The robot forms: the bundled spec's URDF (MuJoCo loads the file) and the planar chain.
ROBOTS = ("urdf", "links")


def _planar3(robot: str) -> Spec:
    if robot == "urdf":
        return load_spec(SPECS / "planar3.yaml")
    data = spec_data("planar3")
    for key in ("urdf", "base_link", "tip_link"):
        del data["robot"][key]
    data["robot"]["links"] = PLANAR3_LINKS
    return validate_spec(data, str(SPECS / "planar3.yaml"))


def _runs(name: str, duration: float, robot: str = "urdf") -> tuple[object, object]:
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.registry import make_controller
    from seadesign.sim.runs import Designs
    from seadesign.sim.simulate import simulate
    from seadesign.spec.modes import primary_controller

    spec = _planar3(robot)
    sc = next(s for s in spec.scenarios if s.name == name)
    sc = dataclasses.replace(sc, duration=duration)
    d = Designs(spec).for_scenario(sc)
    out = []
    for engine in ("casadi", "mujoco"):
        ctrl = make_controller(primary_controller(spec, sc), d, sc)
        out.append(simulate(d.spec, sc, ctrl, build_plant(d.spec, sc, engine)))
    return out[0], out[1]


def _rms(res: object) -> np.ndarray:
    r = res  # SimulationResult
    err = r.controlled - r.reference  # type: ignore[attr-defined]
    return np.sqrt(np.mean(err[r.t > 1.0] ** 2, axis=0))  # type: ignore[attr-defined]


needs_mujoco = pytest.mark.skipif(
    "mujoco" not in sys.modules and __import__("importlib").util.find_spec("mujoco") is None,
    reason="mujoco is not installed (pip install 'seadesign[mujoco]')",
)


@needs_mujoco
@pytest.mark.parametrize("robot", ROBOTS)
def test_position_scenario_agrees(robot: str) -> None:
    a, b = _runs("regulation", 4.0, robot)
    diff = np.abs(a.x[:, 2::4] - b.x[:, 2::4]).max()  # type: ignore[attr-defined]
    assert diff < POSITION_ANGLE_TOL
    np.testing.assert_allclose(_rms(b), _rms(a), rtol=RMS_RTOL)


@needs_mujoco
@pytest.mark.parametrize("robot", ROBOTS)
def test_force_scenario_agrees(robot: str) -> None:
    a, b = _runs("force_soft", 5.0, robot)
    diff = np.abs(a.x[:, 2::4] - b.x[:, 2::4]).max()  # type: ignore[attr-defined]
    assert diff < FORCE_ANGLE_TOL
    fa, fb = a.contact_normal_force, b.contact_normal_force  # type: ignore[attr-defined]
    assert np.abs(fa - fb).max() < FORCE_NORMAL_TOL
    assert fb.max() > 19.0  # the 20 N step was reached on both
    np.testing.assert_allclose(_rms(b), _rms(a), rtol=RMS_RTOL)


@needs_mujoco
def test_open_loop_without_friction_matches() -> None:
    """Rigid bodies, springs, gravity and payloads alone: the engines agree to round-off."""
    from seadesign.plants import Actuator, ArmParameters, Link, PayloadSlot
    from seadesign.plants.arm import Arm
    from seadesign.plants.mujoco_plant import MujocoArm

    p = ArmParameters(
        links=(Link(0.4, 2.0, 0.2, 0.027), Link(0.35, 1.5, 0.175, 0.015)),
        actuators=(Actuator(2.78, 15.0, 5000.0, 0.05), Actuator(1.5, 8.0, 3000.0, 0.03)),
        payload_slots=(PayloadSlot(1, 0.35),),
    )
    arm, mj = Arm(p, 5e-4, 4), MujocoArm(p, 5e-4, 4)
    q0 = np.array([0.3, -0.5])
    xa, xm = arm.rest_state(q0), mj.rest_state(q0)
    np.testing.assert_allclose(xm, xa, atol=1e-9)
    u0, w = arm.holding_torque(q0), np.array([1.5])
    for k in range(1000):
        u = u0 + 5.0 * np.sin(0.01 * k) * np.array([1.0, -1.0])
        pay = w if k >= 500 else None
        xa, xm = arm.step(xa, u, pay), mj.step(xm, u, pay)
    np.testing.assert_allclose(xm, xa, atol=1e-7)


@needs_mujoco
def test_open_loop_urdf_without_friction_matches() -> None:
    """The same for planar3's URDF as MuJoCo loads it, with its masses and inertias scaled and
    a payload off the link's line (measured 4e-9 rad)."""
    from seadesign.plants import Actuator, ArmParameters, PayloadSlot
    from seadesign.plants.arm import Arm
    from seadesign.plants.mujoco_plant import MujocoArm

    robot = load_spec(SPECS / "planar3.yaml").urdf
    assert robot is not None
    robot = dataclasses.replace(robot, mass_scale=(1.1, 0.9, 1.2), inertia_scale=(0.95, 1.05, 1.1))
    p = ArmParameters(
        links=(),
        urdf=robot,
        actuators=(
            Actuator(2.78, 15.0, 5000.0, 0.05),
            Actuator(1.5, 8.0, 3000.0, 0.03),
            Actuator(0.8, 5.0, 2000.0, 0.02),
        ),
        payload_slots=(PayloadSlot(1, 0.35), PayloadSlot(2, 0.1, (0.0, 0.0, 0.05))),
    )
    arm, mj = Arm(p, 5e-4, 4), MujocoArm(p, 5e-4, 4)
    q0 = np.array([0.3, -0.5, 0.4])
    xa, xm = arm.rest_state(q0), mj.rest_state(q0)
    np.testing.assert_allclose(xm, xa, atol=1e-9)
    u0, w = arm.holding_torque(q0), np.array([1.5, 0.7])
    for k in range(1000):
        u = u0 + 5.0 * np.sin(0.01 * k) * np.array([1.0, -1.0, 0.5])
        pay = w if k >= 500 else None
        xa, xm = arm.step(xa, u, pay), mj.step(xm, u, pay)
    np.testing.assert_allclose(xm, xa, atol=1e-7)


@needs_mujoco
def test_cli_simulate_mujoco(tmp_path: object) -> None:
    import json
    from pathlib import Path

    out = Path(str(tmp_path)) / "m.json"
    r = invoke(
        "simulate",
        SPECS / "bench_scenarios.yaml",
        "-s",
        SCENARIO,
        "--plant",
        "mujoco",
        "--json",
        out,
    )
    assert r.exit_code == 0, r.stderr
    assert "mujoco plant steps per sample" in r.stderr
    assert json.loads(out.read_text())["scenarios"]


def test_plant_mujoco_without_mujoco(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the package: a message naming the extra and exit 2, no traceback; the default
    plant runs without it."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    r = invoke("simulate", SPECS / "bench_scenarios.yaml", "-s", SCENARIO, "--plant", "mujoco")
    assert r.exit_code == 2
    assert "seadesign[mujoco]" in r.stderr
    assert_no_traceback(r)
    r = invoke("simulate", SPECS / "bench_scenarios.yaml", "-s", SCENARIO)
    assert r.exit_code == 0, r.stderr


def test_unknown_plant_is_refused() -> None:
    r = invoke("simulate", SPECS / "bench_scenarios.yaml", "-s", SCENARIO, "--plant", "bullet")
    assert r.exit_code == 2
    assert "--plant" in r.stderr
    assert_no_traceback(r)


@needs_mujoco
def test_verify_runs_the_compiled_controller_on_the_mujoco_plant() -> None:
    """``verify --plant mujoco``: the closed-loop checks close the compiled C around the MuJoCo
    arm (the session's plant is the engine's), and planar3_stiff's requirements hold there;
    the coupled checks keep linearising the CasADi model."""
    from seadesign.verification.check import Session
    from seadesign.verification.loop_checks import check_closed_loop, check_requirements

    spec = load_spec(SPECS / "planar3_stiff.yaml")
    session = Session(spec, "mujoco")
    sc = spec.scenarios[0]
    _, plant = session.setup(sc)
    assert type(plant.arms[0]).__name__ == "MujocoArm"
    assert type(session.setup(sc, model=True)[1].arms[0]).__name__ == "Arm"
    closed = check_closed_loop(session, sc)
    assert closed.passed, closed.detail
    met = check_requirements(session, sc)
    assert met.passed, met.detail


def _planar3_actual() -> object:
    """planar3's simulated arm (Stribeck friction on both sides and Dahl hysteresis at every
    joint), without a ball."""
    from seadesign.sim.actual_plant import actual_parameters

    return actual_parameters(load_spec(SPECS / "planar3.yaml"), None, ())[0]


def _drive(arm: object, steps: int) -> np.ndarray:
    """States under large torque sines about the holding torques (many reversals; the
    hysteresis saturates both ways)."""
    q0 = np.array([0.3, 0.5, -0.4])
    x = arm.rest_state(q0)  # type: ignore[attr-defined]
    u0 = arm.holding_torque(q0)  # type: ignore[attr-defined]
    amplitude, frequency = np.array([30.0, 15.0, 6.0]), np.array([1.0, 1.5, 2.0])
    out = np.empty((steps, x.size))
    for k in range(steps):
        u = u0 + amplitude * np.sin(2.0 * np.pi * frequency * k * 5e-4)
        x = arm.step(x, u)  # type: ignore[attr-defined]
        out[k] = x
    return out


@needs_mujoco
@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_native_and_python_passive_forces_are_the_same_operations(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The compiled plugin and the Python callback (no compiler) give the same trajectory."""
    from seadesign.plants.mujoco_plant import MujocoArm

    p = _planar3_actual()
    native = MujocoArm(p, 5e-4)  # type: ignore[arg-type]
    monkeypatch.setenv("SEADESIGN_COMPILE", "0")
    python = MujocoArm(p, 5e-4)  # type: ignore[arg-type]
    assert (native.passive, python.passive) == ("plugin", "python")
    np.testing.assert_array_equal(_drive(native, 1000), _drive(python, 1000))


@needs_mujoco
def test_python_callback_is_set_only_while_stepping(monkeypatch: pytest.MonkeyPatch) -> None:
    """The Python evaluator's callback is global to the process: it replaces any other one
    for one ``mj_step`` call (a foreign callback adding a large force does not act while the
    arm steps) and the previous callback is restored; two arms stepped in turn move as each
    alone (the callback acts on its own data only)."""
    import mujoco

    from seadesign.plants.mujoco_plant import MujocoArm

    monkeypatch.setenv("SEADESIGN_COMPILE", "0")
    p = _planar3_actual()
    a, b, alone = (MujocoArm(p, 5e-4) for _ in range(3))  # type: ignore[arg-type]
    assert a.passive == "python"
    q0 = np.array([0.3, 0.5, -0.4])
    xa = xb = xalone = a.rest_state(q0)
    u0 = a.holding_torque(q0)

    def foreign(m: object, d: object) -> None:
        d.qfrc_passive[:] += 100.0  # type: ignore[attr-defined]

    mujoco.set_mjcb_passive(foreign)
    try:
        previous = mujoco.get_mjcb_passive()
        for k in range(200):
            u = u0 + 20.0 * np.sin(0.05 * k)
            xa, xb = a.step(xa, u), b.step(xb, -u)
            assert mujoco.get_mjcb_passive() is previous
    finally:
        mujoco.set_mjcb_passive(None)
    mujoco.MjSpec().compile()  # no Python callback is left behind to break compilation
    for k in range(200):
        xalone = alone.step(xalone, u0 + 20.0 * np.sin(0.05 * k))
    np.testing.assert_array_equal(xa, xalone)


@needs_mujoco
def test_default_substeps_are_as_accurate_as_four_times_as_many() -> None:
    """MuJoCo's own substep suggestion (no steep tanh mode: the Coulomb level is a constraint)
    is below the CasADi plant's and resolves the arm: against 4x the substeps the link angles
    differ by 4.9e-6 rad over 2 s of large sines (the earlier scheme, Stribeck and Dahl held
    over each substep, differed by 3.0e-5 at the CasADi plant's 4 substeps)."""
    from seadesign.plants.arm import Arm
    from seadesign.plants.mujoco_plant import MujocoArm

    p = _planar3_actual()
    arm = MujocoArm(p, 5e-4)  # type: ignore[arg-type]
    assert arm.substeps == MujocoArm.suggest_substeps(p, 5e-4)  # type: ignore[arg-type]
    assert arm.substeps < Arm.suggest_substeps(p, 5e-4)  # type: ignore[arg-type]
    coarse = _drive(arm, 4000)
    fine = _drive(MujocoArm(p, 5e-4, 4 * arm.substeps), 4000)  # type: ignore[arg-type]
    assert np.abs(coarse[:, 6:9] - fine[:, 6:9]).max() < 1.5e-5


@needs_mujoco
def test_mujoco_log_goes_to_the_cache_not_the_working_directory(
    tmp_path: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A diverging MuJoCo arm makes MuJoCo warn ("Nan, Inf or huge value in QVEL"): the warning
    is written to the cache's MuJoCo log, not to MUJOCO_LOG.TXT in the working directory, and
    the state stays non-finite for ``simulate`` to report."""
    from pathlib import Path

    from seadesign.plants.mujoco_plant import MujocoArm, log_file

    work, cache = Path(str(tmp_path), "work"), Path(str(tmp_path), "cache")
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("SEADESIGN_CACHE", str(cache))
    arm = MujocoArm(_planar3_actual(), 5e-4)  # type: ignore[arg-type]
    x = arm.rest_state(np.array([0.3, 0.5, -0.4]))
    x[3] = np.nan  # a link velocity
    x = arm.step(x, np.zeros(3))
    assert not np.isfinite(x).all()
    assert log_file() == cache / "mujoco" / "MUJOCO_LOG.TXT"
    assert "QVEL" in log_file().read_text()
    assert list(work.iterdir()) == []
