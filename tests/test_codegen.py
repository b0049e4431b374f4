"""Exported C99 controller: strict compile, reproducible bytes, prefixed symbols, and
back-to-back agreement with the Python reference controller step by step."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from seadesign.cli.main import app
from seadesign.design.controller import FLAG_NONFINITE, ProposedController
from seadesign.embedded.codegen.load import discrete_joints, load_design

from .conftest import SPECS

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
#: float64: the C evaluates the stages per joint, the Python reference one fused product: the
#: same arithmetic in another order. The round-off difference random-walks through the
#: observer's recursion: measured 1.5e-11 of the peak torque over 8000 steps; bound 1e-10.
FLOAT64_RTOL = 1e-10
#: float32: each step rounds a sum of at most ``m`` products whose magnitudes add up to S_k
#: (|row of the fused law| @ |inputs|), an error <= m eps32 S_k; the controller contains an
#: integrator (an eigenvalue at exactly 1: the DOb with its own torque fed back), so in an
#: open-loop replay these errors add up: |u32 - u64| <= sum_k m eps32 S_k. (Measured 4.7 N m
#: over 8000 steps against a bound of ~200: float32 is for closed loops, where the plant
#: corrects the drift as it corrects any integrator's.)
EPS32 = float(np.finfo(np.float32).eps)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("cg")
    runner = CliRunner()
    res = runner.invoke(
        app, ["synth", str(SPECS / "bench_scenarios.yaml"), "-o", str(root / "d"), "--no-report"]
    )
    assert res.exit_code == 0, res.stderr
    out: dict[str, Any] = {"root": root, "design": root / "d" / "design.json"}
    for prec in ("float64", "float32"):
        d = root / prec
        r = runner.invoke(app, ["codegen", str(out["design"]), "-o", str(d), "--precision", prec])
        assert r.exit_code == 0, r.stderr
        lib = d / "libctrl.so"
        subprocess.run(
            ["gcc", *STRICT, "-shared", "-fPIC", str(d / "bench_scen.c"), "-o", str(lib)],
            check=True,
            capture_output=True,
        )
        out[prec] = d
    return out


def test_generated_code_compiles_strictly_and_exports_only_prefixed_symbols(
    built: dict[str, Any],
) -> None:
    for prec in ("float64", "float32"):
        d = built[prec]
        obj = d / "c.o"
        subprocess.run(
            ["gcc", *STRICT, "-c", str(d / "bench_scen.c"), "-o", str(obj)],
            check=True,
            capture_output=True,
            text=True,
        )
        syms = subprocess.run(
            ["nm", "-g", "--defined-only", str(obj)], check=True, capture_output=True, text=True
        ).stdout.split()
        names = [s for s in syms if not all(ch in "0123456789abcdef" for ch in s) and len(s) > 1]
        assert names and all(s.startswith("bench_scen_") for s in names), names
        header = (d / "bench_scen.h").read_text()
        assert "#ifndef BENCH_SCEN_H" in header and "malloc" not in (d / "bench_scen.c").read_text()


def test_generation_is_byte_reproducible(built: dict[str, Any], tmp_path: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(
        app, ["codegen", str(built["design"]), "-o", str(tmp_path), "--precision", "float32"]
    )
    assert r.exit_code == 0
    for f in ("bench_scen.h", "bench_scen.c"):
        assert (tmp_path / f).read_bytes() == (built["float32"] / f).read_bytes()
    _, sha = load_design(built["design"])
    assert sha[:16] in (tmp_path / "bench_scen.c").read_text()


def _trajectory(built: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, Any]:
    """Measurements and references of a real closed-loop run (bench regulation)."""
    from seadesign.sim.runs import run_scenarios
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "bench_scenarios.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = run_scenarios(spec, [spec.scenarios[0]], ("paper-per-joint",))[0]
    res = run.result
    R = np.zeros((res.t.size, 5))
    from seadesign.spec.references import sample

    R[:] = sample(spec.scenarios[0].references[0], res.t, float(res.y[0, 2]))
    doc, _ = load_design(built["design"])
    return res.y, R, discrete_joints(doc)


def _run_c(lib: Path, ct: Any, dt: Any, Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, ...]:
    L = ctypes.CDLL(str(lib))
    state = ctypes.create_string_buffer(4096)
    Yc, Rc = Y.astype(dt), R.astype(dt)

    def ptr(a: np.ndarray) -> Any:
        return a.ctypes.data_as(ctypes.POINTER(ct))

    L.bench_scen_reset(state, ptr(np.ascontiguousarray(Yc[0])))
    U = np.zeros((Y.shape[0], 1), dtype=dt)
    F = np.zeros(Y.shape[0], dtype=int)
    u = np.zeros(1, dtype=dt)
    for k in range(Y.shape[0]):
        F[k] = L.bench_scen_step(
            state, ptr(np.ascontiguousarray(Yc[k])), ptr(np.ascontiguousarray(Rc[k])), ptr(u)
        )
        U[k] = u
    return U.astype(float), F


def test_back_to_back_float64_and_float32(built: dict[str, Any]) -> None:
    Y, R, joints = _trajectory(built)
    ref = ProposedController(joints)
    ref.reset(Y[0])
    states, outs = [], []
    for k in range(Y.shape[0]):
        states.append(ref._S.copy())
        outs.append(ref.step(Y[k], R[k]))
    U = np.array(outs)
    scale = float(np.max(np.abs(U)))
    U64, _ = _run_c(built["float64"] / "libctrl.so", ctypes.c_double, np.float64, Y, R)
    assert np.max(np.abs(U64 - U)) <= FLOAT64_RTOL * scale
    U32, _ = _run_c(built["float32"] / "libctrl.so", ctypes.c_float, np.float32, Y, R)
    row = np.abs(ref._M[ref._nzg])  # the torque row of the fused step
    m = int(np.count_nonzero(row))
    S = np.abs(np.hstack([np.array(states), Y, R])) @ row  # the step's actual inputs
    bound = np.cumsum(m * EPS32 * S)
    assert np.all(np.abs(U32[:, 0] - U[:, 0]) <= bound)


def test_non_finite_input_holds_the_output(built: dict[str, Any]) -> None:
    Y, R, joints = _trajectory(built)
    Y = Y[:50].copy()
    R = R[:50].copy()
    Y[20, 2] = np.nan
    R[30, 0] = np.inf
    U64, F = _run_c(built["float64"] / "libctrl.so", ctypes.c_double, np.float64, Y, R)
    assert F[20] & FLAG_NONFINITE and U64[20, 0] == U64[19, 0]
    assert F[30] & FLAG_NONFINITE and U64[30, 0] == U64[29, 0]
    ref = ProposedController(joints)
    ref.reset(Y[0])
    U = np.array([ref.step(Y[k], R[k]) for k in range(Y.shape[0])])
    assert np.max(np.abs(U64 - U)) <= FLOAT64_RTOL * float(np.max(np.abs(U)))


HARNESS = r"""
#include <math.h>
#include <stdio.h>
#include "bench_scen.h"
int main(void) {
    bench_scen_state s; bench_scen_real y[4] = {0, 0, 0, 0}, r[5] = {0, 0, 0, 0, 0}, u[1];
    int k, flags = 0;
    bench_scen_reset(&s, y);
    for (k = 0; k < 2000; ++k) {
        y[2] = (bench_scen_real)(0.1 * sin(0.01 * k)); y[0] = y[2] + (bench_scen_real)1e-4;
        r[0] = (bench_scen_real)(0.1 * sin(0.01 * k));
        if (k == 500) { y[1] = (bench_scen_real)NAN; }
        if (k == 501) { y[1] = 0; }
        flags |= bench_scen_step(&s, y, r, u);
    }
    printf("%d %g\n", flags, (double)u[0]);
    return 0;
}
"""


@pytest.mark.parametrize("prec", ["float64", "float32"])
def test_sanitizer_build_runs_clean(built: dict[str, Any], prec: str) -> None:
    d = built[prec]
    (d / "main.c").write_text(HARNESS)
    exe = d / "san"
    subprocess.run(
        [
            "gcc",
            *STRICT,
            "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all",
            "-I",
            str(d),
            str(d / "main.c"),
            str(d / "bench_scen.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    res = subprocess.run([str(exe)], check=False, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr
    assert int(res.stdout.split()[0]) & FLAG_NONFINITE


#: Closed-loop metrics of the C controller vs the Python one. The loop contains 23-bit encoder
#: rounding, so a last-bit difference in a torque can flip a count and the trajectories part at
#: the quantisation level: measured 2e-4 relative (float64) on the rms error; float32 adds its
#: rounding (measured ~1 %).
SIL_RTOL = {"float64": 1e-2, "float32": 5e-2}


@pytest.mark.parametrize(("prec", "rtol"), list(SIL_RTOL.items()))
def test_closed_loop_sil_matches_the_python_closed_loop(
    built: dict[str, Any], prec: str, rtol: float
) -> None:
    """The compiled controller in the loop with the bench plant: metrics match the Python
    controller's (float32's rounding is corrected by the loop, unlike in an open replay)."""
    from seadesign.embedded.sil import CompiledController
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.metrics import metrics
    from seadesign.sim.registry import make_controller
    from seadesign.sim.runs import Designs
    from seadesign.sim.simulate import simulate
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "bench_scenarios.yaml")
    sc = spec.scenarios[1]  # tracking
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(spec).for_scenario(sc)
        plant = build_plant(d.spec, sc)
        py = metrics(simulate(d.spec, sc, make_controller("paper-per-joint", d), plant))
        doc, _ = load_design(built["design"])
        c = CompiledController("bench_scen", discrete_joints(doc), prec)
        cm = metrics(simulate(d.spec, sc, c, plant))
    a, b = py["joints"]["joint1"], cm["joints"]["joint1"]
    assert b["rms_error"] == pytest.approx(a["rms_error"], rel=rtol)
    assert b["rms_torque"] == pytest.approx(a["rms_torque"], rel=rtol)


def test_firmware_example_builds_and_runs(built: dict[str, Any], tmp_path: Path) -> None:
    if shutil.which("make") is None:
        pytest.skip("no make")
    ex = Path(__file__).resolve().parents[1] / "examples" / "firmware"
    for f in ("main.c", "Makefile"):
        shutil.copy(ex / f, tmp_path / f)
    for f in ("bench_scen.h", "bench_scen.c"):
        shutil.copy(built["float32"] / f, tmp_path / f)
    subprocess.run(["make", "-s"], cwd=tmp_path, check=True, capture_output=True, text=True)
    out = subprocess.run(
        [str(tmp_path / "controller_demo")], check=True, capture_output=True, text=True
    ).stdout
    assert "angle after 2 s" in out
    assert abs(float(out.split(":")[1].split()[0]) - 0.1) < 1e-3


def test_joints_of_one_shape_share_a_kernel_over_the_structural_terms(tmp_path: Path) -> None:
    """planar3: three position joints, one kernel, three tables; each observer row carries only
    its channel's terms (3 states + deflection and velocity, now and before, + torque for the
    matched channel), not the 15 of a dense row."""
    from seadesign.design.pipeline import design, discretise
    from seadesign.embedded.codegen.emit import render, uses_loops
    from seadesign.embedded.codegen.kernels import layout
    from seadesign.embedded.codegen.program import joint_program
    from seadesign.spec.modes import spec_for_modes
    from seadesign.spec.spec import Mode, load_spec

    # planar3's joints in position mode (the spec declares them in force mode, the inner loop
    # of its contact law)
    spec = spec_for_modes(load_spec(SPECS / "planar3.yaml"), (Mode.POSITION,) * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = design(spec, workers=1)
    joints = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    _, c = render(spec.name, joints, "float32", "x", "x")
    assert c.count("/* Kernel ") == 1 and c.count("static const planar3_real planar3_c") == 3
    # Shared three ways, the straight-line kernel fits the flash budget: it stays straight.
    assert "(position, straight-line)" in c and "for (k = 0; k < 3; ++k)" not in c
    progs = [joint_program(j, "float32") for j in joints]
    assert len({layout(p).shape for p in progs}) == 1
    # One such joint alone would not fit straight (~1.4 KiB): it would get the loop layout.
    assert uses_loops(progs[0], 1) and not uses_loops(progs[0], 3)
    rows = [len(row) for row in progs[0].zn]
    assert rows == [8, 8, 8, 7, 7, 7], rows
    assert all(a in {"z0", "z1", "z2", "w", "wp", "xp1", "y1", "up"} for _, a in progs[0].zn[0])


def test_per_joint_flags_name_the_joint_that_saturated() -> None:
    """Only the shoulder's reference is pushed out of reach: the C reports the saturation on
    that joint alone (``<name>_joint_flags``), as the interpreted program does, and
    ``<name>_step`` returns their OR."""
    from seadesign.design.controller import FLAG_SATURATED
    from seadesign.design.pipeline import design, discretise
    from seadesign.embedded.codegen.program import ProgramController
    from seadesign.embedded.sil import CompiledController
    from seadesign.spec.modes import spec_for_modes
    from seadesign.spec.spec import Mode, load_spec

    spec = spec_for_modes(load_spec(SPECS / "planar3.yaml"), (Mode.POSITION,) * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = design(spec, workers=1)
    joints = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    c, prog = CompiledController(spec.name, joints, "float64"), ProgramController(joints, "float64")
    y, r = np.zeros(12), np.zeros(15)
    r[0] = 1.0  # 1 rad step on the shoulder only
    for ctrl in (c, prog):
        ctrl.reset(y)
    for _ in range(20):
        assert np.array_equal(c.step(y, r), prog.step(y, r))
        assert list(c.flags) == list(prog.flags) == [FLAG_SATURATED, 0, 0]
        assert c.returned == FLAG_SATURATED
    assert c._joint_flags(c._state, 3) == 0 and c._joint_flags(c._state, -1) == 0


def test_observer_channels_share_a_loop_only_in_a_kernel_of_one_joint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """bench_sea's kernel (one joint) computes both observer channels in one loop, reading the
    Phi block they share once (float32); planar3 forced into the loop layout (one kernel for three
    joints, whose float64 Phi blocks differ in the last bits between channels) keeps two
    loops. Both equal the interpreted program bit for bit."""
    from seadesign.design.pipeline import design, discretise
    from seadesign.embedded.codegen import emit
    from seadesign.embedded.codegen.program import ProgramController
    from seadesign.embedded.sil import CompiledController
    from seadesign.spec.modes import spec_for_modes
    from seadesign.spec.spec import Mode, load_spec

    # Paired: 8 coefficients of the matched row and the mismatched row's own 4 per iteration.
    paired = "q[2] * z5 + q[8] * wp"
    rng = np.random.default_rng(7)
    for name, forced, expect_pair in (("bench_sea", False, True), ("planar3", True, False)):
        declared = load_spec(SPECS / f"{name}.yaml")  # planar3 declares force mode
        spec = spec_for_modes(declared, (Mode.POSITION,) * len(declared.joints))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = design(spec, workers=1)
        joints = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
        if forced:
            monkeypatch.setattr(emit, "uses_loops", lambda prog, users: True)
        n = len(joints)
        for prec in ("float32", "float64"):
            _, c = emit.render(spec.name, joints, prec, "x", "x")
            assert c.count("/* Kernel ") == 1 and "(position, loops)" in c
            if prec == "float32":  # float64's Phi blocks may differ in the last bits
                assert (paired in c) == expect_pair
            compiled = CompiledController(spec.name, joints, prec, c)
            prog = ProgramController(joints, prec)
            y = rng.normal(scale=0.01, size=4 * n)
            for ctrl in (compiled, prog):
                ctrl.reset(y)
            for _ in range(200):
                y = y + rng.normal(scale=1e-3, size=4 * n)
                r = rng.normal(scale=0.01, size=5 * n)
                assert np.array_equal(compiled.step(y, r), prog.step(y, r))
