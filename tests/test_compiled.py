"""The natively compiled plant step is the same arithmetic as CasADi's VM, and is cached; its
lifted-constant template is shared by parameter sets and computes the same bits."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from seadesign.plants import Actuator, Arm, ArmParameters, Friction, Link
from seadesign.plants import compiled as compiled_mod
from seadesign.plants.symbolic import build_arm

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


def _params() -> ArmParameters:
    links = (Link(0.4, 2.0, 0.2, 0.027), Link(0.3, 1.0, 0.15, 0.0075))
    acts = (Actuator(2.78, 15.0, 5000.0, 0.05), Actuator(1.5, 8.0, 3000.0, 0.03))
    fr = (Friction(1.0, 1.5, 0.05, 0.01), Friction(0.5, 0.6, 0.05, 0.01))
    return ArmParameters(links=links, actuators=acts, motor_friction=fr)


def test_compiled_step_is_bit_identical_and_cached(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path))
    monkeypatch.setenv("SEADESIGN_COMPILE", "1")
    fast = Arm(_params(), 0.0005, 4)
    libs = list((tmp_path / "plants").glob("*.so"))
    assert len(libs) == 1
    Arm(_params(), 0.0005, 4)  # second build: loads the cached library
    assert list((tmp_path / "plants").glob("*.so")) == libs
    monkeypatch.setenv("SEADESIGN_COMPILE", "0")
    assert not compiled_mod.enabled()
    slow = Arm(_params(), 0.0005, 4)
    rng = np.random.default_rng(5)
    x = slow.rest_state(np.array([0.3, -0.2]))
    xf = x.copy()
    for _ in range(200):
        u = rng.normal(size=2) * 20.0
        x = slow.step(x, u)
        xf = fast.step(xf, u)
    np.testing.assert_array_equal(x, xf)


def test_an_unwritable_cache_falls_back_instead_of_failing(tmp_path: Path) -> None:
    """A cache that cannot be created (here below a regular file) makes ``cached_library``
    report failure, so its callers run uncompiled, instead of raising."""
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    lib = blocker / "sub" / "x.so"
    assert compiled_mod.cached_library(lib, "x.c", b"int x;\n", ("-shared", "-fPIC")) is False
    if shutil.which("cc") is not None:  # and a writable one builds the same source
        ok = tmp_path / "ok" / "x.so"
        assert compiled_mod.cached_library(ok, "x.c", b"int x;\n", ("-shared", "-fPIC"))
        assert ok.exists()


def test_lifted_template_is_shared_by_parameter_sets_and_bit_identical(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two arms that differ only in their numbers (a stiffness, a link mass: as two samples of
    a sweep) load one compiled template, and each steps exactly as CasADi's VM and as the
    source with its numbers written in."""
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path))
    monkeypatch.setenv("SEADESIGN_COMPILE", "1")
    base = _params()
    other = dataclasses.replace(
        base,
        actuators=(dataclasses.replace(base.actuators[0], stiffness=4712.5), base.actuators[1]),
        links=(dataclasses.replace(base.links[0], mass=2.13), base.links[1]),
    )
    arms = [Arm(p, 0.0005, 4) for p in (base, other)]
    assert all(a.native() is not None for a in arms)
    assert len(list((tmp_path / "plants").glob("arm_step_lifted_*.so"))) == 1
    rng = np.random.default_rng(9)
    for arm in arms:
        period = compiled_mod.rk4_step(build_arm(arm.params), arm.dt, arm.substeps)
        literal = compiled_mod.compiled(period)  # the numbers in the source
        assert literal.is_a("External")
        x = arm.rest_state(np.array([0.2, -0.4]))
        xv, xl = x.copy(), x.copy()
        for _ in range(300):
            u = rng.normal(size=2) * 20.0
            x = arm.step(x, u)
            xv = np.array(period(xv, u, np.zeros(0))).ravel()
            xl = np.array(literal(xl, u, np.zeros(0))).ravel()
        np.testing.assert_array_equal(x, xv)
        np.testing.assert_array_equal(x, xl)


def test_lifted_rows_equal_the_vm_for_the_forms_casadi_prints(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Integers (``1.``), ``%.16e`` numbers, operations printed with a number (``(2.*a)``,
    ``(1./a)``), ``casadi_inf``, comparisons and two outputs, one a matrix: the template's
    rows are the VM's map, bit for bit; a number in the template's text is part of its key."""
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path))
    monkeypatch.setenv("SEADESIGN_COMPILE", "1")
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 1)

    def mixed(small: float, gain: float) -> ca.Function:
        e = ca.vertcat(
            2.0 * x[0] + 1.0,
            1.0 / x[1] + gain * ca.tanh(x[2]) - small * ca.sin(x[0]),
            ca.fmax(x[2], -ca.inf * x[0]) + ca.if_else(x[0] > 0.25, x[1], -x[1]) * p,
        )
        return ca.Function("mixed", [x, p], [e, ca.reshape(ca.vertcat(x, e), 3, 2)])

    rng = np.random.default_rng(3)
    X, P = rng.normal(size=(500, 3)), rng.normal(size=(500, 1))
    for small, gain in ((3.5e-7, 0.1), (4.25e-7, 0.3)):
        f = mixed(small, gain)
        fn = compiled_mod.lifted(f)
        assert fn is not None
        assert small in fn.constants and gain in fn.constants
        out, mat = fn.rows([X, P])
        vm = f.map(500)(X.T, P.T)
        np.testing.assert_array_equal(out, np.array(vm[0]).T)
        # A (3, 2) output per row: its entries column by column, as CasADi stores them.
        blocks = np.array(vm[1]).reshape(3, 500, 2).transpose(1, 0, 2)
        np.testing.assert_array_equal(mat.reshape(500, 2, 3).transpose(0, 2, 1), blocks)
    assert len(list((tmp_path / "plants").glob("mixed_lifted_*.so"))) == 1  # one template
