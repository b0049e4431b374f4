"""Stage 2, the plants: the simulated SEA arm that controllers are designed for and run on.

``Arm`` (``seadesign.plants.arm``): an n-link planar arm in a vertical plane with a series
elastic actuator at every joint, optional friction, gearbox hysteresis, a ball to push against
and payload masses attachable at run time. Its parameters are the frozen dataclasses of
``seadesign.plants.parameters``; its equations are derived once with CasADi in
``seadesign.plants.symbolic`` (the link side's in ``link_side``), its period compiled to C
(``compiled``), read from a URDF (``urdf_dynamics``), or in MuJoCo (``mujoco_model``,
``mujoco_plant``, ``mujoco_friction``), chosen by ``engines``.

May import: ``seadesign.spec`` and the shared top-level modules.
"""

from seadesign.plants.arm import RK4_SAFE_STEP, Arm, ArmOutputs
from seadesign.plants.parameters import (
    STANDARD_GRAVITY,
    Actuator,
    ArmParameters,
    Ball,
    Friction,
    Hysteresis,
    Link,
    PayloadSlot,
)

__all__ = [
    "RK4_SAFE_STEP",
    "STANDARD_GRAVITY",
    "Actuator",
    "Arm",
    "ArmOutputs",
    "ArmParameters",
    "Ball",
    "Friction",
    "Hysteresis",
    "Link",
    "PayloadSlot",
]
