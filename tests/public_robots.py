"""Specs for public robot descriptions (example-robot-data, the extra ``seadesign[robots]``),
built in the tests: an SEA of plausible size at every chain joint, one short position scenario.

Sizes: a motor rotor of ``ROTOR_INERTIA`` behind a ``GEAR``:1 gearbox (reflected motor inertia
``J = r^2 J_rotor``), a spring scaled to the robot (``stiffness``, N m/rad), and a nominal link
inertia per joint from the URDF arm's own mass matrix at the zero posture (its diagonal,
floored at ``MIN_LINK_INERTIA``: the decentralised law designs each joint for it);
``panda_for_seas`` sizes the Panda's SEAs joint by joint (``resized``), as its drives suggest.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
import pytest

#: The URDFs' package (example-robot-data's share folder names it so).
PACKAGE = "package://example-robot-data/robots"

#: A small servo motor's rotor (kg m^2) behind a 100:1 gearbox.
ROTOR_INERTIA = 2e-5
GEAR = 100.0
#: The smallest nominal link inertia a joint is designed for (kg m^2): a wrist's mass matrix
#: entry at the zero posture can be ~1e-4.
MIN_LINK_INERTIA = 0.01

needs_robots = pytest.mark.skipif(
    importlib.util.find_spec("cmeel") is None,
    reason="example-robot-data is not installed (pip install 'seadesign[robots]')",
)

#: name -> (URDF under PACKAGE, base link, tip link, chain joints, spring stiffness N m/rad).
ROBOTS: dict[str, tuple[str, str, str, list[str], float]] = {
    "double_pendulum": (
        "double_pendulum_description/urdf/double_pendulum.urdf",
        "base_link",
        "link2",
        ["joint1", "joint2"],
        300.0,
    ),
    "ur5": (
        "ur_description/urdf/ur5_robot.urdf",
        "world",
        "tool0",
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ],
        3000.0,
    ),
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_link0",
        "panda_link8",
        [f"panda_joint{i}" for i in range(1, 8)],
        3000.0,
    ),
    "z1": (
        "z1_description/urdf/z1.urdf",
        "world",
        "link06",
        [f"joint{i}" for i in range(1, 7)],
        1000.0,
    ),
}


def joint_entry(name: str, stiffness: float, link_inertia: float) -> dict[str, Any]:
    """One SEA joint: reflected motor inertia ``GEAR^2 ROTOR_INERTIA``, its viscous damping, the
    spring, a moderate pole region and an observer that a 1 ms sample supports."""
    return {
        "name": name,
        "mode": "position",
        "nominal": {
            "motor_inertia": GEAR**2 * ROTOR_INERTIA,
            "motor_damping": 1.0,
            "stiffness": stiffness,
            "link_inertia": link_inertia,
            "link_damping": 0.05,
        },
        "observer": {"bandwidth": 60.0},
        "design": {"decay_rate": 5.0, "min_damping": 0.7, "max_natural_frequency": 40.0},
        "disturbance_bounds": {"matched": 500.0, "mismatched": 1000.0},
    }


def robot_spec(
    robot: str, duration: float = 0.2, link_inertia: list[float] | None = None
) -> dict[str, Any]:
    """The spec of the module docstring for ``ROBOTS[robot]`` (link inertias given, or 1)."""
    urdf, base, tip, joints, k = ROBOTS[robot]
    inertias = link_inertia or [1.0] * len(joints)
    return {
        "seadesign": 1,
        "name": robot,
        "sample_time": 0.001,
        "joints": [joint_entry(j, k, m) for j, m in zip(joints, inertias, strict=True)],
        "robot": {"urdf": f"{PACKAGE}/{urdf}", "base_link": base, "tip_link": tip},
        "scenarios": [
            {
                "name": "hold",
                "duration": duration,
                "mode": "position",
                "references": [
                    {
                        "type": "step",
                        "relative": True,
                        "steps": [{"time": 0.05, "value": 0.02}],
                        "transition": 0.05,
                    }
                    for _ in joints
                ],
            }
        ],
    }


def sized_spec(robot: str, duration: float = 0.2) -> dict[str, Any]:
    """``robot_spec`` with each joint's nominal link inertia the URDF arm's mass-matrix
    diagonal at the zero posture (floored at ``MIN_LINK_INERTIA``)."""
    from seadesign.plants.urdf_dynamics import kindyn
    from seadesign.spec.spec import validate_spec

    data = robot_spec(robot, duration)
    urdf = validate_spec(data, "robot.yaml").urdf
    assert urdf is not None
    M = np.array(kindyn(urdf, 9.81).mass_matrix_fun()(np.eye(4), np.zeros(urdf.n)))[6:, 6:]
    inertias = [max(float(M[i, i]), MIN_LINK_INERTIA) for i in range(urdf.n)]
    return robot_spec(robot, duration, inertias)


#: A light distal actuator (the bundled UR5's wrists): a 5e-6 kg m^2 rotor behind the same gear
#: (reflected 0.05 kg m^2), its viscous damping scaled with it, and a spring of 300 N m/rad.
LIGHT_ROTOR_INERTIA = 5e-6
LIGHT_MOTOR_DAMPING = 0.25
LIGHT_STIFFNESS = 300.0


def resized(
    data: dict[str, Any], joints: range | list[int], stiffness: float, light: bool = False
) -> dict[str, Any]:
    """``data`` with the springs of ``joints`` (indices) set to ``stiffness`` N m/rad, and their
    motors the light actuator's (``LIGHT_ROTOR_INERTIA``, ``LIGHT_MOTOR_DAMPING``) if ``light``."""
    for i in joints:
        nominal = data["joints"][i]["nominal"]
        nominal["stiffness"] = stiffness
        if light:
            nominal["motor_inertia"] = GEAR**2 * LIGHT_ROTOR_INERTIA
            nominal["motor_damping"] = LIGHT_MOTOR_DAMPING
    return data


def panda_for_seas(duration: float = 0.2) -> dict[str, Any]:
    """``sized_spec("panda")`` with SEAs sized as a user would for the Panda, whose own drives
    are 87 N m at joints 1-4 and 12 N m at 5-7 (its URDF's ``<limit effort>``): springs of
    1500 N m/rad at 1-4 (58 mrad at full torque) and the light actuator at 5-7
    (``LIGHT_STIFFNESS``: 40 mrad at 12 N m). At 3000 N m/rad everywhere the links of the
    coaxial joints 1, 3 and 5 ring on their springs at ~530 rad/s at the upright posture,
    where the 1 ms delay, the hold and the differenced velocities lag the motors' feedback by
    46 / 76 deg: no gains of the collocated family hold it (``gain_limits``)."""
    data = resized(sized_spec("panda", duration), range(4), 1500.0)
    return resized(data, range(4, 7), LIGHT_STIFFNESS, light=True)
