"""Every controller the simulator runs, by name: how to build one for a design, and how the
reports title and colour it.

The names are ``spec.modes``'s (one definition, shared with the controller classes and the
checks); this registry is the only place that maps a name to a class, so simulate, sweep,
verify and the reports reach every controller through ``make_controller`` and ``REGISTRY``:

=================== ===================================================================
``arm-collocated``  the arm-level position law (``design.arm.collocated_controller``)
``arm-contact``     the arm-level contact-force law of a contact task (``design.arm.force``)
``paper-per-joint`` the paper's law, one joint at a time (Eqs. 15-16, DOb of Eqs. 9-12)
``pid``             a PID per joint on the link angle or spring torque (``sim.baselines``)
``dob-pd``          a conventional first-order DOb with PD per joint (``sim.baselines``)
=================== ===================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from seadesign.design.pipeline import Design
from seadesign.results import Controller
from seadesign.spec.modes import (
    ARM_COLLOCATED,
    ARM_CONTACT,
    CONTROLLERS,
    DOB_PD,
    PAPER_LAW,
    PID,
    contact_task,
    scenario_modes,
)
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Mode

Builder = Callable[[Design, Scenario | None], Controller]


@dataclass(frozen=True)
class ControllerKind:
    """One controller: its ``name`` (metrics keys, traces), a ``title`` for a reader, the
    ``colour`` of its lines in the reports' figures, and ``build`` (a fresh controller for a
    design; the scenario, where the law needs it)."""

    name: str
    title: str
    colour: str
    build: Builder


def _arm_collocated(d: Design, sc: Scenario | None) -> Controller:
    from seadesign.design.arm.collocated_controller import CollocatedController

    modes = scenario_modes(d.spec, sc) if sc is not None else tuple(j.mode for j in d.spec.joints)
    if set(modes) != {Mode.POSITION}:
        raise ValueError(
            f"{ARM_COLLOCATED} controls position: every joint must be in position mode"
        )
    return CollocatedController(d.spec)


def _arm_contact(d: Design, sc: Scenario | None) -> Controller:
    from seadesign.design.arm.force import ArmForceController

    if sc is None or sc.ball is None or not contact_task(d.spec, sc):
        raise ValueError(f"{ARM_CONTACT} needs a contact task: a force scenario against a ball")
    return ArmForceController(d.spec, d, (sc.ball.x, sc.ball.y))


def _paper_per_joint(d: Design, sc: Scenario | None) -> Controller:
    from seadesign.design.controller import ProposedController
    from seadesign.design.pipeline import discretise

    T = d.spec.sample_time
    return ProposedController([discretise(jd, T, jd.spec.torque_limit) for jd in d.joints])


def _pid(d: Design, sc: Scenario | None) -> Controller:
    from seadesign.sim.baselines.controllers import PidController

    return PidController(list(d.joints), d.spec.sample_time)


def _dob_pd(d: Design, sc: Scenario | None) -> Controller:
    from seadesign.sim.baselines.controllers import DobPdController

    return DobPdController(list(d.joints), d.spec.sample_time)


#: Every controller by name, in ``spec.modes.CONTROLLERS``'s order.
REGISTRY: dict[str, ControllerKind] = {
    k.name: k
    for k in (
        ControllerKind(ARM_COLLOCATED, "arm-level collocated law", "tab:purple", _arm_collocated),
        ControllerKind(ARM_CONTACT, "arm-level contact-force law", "tab:purple", _arm_contact),
        ControllerKind(PAPER_LAW, "the paper's law per joint", "tab:red", _paper_per_joint),
        ControllerKind(PID, "PID per joint", "tab:blue", _pid),
        ControllerKind(DOB_PD, "conventional DOb with PD per joint", "tab:green", _dob_pd),
    )
}
assert tuple(REGISTRY) == CONTROLLERS, "the registry lists every name of spec.modes, in order"


def make_controller(name: str, d: Design, sc: Scenario | None = None) -> Controller:
    """A fresh controller of the given kind for a design (all joints); the contact law needs
    the scenario (its ball). Raises ``ValueError`` for an unknown name or a law that does not
    apply to the scenario."""
    if name not in REGISTRY:
        raise ValueError(f"unknown controller {name!r} (expected one of {', '.join(CONTROLLERS)})")
    return REGISTRY[name].build(d, sc)
