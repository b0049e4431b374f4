"""The physics engines a closed loop can run on, and the refusal of one that is not there."""

from __future__ import annotations


def require_engine(engine: str, field: str = "engine") -> None:
    """Refuse an ``engine`` that names no engine of ``plants.engines.PLANTS``, and the MuJoCo
    engine without its extra (``mujoco_plant.require``): both ``SpecError``/exit code 2, the
    message naming ``field``."""
    from seadesign.errors import Problem, SpecError
    from seadesign.plants.engines import PLANTS

    if engine not in PLANTS:
        message = f"must be one of {', '.join(PLANTS)}, got {engine!r}"
        raise SpecError([Problem(field, message)])
    if engine == "mujoco":
        from seadesign.plants.mujoco_plant import require

        require()
