"""Checks on the generated C: strict compiles (``compile[precision]``), exported symbols
(``symbols``), an ASan+UBSan run (``sanitizers``), the C against the interpreted program it was
printed from bit for bit and that program against the matrix reference (``back_to_back``), and
the Cortex-M4F build under QEMU (``pil[float32]``)."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED, ProposedController
from seadesign.embedded.codegen.emit import STRICT_CFLAGS as STRICT
from seadesign.spec.spec import Spec
from seadesign.verification.check import Check, Session, relative_error

#: The program (the C's arithmetic, interpreted) vs the fused matrix reference in float64: the
#: same products summed in another order; the difference random-walks through the observer
#: recursion (measured up to 1.3e-9 of the peak torque for the bench spec's gains of ~1e10).
PROGRAM_RTOL = 1e-8


def gcc(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["gcc", *args], capture_output=True, text=True, check=False, timeout=300)


HARNESS = r"""
#include <math.h>
#include <stdio.h>
#include "@N@.h"
int main(void) {
    @N@_state s; @N@_real y[4 * @P@_NUM_JOINTS], r[5 * @P@_NUM_JOINTS], u[@P@_NUM_JOINTS];
    int k, i, flags = 0;
    for (i = 0; i < 4 * @P@_NUM_JOINTS; ++i) { y[i] = 0; }
    for (i = 0; i < 5 * @P@_NUM_JOINTS; ++i) { r[i] = 0; }
    @N@_reset(&s, y);
    for (k = 0; k < 2000; ++k) {
        for (i = 0; i < @P@_NUM_JOINTS; ++i) {
            y[4 * i + 2] = (@N@_real)(0.1 * sin(0.01 * k));
            y[4 * i] = y[4 * i + 2] + (@N@_real)1e-4;
            r[5 * i] = (@N@_real)(0.1 * sin(0.01 * k));
        }
        if (k == 500) { y[1] = (@N@_real)NAN; }
        if (k == 501) { y[1] = 0; }
        flags |= @N@_step(&s, y, r, u);
    }
    printf("%d\n", flags);
    return 0;
}
"""


def check_compile(d: Path, name: str, prec: str) -> Check:
    """The generated C of one precision under the strict flags, warnings as errors."""
    r = gcc([*STRICT, "-c", str(d / f"{name}.c"), "-o", str(d / f"{name}.o")])
    return Check(
        f"compile[{prec}]",
        r.returncode == 0,
        None,
        None,
        r.stderr.strip()[:500] or "no warnings",
    )


def check_symbols(d: Path, name: str) -> Check:
    r = subprocess.run(
        ["nm", "-g", "--defined-only", str(d / f"{name}.o")],
        capture_output=True,
        text=True,
        check=False,
    )
    syms = [line.split()[-1] for line in r.stdout.splitlines() if line.strip()]
    bad = [s for s in syms if not s.startswith(f"{name}_")]
    return Check(
        "symbols",
        r.returncode == 0 and bool(syms) and not bad,
        float(len(syms)),
        None,
        f"unprefixed: {', '.join(bad)}" if bad else f"{len(syms)} exported, all prefixed {name}_",
    )


def check_sanitizers(d: Path, name: str) -> Check:
    (d / "main.c").write_text(HARNESS.replace("@N@", name).replace("@P@", name.upper()))
    exe = d / "sanitized"
    r = gcc(
        [
            *STRICT,
            "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all",
            "-I",
            str(d),
            str(d / "main.c"),
            str(d / f"{name}.c"),
            "-lm",
            "-o",
            str(exe),
        ]
    )
    if r.returncode != 0:
        return Check("sanitizers", False, None, None, r.stderr.strip()[:500])
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False, timeout=120)
    clean = run.returncode == 0 and "runtime error" not in run.stderr
    flagged = bool(run.stdout.strip()) and int(run.stdout.split()[0]) & FLAG_NONFINITE
    return Check(
        "sanitizers",
        bool(clean and flagged),
        None,
        None,
        "ASan+UBSan clean, NaN flagged" if clean and flagged else run.stderr[:500],
    )


def trajectory(spec: Spec, n: int, session: Session | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A realistic measurement/reference sequence: the Python closed loop of the spec's first
    scenario if it has one (unsaturated data; with saturation a last-bit difference can move a
    clip by a sample), else a small consistent motion of every joint."""
    if spec.scenarios:
        res = (session or Session(spec)).python_run(spec.scenarios[0])
        assert res.r is not None
        return res.y, res.r
    N = 4000
    t = np.arange(N) * spec.sample_time
    Y, R = np.zeros((N, 4 * n)), np.zeros((N, 5 * n))
    for i in range(n):
        w = 2 * math.pi * (0.5 + 0.3 * i)
        q = 1e-3 * np.sin(w * t)
        Y[:, 4 * i + 2], Y[:, 4 * i + 3] = q, 0.2 * w * np.cos(w * t)
        Y[:, 4 * i + 3] = 1e-3 * w * np.cos(w * t)
        Y[:, 4 * i] = q + 1e-6 * np.sin(3 * w * t)
        Y[:, 4 * i + 1] = Y[:, 4 * i + 3] + 3e-6 * w * np.cos(3 * w * t)
        R[:, 5 * i : 5 * i + 5] = np.stack(
            [
                1e-3 * np.sin(w * t),
                1e-3 * w * np.cos(w * t),
                -1e-3 * w**2 * np.sin(w * t),
                -1e-3 * w**3 * np.cos(w * t),
                1e-3 * w**4 * np.sin(w * t),
            ],
            axis=1,
        )
    return Y, R


