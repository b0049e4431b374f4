"""The arm-level law's C on a 7-joint spatial arm (a synthetic URDF written here: joint axes
alternating z/y, offsets along z, 1-4 kg, 0.1-0.4 m, an SEA per joint behind a 100:1 gear):
the reference dynamics by recursive Newton-Euler equal adam's ``M q'' + h`` to round-off,
codegen, strict compile, and the float64 C bit for bit against the CasADi law the simulation
steps; on the emulated Cortex-M4F, the float32 C bit for bit against the host's."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from seadesign.spec.spec import validate_spec

N = 7
#: The recursive Newton-Euler reference dynamics against adam's composite-rigid-body form,
#: relative to the largest torque: both are exact, they differ by float64 round-off only
#: (measured <= 5e-15 on this arm).
RNEA_RTOL = 1e-12


def spatial_urdf(n: int) -> str:
    """A serial arm of ``n`` revolute joints, axes alternating z and y, each link's next joint
    0.02 m off its axis and 0.1-0.4 m along z, centres of mass half way (1-4 kg)."""
    lengths = np.linspace(0.4, 0.1, n)
    masses = np.linspace(4.0, 1.0, n)
    out = ['<?xml version="1.0"?>', '<robot name="spatial">', '  <link name="base"/>']
    parent, origin = "base", "0 0 0.1"
    for i, (length, m) in enumerate(zip(lengths, masses, strict=True)):
        side = m * length**2 / 12.0
        out += [
            f'  <joint name="j{i}" type="revolute"><parent link="{parent}"/>',
            f'    <child link="l{i}"/><origin xyz="{origin}" rpy="0 0 0"/>',
            f'    <axis xyz="{"0 0 1" if i % 2 == 0 else "0 1 0"}"/>',
            '    <limit lower="-3.14" upper="3.14" effort="200" velocity="10"/></joint>',
            f'  <link name="l{i}"><inertial><origin xyz="0.02 0 {length / 2}" rpy="0 0 0"/>',
            f'    <mass value="{m}"/><inertia ixx="{side}" ixy="0" ixz="0" iyy="{side}" iyz="0"',
            f'      izz="{0.002 * m}"/></inertial></link>',
        ]
        parent, origin = f"l{i}", f"0.02 0 {length}"
    out += [
        f'  <joint name="tool_joint" type="fixed"><parent link="{parent}"/>',
        f'    <child link="tool"/><origin xyz="{origin}" rpy="0 0 0"/></joint>',
        '  <link name="tool"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def spatial_spec(tmp_path: Path, n: int = N) -> Any:
    """The arm with an SEA per joint (3000-500 N m/rad; rotor inertia reflected through a
    100:1 gear, 1.5-0.2 kg m^2), planar3's collocated gains and one short position scenario."""
    urdf = tmp_path / "spatial.urdf"
    urdf.write_text(spatial_urdf(n))
    k, J = np.linspace(3000.0, 500.0, n), np.linspace(1.5, 0.2, n)
    joints = [
        {
            "name": f"j{i}",
            "mode": "position",
            "nominal": {
                "motor_inertia": float(J[i]),
                "motor_damping": float(8.0 * J[i]),
                "stiffness": float(k[i]),
                "link_inertia": 0.1,
                "link_damping": 0.02,
            },
            "observer": {"bandwidth": 120.0},
            "design": {"decay_rate": 15.0, "min_damping": 0.7, "max_natural_frequency": 100.0},
            "disturbance_bounds": {"matched": 1000.0, "mismatched": 2000.0},
            "torque_limit": float(200.0 - 25.0 * i),
        }
        for i in range(n)
    ]
    data = {
        "seadesign": 1,
        "name": "spatial",
        "sample_time": 0.0005,
        "joints": joints,
        "robot": {
            "urdf": str(urdf),
            "base_link": "base",
            "tip_link": "tool",
            "gravity": 9.81,
            "tip_radius": 0.01,
            "control": {
                "mode": "collocated",  # every gain given: the C is tested, not the design
                "motor_stiffness": 3.0,
                "integral_rate": 1.0,
                "payload_gain": 3.0,
                "damping": 0.69,
                "lag_stiffness": 1.3,
                "lag_frequency": 2.05,
                "rayleigh_alpha": 24.5,
                "rayleigh_beta": 6.6e-4,
            },
        },
        "scenarios": [
            {
                "name": "step",
                "duration": 0.3,
                "settle": 0.1,
                "mode": "position",
                "references": [
                    {
                        "type": "step",
                        "steps": [{"time": 0.05, "value": 0.2 * (-1) ** i}],
                        "transition": 0.2,
                    }
                    for i in range(n)
                ],
            }
        ],
    }
    return validate_spec(data, str(tmp_path / "spatial.yaml"))


