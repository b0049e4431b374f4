"""The arm-level law's cost in operations (what the exported C's instruction count follows, about
two Cortex-M4F instructions per CasADi SX operation) and the pieces that cut it: the joint
transforms' rotation-times-origin form, the composite-rigid-body mass matrix on them, the
observers' spring form."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest

from seadesign.spec.spec import load_spec

from .conftest import SPECS
from .test_arm_c_spatial import spatial_spec

#: The composite-rigid-body M(q) against adam's, relative to its largest entry: both exact,
#: they differ by float64 round-off (measured <= 6e-16 on the spatial arm and UR5).
MASS_MATRIX_RTOL = 1e-12

#: Operations of the exported step (after common-subexpression elimination, as GCC sees them),
#: measured when they were cut (planar3 1,318 -> 1,015, the 7-joint spatial arm 9,730 -> 6,473)
#: with ~3 % headroom: a change that costs more must say so here. planar3's preview (40 ms:
#: the delay line's split inverse dynamics, the demand's prediction, the bang, the motor
#: identification) costs 794 more: 1,809.
STEP_OPERATIONS = {"planar3": 1_865, "spatial": 6_650}

_NOT_OPERATIONS = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST)


def operations(f: ca.Function) -> int:
    """The operations of an SX Function: its instructions less inputs, outputs and constants."""
    ids = (f.instruction_id(k) for k in range(f.n_instructions()))
    return sum(op not in _NOT_OPERATIONS for op in ids)


def _step_operations(spec: Any) -> int:
    """``operations`` of the step the C exports (``codegen.arm.exported_law``)."""
    from seadesign.design.arm.gains import collocated_gains
    from seadesign.design.arm.law import collocated_law
    from seadesign.embedded.codegen.arm import exported_law

    law = collocated_law(spec, collocated_gains(spec))
    return operations(exported_law(law, len(spec.joints))[0])


def test_the_step_stays_within_its_operation_budget(tmp_path: Path) -> None:
    """planar3's and the spatial arm's step cost no more operations than when they were cut."""
    for name, spec in (
        ("planar3", load_spec(SPECS / "planar3.yaml")),
        ("spatial", spatial_spec(tmp_path)),
    ):
        assert _step_operations(spec) <= STEP_OPERATIONS[name], name


@pytest.mark.parametrize("arm", ["spatial", "ur5"])
def test_composite_rigid_body_mass_matrix_equals_adams(tmp_path: Path, arm: str) -> None:
    """``jets.urdf_mass_matrix`` (on the rotation-times-origin transforms) against adam's
    ``M(q)`` (``plants.symbolic.build_arm``) at random postures and payloads, with fewer
    operations."""
    from seadesign.design.arm.jets import urdf_mass_matrix
    from seadesign.plants.nominal import nominal_arm
    from seadesign.plants.symbolic import build_arm

    spec = spatial_spec(tmp_path) if arm == "spatial" else load_spec(SPECS / "ur5.yaml")
    p = nominal_arm(spec)
    q, w = ca.SX.sym("q", p.n_joints), ca.SX.sym("w", p.n_payloads)
    crba = ca.Function("M", [q, w], [urdf_mass_matrix(p, q, w)], {"cse": True})
    adam = build_arm(p).mass_matrix
    assert operations(crba) < operations(ca.Function("M", [q, w], [adam(q, w)], {"cse": True}))
    rng = np.random.default_rng(5)
    for _ in range(5):
        qq, ww = rng.uniform(-3.0, 3.0, p.n_joints), rng.uniform(0.0, 3.0, p.n_payloads)
        a, b = np.asarray(crba(qq, ww)), np.asarray(adam(qq, ww))
        assert np.max(np.abs(a - b)) <= MASS_MATRIX_RTOL * np.max(np.abs(b))


def test_trig_form_reproduces_a_joint_and_refuses_what_is_not_a_rotation(tmp_path: Path) -> None:
    """``jets._trig_form``: ``R(x) X_0`` equals adam's transform at angles it was not fitted
    at; a transform that is not a rotation about a fixed axis times a constant is refused."""
    from seadesign.design.arm.jets import TRIG_FORM_RTOL, _joint, _trig_form
    from seadesign.plants.nominal import nominal_arm
    from seadesign.plants.urdf_dynamics import kindyn

    p = nominal_arm(spatial_spec(tmp_path))
    assert p.urdf is not None
    algos = kindyn(p.urdf, p.gravity).rbdalgos
    x = ca.SX.sym("x")
    X = _joint(algos, 2, x)
    F = _trig_form(X, x)
    f = ca.Function("X", [x], [X])
    for t in (-2.9, 0.3, 1.9):
        R = F.A + F.B * np.cos(t) + F.C * np.sin(t)
        fit = np.asarray(R @ F.X0 if F.left else F.X0 @ R)
        assert np.max(np.abs(fit - np.asarray(f(t)))) <= TRIG_FORM_RTOL
    with pytest.raises(RuntimeError, match="not"):
        _trig_form(X * (1.0 + x**2), x)  # not affine in cos x, sin x


def test_observer_spring_form_equals_the_matrix_product() -> None:
    """``law._measured``: ``G y`` through the spring deflection where ``G``'s ``q`` column is
    ``-th``'s and it has no ``q'``; a ``G`` without that structure is multiplied out."""
    from seadesign.design.arm.law import _measured

    rng = np.random.default_rng(2)
    y = ca.SX.sym("y", 4)
    values = rng.normal(size=4)
    spring = rng.normal(size=(3, 4)) * 1e5
    spring[:, 2], spring[:, 3] = -spring[:, 0], 0.0
    general = rng.normal(size=(3, 4))
    for G, ops in ((spring, 1 + 3 * 3), (general, 3 * 7)):  # th - q, then 2 products + 1 sum a row
        f = ca.Function("g", [y], [_measured(G, y)])
        expected = G @ values
        assert np.allclose(np.asarray(f(values)).ravel(), expected, rtol=1e-14, atol=1e-9)
        assert operations(f) == ops


def test_sincos_gives_the_bits_of_sin_and_cos(tmp_path: Path) -> None:
    """``TRIG32``'s ``sincos`` against its ``sin`` and ``cos``, compiled with the exported C's
    strict flags, bit for bit over every octant, signs, zero and the boundaries between them."""
    import shutil
    import subprocess

    from seadesign.embedded.codegen.emit import STRICT_CFLAGS
    from seadesign.embedded.codegen.straightline import trig32_source

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    calls = ["float t_s, t_c;", "t_sincos(x, &t_s, &t_c);", "t_sin(x); t_cos(x);"]
    main = [
        "#include <stdio.h>",
        "#include <string.h>",
        *trig32_source("t", calls),
        "int main(void) {",
        "    int k, bad = 0;",
        "    for (k = -200000; k <= 200000; ++k) {",
        "        float x = (float)k * 1.0e-4f * 3.0f, s, c, s1, c1;",
        "        unsigned a, b, d, e;",
        "        t_sincos(x, &s, &c); s1 = t_sin(x); c1 = t_cos(x);",
        "        memcpy(&a, &s, 4); memcpy(&b, &s1, 4); memcpy(&d, &c, 4); memcpy(&e, &c1, 4);",
        "        bad += (a != b) + (d != e);",
        "    }",
        '    printf("%d\\n", bad);',
        "    return 0;",
        "}",
    ]
    src = tmp_path / "trig.c"
    src.write_text("\n".join(main) + "\n")
    exe = tmp_path / "trig"
    subprocess.run(["gcc", *STRICT_CFLAGS, str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_sine_and_cosine_of_one_angle_pair_up() -> None:
    """``straightline._trig_pairs``: the sine and cosine of one value pair, not those of a slot
    written again in between; only the trig functions a body calls are defined."""
    from seadesign.embedded.codegen.straightline import _trig_pairs, trig32_source

    x, z = ca.SX.sym("x"), ca.SX.sym("z")
    f = ca.Function("f", [x, z], [ca.sin(x) * ca.cos(x) + ca.sin(z)], {"cse": True})
    pairs = _trig_pairs(f)
    assert len(pairs) == 2 and sorted(side for _, side in pairs.values()) == [0, 1]
    only_sin = "\n".join(trig32_source("t", ["w[1] = t_sin(w[0]);"]))
    assert "t_sin(float" in only_sin and "t_cos(" not in only_sin and "sincos" not in only_sin
    assert trig32_source("t", ["w[1] = w[0];"]) == []
