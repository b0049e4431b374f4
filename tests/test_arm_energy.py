"""The energy certificate of the collocated law (``design/arm/energy.py``): its numbers against an
independent evaluation of gravity's stiffness, its grid bound against postures off the grid,
and its verdict against the sampled loop (a potential that is not convex is a saddle: the
loop has an unstable real mode there)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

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
    assert cert.vertices == 2**5  # three link masses, two payloads
    assert 0.0 < cert.grid_bound < cert.margin < min(cert.series_stiffness)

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
    assert lowest >= cert.margin - cert.grid_bound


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
