"""Specs for public robot descriptions (example-robot-data, the extra ``seadesign[robots]``),
built in the tests: an SEA of plausible size at every chain joint, one short position scenario.

Sizes: a motor rotor of ``ROTOR_INERTIA`` behind a ``GEAR``:1 gearbox (reflected motor inertia
``J = r^2 J_rotor``), a spring scaled to the robot (``stiffness``, N m/rad), and a nominal link
inertia per joint from the URDF arm's own mass matrix at the zero posture (its diagonal,
floored at ``MIN_LINK_INERTIA``: the decentralised law designs each joint for it).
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
