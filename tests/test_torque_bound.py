"""Torque limits against the reference: what exact tracking needs of the drives
(``sim.demand.drive_demand``, checked by driving the plant with it) and reported with a
run's metrics; and the optimal-control bound (``sim.torque_bound``): zero where the reference is
feasible, falling with preview, and the arm law at its no-preview value on the drawn plant
where the wrist needs 45 N m of its 40 (the engineering notes' worst draw)."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest

from seadesign.spec.spec import load_spec

from .conftest import SPECS

#: The bound models the joint alone, the others exactly on their references: it leaves out the
#: error's coupling into the other joints, so the law lands a little on either side of it
#: (measured: 0.2-7 % below on the bundled draw and four drawn ones). 10 % is that with room.
LAW_AT_BOUND_RTOL = 0.1
#: The LP's error where exact tracking is feasible (rad): Clarabel stops at its default
#: tolerances, which left 1e-6 rad there; 1e-5 rad is 0.1 % of the errors the tests compare.
FEASIBLE_ATOL = 1e-5
#: The plant driven open loop by the demand (frictionless, half a sample ahead for the hold):
#: RK4's substeps against the exact inverse; measured 2.5e-7 rad over 2 s of planar3's steps.
DEMAND_TRACKING_ATOL = 1e-6
#: The issue's bound on other draws of the plant (rad).
OTHER_DRAWS_MAX_ERROR = 0.015
WINDOW = (6.9, 7.8)  # the wrist's last reference step in regulation


@pytest.fixture(scope="module")
def worst_draw() -> object:
    """Sample 5 of the campaign with seed 7 (``seadesign sweep specs/planar3.yaml``), its
    controller without preview (the bundled spec has 40 ms: ``test_preview``)."""
    import yaml

    from seadesign.sim.sweep_samples import sample_spec
    from seadesign.spec.spec import validate_spec

    data = yaml.safe_load((SPECS / "planar3.yaml").read_text())
    data["robot"]["urdf"] = str(SPECS / data["robot"]["urdf"])
    data["implementation"].pop("preview")
    return sample_spec(validate_spec(data, str(SPECS / "planar3.yaml")), 7, 5)


def test_the_bound_is_zero_where_the_reference_is_feasible() -> None:
    from seadesign.sim.torque_bound import torque_bound

    spec = load_spec(SPECS / "planar3.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = torque_bound(spec, "regulation", "elbow", (6.3, 7.3), (0.0, math.inf))
    assert b.over_limit is None and b.peak_demand < b.limit
    assert all(e < FEASIBLE_ATOL for e in b.max_error.values()), b


def test_the_arm_law_is_at_the_no_preview_bound_on_the_worst_draw(worst_draw: object) -> None:
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.sim.simulate import simulate
    from seadesign.sim.torque_bound import torque_bound

    spec = worst_draw
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = torque_bound(spec, "regulation", "wrist", WINDOW, (0.0, 0.02, 0.04, math.inf))  # type: ignore[arg-type]
    assert b.over_limit is not None and b.peak_demand > 1.1 * b.limit
    e = [b.max_error[H] for H in (0.0, 0.02, 0.04, math.inf)]
    assert all(x >= y - FEASIBLE_ATOL for x, y in itertools.pairwise(e)), e  # preview only helps
    # No law without preview meets the 15 mrad on this draw, even granted the bound's
    # model error; 40 ms of preview would.
    assert (1.0 - LAW_AT_BOUND_RTOL) * e[0] > OTHER_DRAWS_MAX_ERROR > e[2]
    sc = next(s for s in spec.scenarios if s.name == "regulation")  # type: ignore[attr-defined]
    res = simulate(spec, sc, CollocatedController(spec))  # type: ignore[arg-type]
    win = (res.t >= WINDOW[0]) & (res.t < WINDOW[1])
    law = float(np.abs(res.controlled - res.reference)[win, 2].max())
    assert law == pytest.approx(e[0], rel=LAW_AT_BOUND_RTOL), (law, e)


def test_the_demand_drives_the_plant_exactly_along_the_reference() -> None:
    from dataclasses import replace

    from seadesign.plants import Arm
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.demand import drive_demand
    from seadesign.spec.references import sample

    spec = load_spec(SPECS / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == "regulation")  # smooth steps from rest
    p = build_plant(spec, sc).arms[0].params
    p = replace(p, motor_friction=(), link_friction=(), hysteresis=())  # open loop: no sticking
    T, n = spec.sample_time, p.n_joints
    arm, t = Arm(p, T), np.arange(0.0, 2.0, T)
    w = np.zeros((p.n_payloads, t.size))
    ahead = np.concatenate([sample(r, t + T / 2, 0.0) for r in sc.references], axis=1)
    U = np.asarray(drive_demand(p).map(t.size)(ahead.T, w)).T  # held over each period
    ref = np.concatenate([sample(r, t, 0.0) for r in sc.references], axis=1)[:, 0::5]
    x = arm.rest_state(np.zeros(n), np.zeros(p.n_payloads))
    worst = 0.0
    for k in range(t.size):
        worst = max(worst, float(np.abs(x[2 * n : 3 * n] - ref[k]).max()))
        x = arm.step(x, U[k], np.zeros(p.n_payloads))
    assert worst < DEMAND_TRACKING_ATOL
    assert np.abs(U).max() > 10.0  # the steps do ask for torque


def test_a_run_reports_where_the_reference_is_infeasible() -> None:
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.sim.metrics import demand_notes, metrics
    from seadesign.sim.simulate import simulate

    spec = load_spec(SPECS / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == "regulation")
    res = simulate(spec, sc, CollocatedController(spec))
    m = metrics(res)["joints"]
    # The issue: the wrist's reference needs ~41.4 N m of its 40 N m near t = 7.2 s.
    assert m["wrist"]["reference_peak_torque"] > spec.joints[2].torque_limit
    assert 0.0 < m["wrist"]["reference_over_limit_time"] <= m["wrist"]["saturation_time"]
    for j in ("shoulder", "elbow"):
        assert m[j]["reference_over_limit_time"] == 0.0
        assert 0.0 < m[j]["reference_peak_torque"] <= m[j]["peak_torque"]
    (note,) = demand_notes(res)
    assert "wrist" in note and "40 N m" in note


#: The plant's ODE at the inverted state against the reference's accelerations: round-off of
#: the two symbolic evaluations (measured ~1e-12 rad/s^2 at accelerations of ~10).
DEMAND_RESIDUAL_ATOL = 1e-9


def test_the_demand_inverts_the_plant_with_friction_and_payloads() -> None:
    """At the state the inversion asks for (motor at ``th_r``, links on the jet), the plant's
    own ODE with its friction, damping and a payload gives back the jet's link accelerations
    and the motor's planned ``th_r''`` (the hysteresis, which the demand leaves out, removed)."""
    from dataclasses import replace

    import casadi as ca

    from seadesign.plants.symbolic import build_arm, friction_torque, inverse_dynamics_jets
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.demand import drive_demand

    spec = load_spec(SPECS / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == "regulation")
    p = replace(build_plant(spec, sc).arms[0].params, hysteresis=())
    n = p.n_joints
    rng = np.random.default_rng(5)
    f_ode, jets = build_arm(p).ode, inverse_dynamics_jets(p)
    v = ca.SX.sym("v")
    fm = [ca.Function("fm", [v], [friction_torque(f, v)]) for f in p.motor_friction]
    fl = [ca.Function("fl", [v], [friction_torque(f, v)]) for f in p.link_friction]
    for _ in range(20):
        r = rng.uniform(-1.0, 1.0, 5 * n)
        w = rng.uniform(0.0, 2.5, p.n_payloads)
        u = np.asarray(drive_demand(p)(r, w)).ravel()
        tau, d1, d2 = (np.asarray(x).ravel() for x in jets(r, w)[:3])
        th, dth, ddth = np.zeros(n), np.zeros(n), np.zeros(n)
        for i, a in enumerate(p.actuators):
            q, dq, ddq, d3q = r[5 * i : 5 * i + 4]
            tau_l = tau[i] + a.link_damping * dq + float(fl[i](dq))
            th[i] = q + tau_l / a.stiffness
            dth[i] = dq + (d1[i] + a.link_damping * ddq) / a.stiffness
            ddth[i] = ddq + (d2[i] + a.link_damping * d3q) / a.stiffness
            assert u[i] == pytest.approx(
                a.motor_inertia * ddth[i] + a.motor_damping * dth[i] + float(fm[i](dth[i])) + tau_l
            )
        x = np.concatenate([th, dth, r[0::5], r[1::5], np.zeros(n)])
        xdot = np.asarray(f_ode(x, u, w)).ravel()
        np.testing.assert_allclose(xdot[n : 2 * n], ddth, atol=DEMAND_RESIDUAL_ATOL)
        np.testing.assert_allclose(xdot[3 * n : 4 * n], r[2::5], atol=DEMAND_RESIDUAL_ATOL)


def test_the_bound_refuses_a_force_scenario() -> None:
    from seadesign.sim.torque_bound import torque_bound

    spec = load_spec(SPECS / "planar3.yaml")
    with pytest.raises(ValueError, match="position mode"):
        torque_bound(spec, "force_soft", "wrist", (1.0, 1.5))
