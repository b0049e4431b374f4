"""The energy certificate of the collocated law (``design/arm/energy.py``): its numbers against an
independent evaluation of gravity's stiffness, its grid bound against postures off the grid,
and its verdict against the sampled loop (a potential that is not convex is a saddle: the
loop has an unstable real mode there)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from seadesign.spec.spec import load_spec, validate_spec

from .conftest import SPECS, spec_data


def _spec(**control: Any) -> Any:
    data = spec_data("planar3")
    data["robot"]["control"].update(control)
    return validate_spec(data)


def _gains(spec: Any) -> Any:
    from seadesign.design.arm.law import CollocatedGains
    from seadesign.spec.arm_control import ArmControl

    return CollocatedGains.of(spec, ArmControl.of(spec.data))


def _arm_at(spec: Any, masses: tuple[float, ...]) -> Any:
    """The nominal arm with the links' masses of a certificate vertex and the scenario's
    payload slots (masses then given per posture)."""
    from seadesign.plants import Arm, PayloadSlot
    from seadesign.plants.nominal import nominal_arm

    base = nominal_arm(spec)
    slots = tuple(PayloadSlot(p.link, p.position) for p in spec.scenarios[0].payloads)
    n = base.n_joints
    if base.urdf is not None:  # the URDF's bodies scaled to the vertex's masses
        nominal = [b.mass for b in base.urdf.bodies]
        scale = tuple(m / m0 for m, m0 in zip(masses[:n], nominal, strict=True))
        urdf = dataclasses.replace(base.urdf, mass_scale=scale)
        return Arm(dataclasses.replace(base, urdf=urdf, payload_slots=slots), spec.sample_time)
    links = tuple(
        dataclasses.replace(lk, mass=m) for lk, m in zip(base.links, masses[:n], strict=True)
    )
    return Arm(dataclasses.replace(base, links=links, payload_slots=slots), spec.sample_time)


def test_planar3_is_certified_at_every_posture_and_the_bound_holds_off_the_grid() -> None:
    """Bundled planar3: the springs and the motor PD in series (K_s = k Kp / (k + Kp) with the
    softest spring of the -5 % tolerance) dominate gravity everywhere. Off the grid, at random
    postures and mass vertices, gravity's stiffness from the arm itself (real link masses, not
    unit point masses) never takes lambda_min(K_s + G) below the certified margin less the
    grid's bound."""
    from seadesign.design.arm.energy import spec_energy_certificate

    spec = load_spec(SPECS / "planar3.yaml")
    g = _gains(spec)
    Kp = np.minimum(g.Kp, g.Kp_fast)  # the lag's fast stiffness
    cert = spec_energy_certificate(spec, Kp)
    assert cert.holds and cert.everywhere
    k = np.array([j.nominal.stiffness for j in spec.joints]) * 0.95  # the softest spring
    np.testing.assert_allclose(cert.series_stiffness, k * Kp / (k + Kp), rtol=1e-12)
    assert cert.method == "global bound" and cert.scaled_gravity_bound < 1.0
    assert len(cert.worst_masses) == 5  # three link masses, two payloads
    assert 0.0 < cert.lower_bound <= cert.margin < min(cert.series_stiffness)
    assert 0.0 <= cert.grid_bound == cert.margin - cert.lower_bound

    rng = np.random.default_rng(5)
    from seadesign.plants.nominal import nominal_arm

    base = nominal_arm(spec)
    masses = (
        [b.mass for b in base.urdf.bodies]
        if base.urdf is not None
        else [lk.mass for lk in base.links]
    )
    declared = np.array([p.mass for p in spec.scenarios[0].payloads])
    Ks = np.diag(cert.series_stiffness)
    lowest = np.inf
    for _ in range(20):
        vertex = [m * (1 + 0.1 * rng.choice([-1, 1])) for m in masses]
        arm = _arm_at(spec, tuple(vertex))
        w = declared * rng.integers(0, 2, size=declared.size)
        for q in rng.uniform(-np.pi, np.pi, size=(10, 3)):
            lowest = min(lowest, np.linalg.eigvalsh(Ks + arm.gravity_stiffness(q, w))[0])
    assert lowest >= cert.lower_bound