def test_reference_dynamics_by_rnea_equal_adams_mass_matrix_form(tmp_path: Path) -> None:
    """``jets.reference_dynamics`` (RNEA) against ``symbolic.inverse_dynamics_jets`` (adam's
    ``M(q) q'' + h``): the torque, its two derivatives, gravity and its payload sensitivity."""
    from seadesign.design.arm.jets import reference_dynamics
    from seadesign.plants.nominal import nominal_arm
    from seadesign.plants.symbolic import inverse_dynamics_jets

    p = nominal_arm(spatial_spec(tmp_path))
    rnea, crba = reference_dynamics(p), inverse_dynamics_jets(p)
    assert rnea.n_instructions() < crba.n_instructions() / 3
    rng = np.random.default_rng(3)
    for _ in range(5):
        r, w = rng.uniform(-1.5, 1.5, 5 * N), rng.uniform(0.0, 3.0, 1)
        for fast, full in zip(rnea(r, w), crba(r, w), strict=True):
            a, b = np.asarray(fast).ravel(), np.asarray(full).ravel()
            assert np.max(np.abs(a - b)) <= RNEA_RTOL * max(1.0, np.max(np.abs(b)))


def _inputs(spec: Any, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Measurements and references along a smooth motion (springs deflected 0.01 rad)."""
    n, t = len(spec.joints), np.arange(steps) * spec.sample_time
    Y, R = np.zeros((steps, 4 * n)), np.zeros((steps, 5 * n))
    for i in range(n):
        for d in range(5):  # 0.3 sin(2 t + i) and its four derivatives
            R[:, 5 * i + d] = 0.3 * 2.0**d * np.sin(2.0 * t + i + d * np.pi / 2)
        Y[:, 4 * i : 4 * i + 4] = np.stack(
            [R[:, 5 * i] + 0.01, R[:, 5 * i + 1], R[:, 5 * i], R[:, 5 * i + 1]], axis=1
        )
    return Y, R


def test_spatial_arm_c_compiles_and_equals_the_law_bit_for_bit(tmp_path: Path) -> None:
    """Codegen and strict compile (SIL builds with the strict flags) in both precisions; the
    float64 C equals the CasADi law the simulation steps bit for bit, a NaN held and flagged."""
    from seadesign.design.arm.collocated_controller import CollocatedController
    from seadesign.design.controller import FLAG_NONFINITE
    from seadesign.embedded.sil import CompiledArmController

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    spec = spatial_spec(tmp_path)
    Y, R = _inputs(spec, 400)
    Y[200, 5] = np.nan
    out = []
    for ctrl in (CompiledArmController("spatial", spec, "float64"), CollocatedController(spec)):
        ctrl.reset(Y[0])
        out.append(np.array([ctrl.step(Y[k], R[k]) for k in range(Y.shape[0])]))
        if isinstance(ctrl, CompiledArmController):
            assert not ctrl.returned & FLAG_NONFINITE  # the last step (it may saturate)
    assert np.isfinite(out[0]).all()
    assert np.array_equal(out[0], out[1])
    assert np.array_equal(out[0][200], out[0][199])  # held over the NaN
    c32 = CompiledArmController("spatial", spec, "float32")
    c32.reset(Y[0])
    flags = []
    for k in range(190, 210):
        c32.step(Y[k], R[k])
        flags.append(c32.returned)
    assert flags[10] & FLAG_NONFINITE and not any(f & FLAG_NONFINITE for f in flags[11:])


@pytest.mark.slow
def test_spatial_arm_c_on_the_cortex_m4f(tmp_path: Path) -> None:
    """The float32 C on the emulated Cortex-M4F equals the host's float32 build bit for bit;
    its cost per step is counted (instructions, flash and stack reported by verify's PIL)."""
    from seadesign.embedded.codegen.arm import render_arm
    from seadesign.embedded.pil.run import available, run_pil
    from seadesign.embedded.sil import CompiledArmController

    if not available():
        pytest.skip("no Cortex-M toolchain")
    spec = spatial_spec(tmp_path)
    Y, R = _inputs(spec, 50)
    h, c = render_arm("spatial", spec, "float32", "a", "b")
    pil = run_pil("spatial_arm", h, c, Y, R, tmp_path / "pil")
    host = CompiledArmController("spatial", spec, "float32", source=c)
    host.reset(Y[0])
    u = np.array([host.step(Y[k], R[k]) for k in range(Y.shape[0])]).astype(np.float32)
    assert np.array_equal(pil.u.view(np.uint32), u.view(np.uint32))
    assert pil.instructions_per_step is not None and pil.stack_bytes > 0
