"""Samples of a spec's actual plant for robustness campaigns (``seadesign sweep``).

Sample ``k`` of a campaign with seed ``s`` is the spec with two seeds replaced: ``actual.seed``
(the draw of the uncertain parameters, ``actual_plant.actual_parameters``: uniform, relative, one
draw per joint and key) and ``implementation.seed`` (the sensor noise). Both come from numpy's
``SeedSequence([s, k])``, so each sample is independent of the others and of how many samples
a campaign has, and re-running sample ``k`` alone (``seadesign simulate SPEC --draw K``)
builds exactly its plant and noise. The spec's own draw (its ``actual.seed``) is untouched:
a sample is a spec like any other, which every command runs unchanged.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from seadesign.errors import Problem, SpecError
from seadesign.plants import ArmParameters
from seadesign.sim.actual_plant import actual_parameters
from seadesign.spec.scenarios import UNCERTAIN_KEYS
from seadesign.spec.spec import Spec, validate_spec

#: Largest seed drawn for a sample (the spec's seeds are non-negative integers; 32 bits keep
#: them exact in JSON and YAML).
SEED_BOUND = 2**32


def sample_seeds(seed: int, k: int) -> tuple[int, int]:
    """(plant seed, sensor-noise seed) of sample ``k`` of a campaign with ``seed``."""
    plant, noise = np.random.SeedSequence([seed, k]).generate_state(2, dtype=np.uint32)
    return int(plant), int(noise)


def uncertainty(spec: Spec) -> dict[str, float]:
    """The spec's ``actual.uncertainty`` (relative, per key); refused if absent or all zero."""
    unc = (spec.data.get("actual") or {}).get("uncertainty") or {}
    if not any(v > 0.0 for v in unc.values()):
        raise SpecError(
            [
                Problem(
                    "actual.uncertainty",
                    "a sweep draws plants from it: give the relative spread of at least one of "
                    f"{', '.join(UNCERTAIN_KEYS)} (e.g. {{stiffness: 0.05}})",
                )
            ],
            spec.source,
        )
    return {k: float(v) for k, v in unc.items()}


def sample_spec(spec: Spec, seed: int, k: int) -> Spec:
    """``spec`` with the plant and noise seeds of sample ``k`` (same source, same design)."""
    plant, noise = sample_seeds(seed, k)
    data = spec.data
    data.setdefault("actual", {})["seed"] = plant
    data.setdefault("implementation", {})["seed"] = noise
    return replace(validate_spec(data, spec.source), source=spec.source)


def drawn_parameters(spec: Spec) -> dict[str, float]:
    """The actual values of the parameters the spec's uncertainty draws (``joint.key``, SI
    units), as ``actual_parameters`` builds them; explicit values in ``actual.joints`` are not
    drawn and not listed."""
    unc = uncertainty(spec)
    data = spec.data
    explicit = (data.get("actual") or {}).get("joints") or [{} for _ in spec.joints]
    params: list[ArmParameters] = actual_parameters(spec, None, ())
    robot = data.get("robot") is not None
    out: dict[str, float] = {}
    for i, j in enumerate(spec.joints):
        p = params[0] if robot else params[i]
        local = i if robot else 0
        a = p.actuators[local]
        if p.urdf is not None:  # a URDF's bodies: their mass and inertia scales as drawn
            ms, js = p.urdf.scales()
            mass, inertia = p.urdf.bodies[local].mass * ms[local], js[local]
        else:
            mass, inertia = p.links[local].mass, p.links[local].inertia
        values: dict[str, Any] = {
            "motor_inertia": a.motor_inertia,
            "motor_damping": a.motor_damping,
            "stiffness": a.stiffness,
            "link_damping": a.link_damping,
            "link_mass": mass if robot else None,
            # for a URDF link, the factor on its inertia tensor (the tensor has no one value)
            "link_inertia": inertia,
        }
        for key in UNCERTAIN_KEYS:
            drawn = key not in explicit[i] or (robot and key in ("link_mass", "link_inertia"))
            if unc.get(key, 0.0) > 0.0 and drawn and values[key] is not None:
                out[f"{j.name}.{key}"] = float(values[key])
    return out