def test_a_rejected_potential_is_a_saddle_of_the_sampled_loop() -> None:
    """A motor PD too soft for gravity (K_s ~ 4-12 N m/rad against gravity's -68): the
    certificate fails over every posture and over the scenarios' box, and names a posture and
    masses where K_s + G has a negative eigenvalue. There the sampled loop of the PD alone
    (no integral, payload estimate, DOb, lag or injected damping, which the certificate does
    not cover) has an
    unstable real mode, while the bundled PD's loop at the same posture is stable."""
    from seadesign.design.arm.energy import spec_energy_certificate
    from seadesign.design.arm.postures import Posture
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_check
    from seadesign.sim.runs import Designs

    pd_only = dict(
        integral_rate=0.0,
        payload_gain=0.0,
        disturbance_observer=False,
        lag_frequency=0.0,
        rayleigh_alpha=0.0,
        rayleigh_beta=0.0,
    )
    soft = _spec(motor_stiffness=0.002, **pd_only)
    g = _gains(soft)
    cert = spec_energy_certificate(soft, np.minimum(g.Kp, g.Kp_fast))
    assert not cert.holds and not cert.everywhere and cert.margin < 0.0
    arm = _arm_at(soft, cert.worst_masses)
    w = np.array(cert.worst_masses[3:])
    G = arm.gravity_stiffness(np.array(cert.worst_posture), w)
    assert np.linalg.eigvalsh(np.diag(cert.series_stiffness) + G)[0] < 0.0

    p = Posture(0.0, np.array(cert.worst_posture), w)
    for spec, stable in ((soft, False), (_spec(**pd_only), True)):
        sc = spec.scenarios[0]
        d = Designs(spec).for_scenario(sc)
        chk = sampled_check(
            spec, linear_controller(spec, d, "arm-collocated", sc)(arm, p), arm, p, 0.0
        )
        assert chk.stable is stable
        if not stable:
            z = chk.worst
            assert z.real > 0.0 and abs(z.imag) < 1e-9  # a real mode: the saddle


# --------------------------------------------------------------------------------------------
# Synthetic chains: the bounds against the arm's own gravity stiffness, and the cost in n
# --------------------------------------------------------------------------------------------


def spatial_urdf(n: int, rng: Any) -> str:
    """A URDF chain of ``n`` revolute joints about alternating z and y axes (the first
    vertical), each link 0.1-0.4 m long with a sideways offset, 1-4 kg, its centre of mass off
    the line from joint to joint; the tool at the last link's end."""
    parts = ['<?xml version="1.0"?>', '<robot name="chain">', '<link name="l0"/>']
    seg = (0.0, 0.0, 0.1)
    for j in range(n):
        axis = "0 0 1" if j % 2 == 0 else "0 1 0"
        nxt = (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.1, 0.4))
        com = " ".join(f"{0.5 * c + 0.01:.4f}" for c in nxt)
        parts += [
            f'<joint name="j{j}" type="revolute"><parent link="l{j}"/><child link="l{j + 1}"/>',
            f'<origin xyz="{" ".join(f"{c:.4f}" for c in seg)}" rpy="0 0 0"/>',
            f'<axis xyz="{axis}"/><limit lower="-3.2" upper="3.2" effort="100" velocity="5"/>',
            f'</joint><link name="l{j + 1}"><inertial><origin xyz="{com}" rpy="0 0 0"/>',
            f'<mass value="{rng.uniform(1.0, 4.0):.3f}"/>',
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>',
            "</inertial></link>",
        ]
        seg = nxt
    parts += [
        f'<joint name="tool_mount" type="fixed"><parent link="l{n}"/><child link="tool"/>',
        f'<origin xyz="{" ".join(f"{c:.4f}" for c in seg)}" rpy="0 0 0"/></joint>',
        '<link name="tool"/></robot>',
    ]
    return "\n".join(parts)


