"""The physics engines a plant can be built with: ``casadi`` (``Arm``, our model, RK4) or
``mujoco`` (``MujocoArm``, the same parameters as a MuJoCo model; the optional extra)."""

from __future__ import annotations

from typing import Any

from seadesign.plants.arm import Arm
from seadesign.plants.parameters import ArmParameters

#: The engines, the default first.
PLANTS = ("casadi", "mujoco")


def make_arm(engine: str, p: ArmParameters, dt: float, substeps: int | None) -> Any:
    """One arm of ``engine`` stepping periods of ``dt`` in ``substeps`` (None: suggested)."""
    if engine == "mujoco":
        from seadesign.plants.mujoco_plant import MujocoArm, require

        require()
        return MujocoArm(p, dt, substeps)
    if engine == "casadi":
        return Arm(p, dt, substeps)
    raise ValueError(f"unknown plant {engine!r} (expected one of {', '.join(PLANTS)})")


def resized(a: Any, dt: float, substeps: int) -> Any:
    """The same arm (either engine) stepping periods of ``dt`` (a fractional hold)."""
    return a.resized(dt, substeps) if hasattr(a, "resized") else Arm(a.params, dt, substeps)
