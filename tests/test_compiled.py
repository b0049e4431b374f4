"""The natively compiled plant step is the same arithmetic as CasADi's VM, and is cached."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from seadesign.plants import Actuator, Arm, ArmParameters, Friction, Link
from seadesign.plants import compiled as compiled_mod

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
