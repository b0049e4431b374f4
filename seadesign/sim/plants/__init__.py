"""Simulated plants for closed-loop tests of the designed controllers.

``Arm`` (``seadesign.sim.plants.arm``): an n-link planar arm in a vertical plane with a series
elastic actuator at every joint, optional friction, gearbox hysteresis, a ball to push against
and payload masses attachable at run time. Its parameters are the frozen dataclasses of
``seadesign.sim.plants.parameters``; its equations are derived once with CasADi in
``seadesign.sim.plants.symbolic`` (the only module here that imports casadi).
"""

from seadesign.sim.plants.arm import RK4_SAFE_STEP, Arm, ArmOutputs
from seadesign.sim.plants.parameters import (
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