def synthetic_arm(n: int, rng: Any, spatial: bool, tmp: Any = None) -> Any:
    """A random n-joint arm with SEAs of 300-3000 N m/rad: a planar chain (``robot.links``) or
    ``spatial_urdf``'s chain."""
    from seadesign.plants import Actuator, ArmParameters, Link
    from seadesign.spec.urdf import load_urdf_robot

    acts = tuple(Actuator(0.01, 0.1, float(rng.uniform(300, 3000)), 0.1) for _ in range(n))
    if not spatial:
        links = []
        for _ in range(n):
            length = float(rng.uniform(0.1, 0.4))
            links.append(Link(length, float(rng.uniform(1, 4)), 0.5 * length, 0.01))
        return ArmParameters(tuple(links), acts)
    robot = {"urdf": "chain.urdf", "base_link": "l0", "tip_link": "tool", "gravity": 9.81}
    problems: list[Any] = []
    urdf = load_urdf_robot(robot, [f"j{j}" for j in range(n)], "", problems, spatial_urdf(n, rng))
    assert urdf is not None, problems
    return ArmParameters((), acts, urdf=urdf)


def _arm_with(params: Any, masses: Any, slots: Any) -> Any:
    """``(q, w) -> G`` of the arm itself (the model's Hessian of its own potential, not the
    certificate's point masses) with its bodies scaled to ``masses`` and payloads in
    ``slots``."""
    from seadesign.plants.symbolic import gravity_stiffness

    n = params.n_joints
    if params.urdf is not None:
        scale = tuple(m / b.mass for m, b in zip(masses[:n], params.urdf.bodies, strict=True))
        arm = dataclasses.replace(params, urdf=dataclasses.replace(params.urdf, mass_scale=scale))
    else:
        links = tuple(
            dataclasses.replace(lk, mass=m) for lk, m in zip(params.links, masses[:n], strict=True)
        )
        arm = dataclasses.replace(params, links=links)
    return gravity_stiffness(dataclasses.replace(arm, payload_slots=slots))


@pytest.mark.parametrize("spatial", [False, True])
def test_the_bounds_hold_on_random_chains(spatial: bool) -> None:
    """Random planar and spatial chains of 2-7 joints (payload 0-2 kg at the tip): at random
    postures and masses in the ranges, |G| never exceeds the majorant A elementwise and
    lambda_min(K_s + G) of the arm itself is never below the certificate's lower bound; the
    global bound's prediction ``(1 - rho(D A D)) min K_s`` holds whether or not it certifies."""
    from seadesign.design.arm import gravity_bounds as gb
    from seadesign.design.arm.energy import energy_certificate, point_masses, series_stiffness
    from seadesign.plants import PayloadSlot
    from seadesign.plants.symbolic import first_axis_tilt

    rng = np.random.default_rng(19 + spatial)
    # (adam-robotics fails to build a 2-joint chain's Jacobians: the spatial chains start at 3)
    for n in (3, 5, 7) if spatial else (2, 3, 5, 7):
        params = synthetic_arm(n, rng, spatial)
        tip = PayloadSlot(n - 1, params.link_lengths[-1])
        Kp = rng.uniform(0.01, 0.3, n) * np.array([a.stiffness for a in params.actuators])
        cert = energy_certificate(params, Kp, 0.05, 0.1, [(tip, 2.0)], None, budget=2000)
        _, lo, hi, reach = point_masses(params, 0.1, [(tip, 2.0)])
        A, _ = gb.majorants(reach, hi, params.gravity, first_axis_tilt(params))
        k = np.array([a.stiffness for a in params.actuators]) * 0.95
        Ks = series_stiffness(k, Kp)
        prediction = (1 - gb.spectral_radius(A / np.sqrt(np.outer(Ks, Ks)))) * Ks.min()
        for _ in range(3):  # mass draws (an arm each), 10 postures each
            m = rng.uniform(lo, hi)
            G_of = _arm_with(params, m, (tip,))
            for q in rng.uniform(-np.pi, np.pi, (10, n)):
                G = np.array(G_of(q, m[n:]))
                assert np.all(np.abs(G) <= A + 1e-9 * A.max())
                lam = np.linalg.eigvalsh(np.diag(Ks) + G)[0]
                assert lam >= cert.lower_bound - 1e-9 * Ks.max()
                assert lam >= min(prediction, Ks.min() - gb.spectral_radius(A)) - 1e-9 * Ks.max()