#: Samples of the saturating replay of ``back_to_back`` (the clip and the flags exercised).
SATURATING_STEPS = 1000
#: Reference offset of that replay: position joints rad, force joints N m per N m of limit.
SATURATING_OFFSET = 1.0


def saturating(joints: list[Any], Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first samples of the sequence with every reference offset far from the measurement
    (1 rad, or 1 + the torque limit in N m), so that every limited joint clips: the branch an
    unsaturated replay never takes."""
    Ys, Rs = Y[:SATURATING_STEPS].copy(), R[:SATURATING_STEPS].copy()
    for i, j in enumerate(joints):
        lim = j.torque_limit if math.isfinite(j.torque_limit) else 0.0
        Rs[:, 5 * i] += SATURATING_OFFSET * (1.0 if j.mode.value == "position" else 1.0 + lim)
    return Ys, Rs


def replay(ctrl: Any, Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, ...]:
    """Outputs, per-joint flags and the step's return value (the C's ``<name>_step``; the OR
    of the flags for the interpreter) over a replay."""
    ctrl.reset(Y[0])
    n = Y.shape[1] // 4
    U, F = np.empty((Y.shape[0], n)), np.empty((Y.shape[0], n), dtype=np.int64)
    ret = np.empty(Y.shape[0], dtype=np.int64)
    for k in range(Y.shape[0]):
        U[k] = ctrl.step(Y[k], R[k])
        F[k] = ctrl.flags
        ret[k] = getattr(ctrl, "returned", int(np.bitwise_or.reduce(ctrl.flags)))
    return U, F, ret


def check_back_to_back(
    name: str,
    joints: list[Any],
    spec: Spec,
    prec: str,
    Y: np.ndarray,
    R: np.ndarray,
    source: str | None = None,
) -> Check:
    """C vs the program interpreter (bit for bit, outputs and flags) on the sequence and on a
    saturating replay of it, and the interpreter vs the matrix reference on the sequence."""
    from seadesign.embedded.codegen.program import ProgramController
    from seadesign.embedded.sil import CompiledController

    c = CompiledController(name, joints, prec, source)
    prog = ProgramController(joints, prec)
    Ys, Rs = saturating(joints, Y, R)
    mismatched = clipped = 0
    Up = np.empty(0)
    for Yk, Rk, sat in ((Y, R, False), (Ys, Rs, True)):
        Uc, Fc, rc = replay(c, Yk, Rk)
        Upk, Fp, rp = replay(prog, Yk, Rk)
        mismatched += int(np.count_nonzero(Uc != Upk)) + int(np.count_nonzero(Fc != Fp))
        mismatched += int(np.count_nonzero(rc != rp))
        if sat:
            clipped = int(np.count_nonzero((Fp & FLAG_SATURATED).any(axis=1)))
        else:
            Up = Upk
    detail = f"{Y.shape[0]} steps + {Ys.shape[0]} saturating ({clipped} clipped): " + (
        "C == program bit for bit" if not mismatched else f"{mismatched} outputs/flags differ"
    )
    ok = mismatched == 0
    if prec == "float64":
        ref = ProposedController(joints)
        ref.reset(Y[0])
        U = np.array([ref.step(Y[k], R[k]) for k in range(Y.shape[0])])
        err = relative_error(Up, U)
        detail += f"; program vs matrix reference {err:.2g} of the peak torque"
        ok = ok and err <= PROGRAM_RTOL
    return Check(f"back_to_back[{prec}]", ok, float(mismatched), 0.0, detail)


#: PIL replays at most this many samples (QEMU with semihosting I/O: ~0.15 ms per sample).
PIL_STEPS = 2000


def check_pil(name: str, joints: list[Any], Y: np.ndarray, R: np.ndarray, root: Path) -> Check:
    """The float32 code on an emulated Cortex-M4F must equal the host's float32 arithmetic."""
    from seadesign.embedded.codegen.program import ProgramController
    from seadesign.embedded.pil.run import run_pil

    Y, R = Y[:PIL_STEPS], R[:PIL_STEPS]
    h = (root / "float32" / f"{name}.h").read_text()
    c = (root / "float32" / f"{name}.c").read_text()
    res = run_pil(name, h, c, Y, R, root / "pil")
    prog = ProgramController(joints, "float32")
    prog.reset(Y[0])
    Up = np.array([prog.step(Y[k], R[k]) for k in range(Y.shape[0])]).astype(np.float32)
    mismatched = int(np.count_nonzero(res.u != Up))
    n = len(joints)
    return Check(
        "pil[float32]",
        mismatched == 0,
        float(mismatched),
        0.0,
        f"{Y.shape[0]} steps on mps2-an386 == host float32 bit for bit; flash "
        f"{res.text_bytes} B ({res.text_bytes / n:.0f} B/joint), RAM {res.state_bytes} B of "
        f"state ({res.state_bytes / n:.0f} B/joint) + {res.ram_bytes} B static, stack "
        f"{res.stack_bytes} B, "
        + (
            f"{res.instructions_per_step / n:.0f} instructions per joint per step"
            if res.instructions_per_step
            else "instructions not counted"
        ),
    )
