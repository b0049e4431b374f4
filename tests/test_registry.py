"""The controllers' one namespace: every name of ``spec.modes`` has one registry entry whose
builder makes a controller of that name, and laws refuse scenarios they do not apply to."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pytest

from seadesign.sim.registry import REGISTRY, make_controller
from seadesign.spec.modes import (
    ARM_COLLOCATED,
    ARM_CONTACT,
    CONTROLLERS,
    DOB_PD,
    PAPER_LAW,
    PID,
    primary_controller,
)
from seadesign.spec.spec import load_spec

SPECS = Path(__file__).resolve().parents[1] / "specs"


def test_every_name_has_one_entry_in_order() -> None:
    assert tuple(REGISTRY) == CONTROLLERS
    assert len(set(CONTROLLERS)) == len(CONTROLLERS)
    assert all(k.name == n and k.title and k.colour for n, k in REGISTRY.items())


@pytest.mark.parametrize("name", [PAPER_LAW, PID, DOB_PD])
def test_per_joint_builders_make_their_named_controller(name: str) -> None:
    from seadesign.sim.runs import Designs

    spec = load_spec(SPECS / "bench_scenarios.yaml")
    sc = spec.scenarios[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
    assert make_controller(name, d, sc).name == name


def test_arm_laws_by_scenario_and_their_refusals() -> None:
    """planar3: the collocated law in a position scenario, the contact law against a ball;
    each refuses the other's scenario, and an unknown name is refused with the list."""
    from seadesign.sim.runs import Designs

    spec = load_spec(SPECS / "planar3.yaml")
    position = spec.scenarios[0]
    contact = next(s for s in spec.scenarios if primary_controller(spec, s) == ARM_CONTACT)
    assert primary_controller(spec, position) == ARM_COLLOCATED
    designs = Designs(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dp, dc = designs.for_scenario(position), designs.for_scenario(contact)
        assert make_controller(ARM_COLLOCATED, dp, position).name == ARM_COLLOCATED
        assert make_controller(ARM_CONTACT, dc, contact).name == ARM_CONTACT
        with pytest.raises(ValueError, match="contact task"):
            make_controller(ARM_CONTACT, dp, position)
        with pytest.raises(ValueError, match="contact task"):
            make_controller(ARM_CONTACT, dc, dataclasses.replace(contact, ball=None))
        with pytest.raises(ValueError, match="position mode"):
            make_controller(ARM_COLLOCATED, dc, contact)
    with pytest.raises(ValueError, match=r"unknown controller 'proposed'.*paper-per-joint"):
        make_controller("proposed", dp, position)
