"""What a scenario asks of the joints: each joint's mode in it, whether it is a contact task, the
spec with those modes, and which controller runs and is checked on it.

``scenario_modes`` is the mode a scenario gives each joint (its own ``mode``, else the joint's);
``contact_task`` is a force scenario against a ball at every joint; ``spec_for_modes`` the spec
with the modes replaced; ``primary_controller`` the controller a scenario is run with.
"""

from __future__ import annotations

from dataclasses import replace

from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Mode, Spec

#: The controllers' names: the keys of metrics files, reports and traces, and the ``name`` of
#: each controller class. One definition, so that a report's word for a law is the law's own
#: (``sim.registry.REGISTRY`` binds each name to its builder, title and colour).
#: The paper's law, one joint at a time (Eqs. 15-16 with the DOb of Eqs. 9-12).
PAPER_LAW = "paper-per-joint"
#: The arm-level laws: the collocated position law, and the contact-force law of a contact task.
ARM_COLLOCATED = "arm-collocated"
ARM_CONTACT = "arm-contact"
#: The baselines: a PID on the link angle (or spring torque), and a conventional DOb with PD.
PID = "pid"
DOB_PD = "dob-pd"
#: The arm-level laws, and every controller in the order a run with baselines runs them.
ARM_LAWS = (ARM_COLLOCATED, ARM_CONTACT)
CONTROLLERS = (*ARM_LAWS, PAPER_LAW, PID, DOB_PD)


def scenario_modes(spec: Spec, sc: Scenario) -> tuple[Mode, ...]:
    return tuple(Mode(sc.mode) if sc.mode else j.mode for j in spec.joints)


def contact_task(spec: Spec, sc: Scenario) -> bool:
    """A force scenario against a ball: every joint controls its spring torque and the tip
    presses on a surface (the arm-level mode's contact-force law, pressed-contact postures)."""
    return sc.ball is not None and all(m is Mode.FORCE for m in scenario_modes(spec, sc))


def spec_for_modes(spec: Spec, modes: tuple[Mode, ...]) -> Spec:
    """The spec with each joint's mode replaced (a scenario may control force or position)."""
    from seadesign.spec.spec import validate_spec

    if all(j.mode is m for j, m in zip(spec.joints, modes, strict=True)):
        return spec
    data = spec.data
    for j, m in zip(data["joints"], modes, strict=True):
        j["mode"] = m.value
    return replace(
        validate_spec(data, spec.source, spec.urdf.text if spec.urdf else None), source=spec.source
    )


def primary_controller(spec: Spec, sc: Scenario) -> str:
    """The controller a scenario is run and checked with: for a spec whose ``robot.control``
    is ``collocated``, an arm-level law (``arm-collocated`` in a position scenario,
    ``arm-contact`` in a force scenario against a ball); else the paper's law per joint."""
    from seadesign.spec.arm_control import ArmControl

    if not ArmControl.of(spec.data).collocated:
        return PAPER_LAW
    if contact_task(spec, sc):
        return ARM_CONTACT
    return ARM_COLLOCATED if set(scenario_modes(spec, sc)) == {Mode.POSITION} else PAPER_LAW
