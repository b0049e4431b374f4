"""The spec's arm as plant parameters: its links (a planar chain or the URDF, masses and inertias
scaled per joint) and the controller's nominal model of it (nominal actuators, no friction, one
payload slot at the tip)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.plants.parameters import Actuator, ArmParameters, Link, PayloadSlot
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]


def robot_links(
    spec: Spec, mass_scale: Array | None = None, inertia_scale: Array | None = None
) -> dict[str, Any]:
    """The spec's arm as ``ArmParameters`` fields: ``links`` (planar chain) or ``urdf``, each
    link's mass and inertia scaled per joint (default: as the spec says)."""
    robot = spec.data["robot"]
    n = len(spec.joints)
    ms = np.ones(n) if mass_scale is None else np.asarray(mass_scale, dtype=np.float64)
    js = np.ones(n) if inertia_scale is None else np.asarray(inertia_scale, dtype=np.float64)
    if spec.urdf is not None:
        from dataclasses import replace

        urdf = spec.urdf
        if mass_scale is not None or inertia_scale is not None:
            urdf = replace(
                urdf,
                mass_scale=tuple(float(x) for x in ms),
                inertia_scale=tuple(float(x) for x in js),
            )
        return {"links": (), "urdf": urdf}
    links = tuple(
        Link(lk["length"], lk["mass"] * float(ms[i]), lk["com"], lk["inertia"] * float(js[i]))
        if mass_scale is not None or inertia_scale is not None
        else Link(lk["length"], lk["mass"], lk["com"], lk["inertia"])
        for i, lk in enumerate(robot["links"])
    )
    return {"links": links}


def nominal_arm(spec: Spec) -> ArmParameters:
    """The controller's model of the arm: the spec's links with the nominal actuators, no
    friction, one payload slot at the tip (the lumped payload estimate)."""
    robot = spec.data["robot"]
    body = robot_links(spec)
    acts = tuple(
        Actuator(
            j.nominal.motor_inertia,
            j.nominal.motor_damping,
            j.nominal.stiffness,
            j.nominal.link_damping,
        )
        for j in spec.joints
    )
    arm = ArmParameters(
        actuators=acts, gravity=robot["gravity"], tip_radius=robot["tip_radius"], **body
    )
    n = arm.n_joints
    return replace(arm, payload_slots=(PayloadSlot(n - 1, arm.link_lengths[-1]),))