def _two_links(k: float) -> Any:
    from seadesign.plants import Actuator, ArmParameters, Link

    links = (Link(0.4, 3.0, 0.2, 0.04), Link(0.3, 2.0, 0.15, 0.015))
    return ArmParameters(links, tuple(Actuator(0.01, 0.1, k, 0.1) for _ in links))


def test_branch_and_bound_certifies_a_box_the_global_bound_cannot() -> None:
    """Weak springs on two links: gravity wins at the stretched posture (a true counterexample
    over every posture, K_s + G of the arm itself indefinite there), but around the hanging
    posture the branch and bound certifies the scenarios' box; random postures and masses
    inside it never go below its lower bound. With a budget of one cell it cannot decide a
    wider box: not certified, and said so."""
    from seadesign.design.arm.energy import WORKSPACE_MARGIN, energy_certificate
    from seadesign.plants.symbolic import gravity_stiffness

    params = _two_links(20.0)
    Kp = np.array([20.0, 20.0])
    box = [(-np.pi / 2 - 0.3, -np.pi / 2 + 0.3), (-0.3, 0.3)]
    cert = energy_certificate(params, Kp, 0.0, 0.1, [], box)
    assert cert.holds and cert.method == "branch and bound" and not cert.everywhere
    assert 0.0 < cert.lower_bound <= cert.margin and cert.open_cells == 0
    full = energy_certificate(params, Kp, 0.0, 0.1, [], None)
    assert not full.holds and full.everywhere and full.margin < 0.0
    assert "counterexample" in full.reason
    Ks = np.diag(cert.series_stiffness)
    G_at = gravity_stiffness(dataclasses.replace(params, links=_scaled(params, full.worst_masses)))
    G = np.array(G_at(np.array(full.worst_posture), np.zeros(0)))
    assert np.linalg.eigvalsh(Ks + G)[0] < 0.0
    rng = np.random.default_rng(3)
    for _ in range(3):
        m = rng.uniform(0.9, 1.1, 2) * np.array([3.0, 2.0])
        G_of = gravity_stiffness(dataclasses.replace(params, links=_scaled(params, m)))
        for q in rng.uniform(*np.array(box).T + np.array([[-1], [1]]) * WORKSPACE_MARGIN, (20, 2)):
            assert np.linalg.eigvalsh(Ks + np.array(G_of(q, np.zeros(0))))[0] >= cert.lower_bound
    wide = [(-np.pi / 2 - 1.2, -np.pi / 2 + 1.2), (-1.0, 1.0)]
    undecided = energy_certificate(params, Kp, 0.0, 0.1, [], wide, budget=1)
    assert not undecided.holds and undecided.margin > 0.0 and undecided.open_cells > 0
    assert "undecided" in undecided.reason and "NOT CERTIFIED" in undecided.summary()


def _scaled(params: Any, masses: Any) -> Any:
    return tuple(
        dataclasses.replace(lk, mass=float(m)) for lk, m in zip(params.links, masses, strict=True)
    )


def test_the_cost_is_polynomial_in_the_joints() -> None:
    """Chains of 1-7 joints: the global bound's certificate solves 2 + 5 probes-and-descent
    eigenproblems, the probes growing linearly in n (the descent's finite differences), never
    2^n or a grid's 9^n; the branch and bound stops at its budget of cells per box."""
    from seadesign.design.arm import gravity_bounds as gb
    from seadesign.design.arm.energy import ENERGY_DESCENTS, ENERGY_PROBES, energy_certificate

    rng = np.random.default_rng(7)
    for n in range(1, 8):
        params = synthetic_arm(n, rng, spatial=False)
        k = np.array([a.stiffness for a in params.actuators])
        cert = energy_certificate(params, k, 0.0, 0.1, [], None)
        probes = ENERGY_PROBES + ENERGY_DESCENTS * (1 + gb.DESCENT_STEPS * (n + 1))
        assert cert.holds and cert.method == "global bound"
        assert cert.cells == probes and cert.eigenproblems == 2 + 5 * probes
        weak = energy_certificate(params, 0.001 * k, 0.0, 0.1, [], [(0.0, 0.1)] * n, budget=50)
        assert weak.method == "branch and bound" and weak.cells <= 50
        assert weak.eigenproblems <= 2 + n + 5 * 50
