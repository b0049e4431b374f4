"""``seadesign verify``: the gate a team runs in CI. Every check recomputes from the numbers it is
given, so an edited design fails on the numerical check the edit breaks, not on a checksum.

Checks (each with a measured value and the limit it is held to):

1. ``certificate[j]``: K, X, mu and the disturbance map of the design re-checked with numpy
   against the spec's pole region (``synthesis.recheck``), the stored closed-loop poles against
   eig(Lambda - beta K), and Eq. (18) with the stored P and Q.
2. ``law[j]``: the stored law against its definition from K and T (``Fx = -K T``), and the
   stored discrete matrices against a fresh discretisation of the stored continuous observer
   and law (a changed observer gain or a hand-edited discrete gain shows here).
3. ``compile[precision]``: the generated C under ``-std=c99 -Wall -Wextra -Werror -pedantic``.
4. ``symbols``: every exported symbol carries the spec's prefix (``nm``).
5. ``sanitizers``: an ASan+UBSan build steps through a sequence with a NaN in it cleanly.
6. ``back_to_back[precision]``: the C controller against the interpreted program it was
   printed from, bit for bit at every step (float32 and float64), and the program against the
   matrix reference (float64, to round-off).
7. ``coupled[scenario]`` (arms): the decentralised design closed around the arm's inertia
   matrix, payloads included, must be stable at postures sampled along the scenario
   (``coupling.scenario_postures``: 41 times plus both sides of every payload attachment;
   ``coupling.scan``); the detail compares the spread of ``eig(m_n^-1 M)`` with the link
   inertia ratio each joint tolerates alone, which says which way to move the nominal inertias.
8. ``closed_loop[scenario]``: the C controller in the loop with the plant (SIL) against the
   Python closed loop, per scenario of the spec.
9. ``requirements[scenario]``: the compiled controller's closed-loop metrics against the
   scenario's ``requirements`` (max and rms error after settling, settling time, peak torque,
   time in saturation).
10. ``bound[j]``: the certified ultimate bound where its assumptions hold - the continuous
   nominal loop with disturbances at the spec's third-derivative bounds (``boundcheck``). In
   the scenarios they do not hold (sampling, encoders, friction and payload steps have
   unbounded derivatives), so there the bound is reported, not required.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from seadesign.design.controller import (
    FLAG_NONFINITE,
    FLAG_SATURATED,
    ProposedController,
    foh_discretise,
)
from seadesign.embedded.codegen.emit import STRICT_CFLAGS as STRICT
from seadesign.embedded.codegen.emit import render
from seadesign.embedded.codegen.load import discrete_joints
from seadesign.spec.spec import DesignRegion, Spec, validate_spec

#: The program (the C's arithmetic, interpreted) vs the fused matrix reference in float64: the
#: same products summed in another order; the difference random-walks through the observer
#: recursion (measured up to 1.3e-9 of the peak torque for the bench spec's gains of ~1e10).
PROGRAM_RTOL = 1e-8
#: Closed-loop SIL: encoder rounding lets last-bit differences part the trajectories at the
#: quantisation level (measured 2e-4 relative on the rms error).
CLOSED_LOOP_RTOL = 1e-2
#: Stored matrices vs their recomputation from the stored inputs (float64 round-off of expm and
#: of a few products: ~1e-13 relative measured).
CONSISTENCY_RTOL = 1e-9
#: Stored poles vs eig(Lambda - beta K), relative to the disk radius.
POLE_RTOL = 1e-6


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    value: float | None  # measured
    limit: float | None  # what it is held to
    detail: str
    seconds: float = 0.0


class _Session:
    """What several checks of one verify run share, each computed once: the designs per set of
    joint modes, the plant of each scenario, the Python closed loop of each scenario and the
    compiled controller's closed-loop metrics (for the requirements)."""

    def __init__(self, spec: Spec) -> None:
        from seadesign.sim.runs import Designs

        self.spec = spec
        self.designs = Designs(spec)
        self._setup: dict[str, tuple[Any, Any]] = {}
        self._python: dict[str, Any] = {}
        self.c_metrics: dict[str, dict[str, Any]] = {}

    def setup(self, sc: Any) -> tuple[Any, Any]:
        """(design, plant) of a scenario."""
        from seadesign.sim.simulate import build_plant

        if sc.name not in self._setup:
            d = self.designs.for_scenario(sc)
            self._setup[sc.name] = (d, build_plant(d.spec, sc))
        return self._setup[sc.name]

    def python_run(self, sc: Any) -> Any:
        """The Python reference controller's closed loop of a scenario."""
        from seadesign.sim.runs import make_controller
        from seadesign.sim.simulate import simulate

        if sc.name not in self._python:
            d, plant = self.setup(sc)
            self._python[sc.name] = simulate(d.spec, sc, make_controller("proposed", d), plant)
        return self._python[sc.name]


def _rel(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    return float(np.max(np.abs(a - b)) / scale)


def _timed(name: str, fn: Any) -> Check:
    t0 = time.perf_counter()
    try:
        c: Check = fn()
    except Exception as err:
        c = Check(name, False, None, None, f"{type(err).__name__}: {err}")
    return Check(c.name, c.passed, c.value, c.limit, c.detail, time.perf_counter() - t0)


def check_certificate(doc: dict[str, Any], i: int, spec: Spec) -> Check:
    from seadesign.design.synthesis import recheck

    j = doc["joints"][i]
    region: DesignRegion = spec.joints[i].design
    Lam, beta = np.array(j["Lambda"]), np.array(j["beta"])
    K, X = np.array(j["K"]), np.array(j["X"])
    D = np.array(j["ultimate_bound"]["error_input_map"])
    mu = np.array(j["ultimate_bound"]["multipliers_mu"])
    cert, _, _, poles = recheck(Lam, beta, K, X, D, mu, region)
    stored = np.array([complex(a, b) for a, b in j["closed_loop_poles"]])
    pole_err = float(np.max(np.abs(np.sort_complex(stored) - np.sort_complex(np.array(poles)))))
    pole_err /= region.max_natural_frequency
    P, Q = np.array(j["P"]), np.array(j["Q"])
    Acl = Lam - np.outer(beta, K)
    s = np.sqrt(np.abs(np.diag(Q)))  # Jacobi-scaled residual of Eq. (18)
    eq18 = float(np.max(np.abs((Acl.T @ P + P @ Acl + Q) / np.outer(s, s))))
    failures = list(cert.failures)
    if pole_err > POLE_RTOL:
        failures.append(
            f"stored closed-loop poles differ from eig(Lambda - beta K) by {pole_err:.3g}"
        )
    if not eq18 <= CONSISTENCY_RTOL:
        failures.append(f"Eq. (18) residual with the stored P, Q is {eq18:.3g}")
    worst = max(cert.decay_max_eig, cert.disk_max_eig, cert.sector_max_eig, cert.ellipsoid_max_eig)
    return Check(
        f"certificate[{j['name']}]",
        not failures,
        worst,
        -cert.threshold,
        "; ".join(failures) or "LMIs, P > 0, Q > 0, poles in the region, Eq. (18)",
    )


def _check_bound(session: _Session, i: int) -> Check:
    """The method's certified bound where its assumptions hold: the continuous nominal loop of
    the spec's joint with disturbances at the spec's third-derivative bounds."""
    from seadesign.design.boundcheck import bound_holds

    spec = session.spec
    jd = session.designs.for_modes(tuple(j.mode for j in spec.joints)).joints[i]
    ok, worst, bound = bound_holds(jd)
    return Check(
        f"bound[{jd.spec.name}]",
        ok,
        worst,
        bound,
        f"continuous nominal loop, disturbances at the bounds: peak |{jd.output_name}| "
        f"{worst:.3g} {jd.output_unit} vs certified {bound:.3g}",
    )


def check_law(doc: dict[str, Any], i: int, sample_time: float) -> Check:
    j = doc["joints"][i]
    law, obs, dd = j["control_law"], j["observer"], j["discrete"]
    K, T = np.array(j["K"]), np.array(j["T"])
    errs = {"Fx = -K T": _rel(law["Fx"], -K @ T)}
    Az, Bzx, Bzu = np.array(obs["Az"]), np.array(obs["Bzx"]), np.array(obs["Bzu"])
    L = np.array(j["observer_gains"])
    Ao = np.array([[-L[0], 1.0, 0.0], [-L[1], 0.0, 1.0], [-L[2], 0.0, 0.0]])
    errs["observer Az from its gains"] = _rel(
        Az, np.block([[Ao, np.zeros((3, 3))], [np.zeros((3, 3)), Ao]])
    )
    Phi, G0, G1, Gu = foh_discretise(Az, Bzx, sample_time, Bzu[:, None])
    for name, mine in (("Phi", Phi), ("G0", G0), ("G1", G1), ("Gu", Gu[:, 0])):
        errs[f"discrete {name}"] = _rel(dd[name], mine)
    for name in ("Fx", "Fr", "Fd"):
        errs[f"discrete {name} = law {name}"] = _rel(dd[name], law[name])
    worst_name = max(errs, key=lambda k: errs[k])
    worst = errs[worst_name]
    return Check(
        f"law[{j['name']}]",
        worst <= CONSISTENCY_RTOL,
        worst,
        CONSISTENCY_RTOL,
        f"worst: {worst_name}",
    )


def _gcc(args: list[str]) -> subprocess.CompletedProcess[str]:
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


def verify(
    doc: dict[str, Any], design_sha: str, out: Path | None = None, require_pil: bool = False
) -> list[Check]:
    """Run every check on a design document; generated code goes to ``out`` (or a temp dir)."""
    warnings.simplefilter("ignore")
    spec = validate_spec(doc["spec"], "design.json")
    name = spec.name
    checks: list[Check] = []
    session = _Session(spec)
    for i in range(len(spec.joints)):
        checks.append(_timed(f"bound[{i}]", lambda i=i: _check_bound(session, i)))
        checks.append(_timed(f"certificate[{i}]", lambda i=i: check_certificate(doc, i, spec)))
        checks.append(_timed(f"law[{i}]", lambda i=i: check_law(doc, i, spec.sample_time)))
    joints = discrete_joints(doc)
    tmp = tempfile.TemporaryDirectory(prefix="seadesign-verify-")
    root = out if out is not None else Path(tmp.name)
    has_cc = shutil.which("gcc") is not None
    for prec in ("float32", "float64"):
        d = root / prec
        d.mkdir(parents=True, exist_ok=True)
        h, c = render(name, joints, prec, design_sha[:16], doc["spec_sha256"][:16])
        (d / f"{name}.h").write_text(h)
        (d / f"{name}.c").write_text(c)
        if not has_cc:
            checks.append(Check(f"compile[{prec}]", False, None, None, "no C compiler (gcc)"))
            continue

        def comp(d: Path = d, prec: str = prec) -> Check:
            r = _gcc([*STRICT, "-c", str(d / f"{name}.c"), "-o", str(d / f"{name}.o")])
            return Check(
                f"compile[{prec}]",
                r.returncode == 0,
                None,
                None,
                r.stderr.strip()[:500] or "no warnings",
            )

        checks.append(_timed(f"compile[{prec}]", comp))
    if has_cc:
        checks.append(_timed("symbols", lambda: _check_symbols(root / "float32", name)))
        checks.append(_timed("sanitizers", lambda: _check_sanitizers(root / "float64", name)))
        Y, R = _trajectory(spec, len(joints), session)
        for prec in ("float64", "float32"):
            checks.append(
                _timed(
                    f"back_to_back[{prec}]",
                    lambda prec=prec: _check_back_to_back(
                        name, joints, spec, prec, Y, R, (root / prec / f"{name}.c").read_text()
                    ),
                )
            )
        from seadesign.embedded.pil.run import available

        if available():
            checks.append(_timed("pil[float32]", lambda: _check_pil(name, joints, Y, R, root)))
        else:
            checks.append(
                Check(
                    "pil[float32]",
                    not require_pil,
                    None,
                    None,
                    "SKIPPED: no arm-none-eabi-gcc / qemu-system-arm (install them, "
                    "see scripts/setup.sh)",
                )
            )
        for sc in spec.scenarios:
            if spec.data.get("robot") is not None and len(spec.joints) > 1:
                checks.append(
                    _timed(f"coupled[{sc.name}]", lambda sc=sc: _check_coupled(session, sc))
                )
            checks.append(
                _timed(f"closed_loop[{sc.name}]", lambda sc=sc: _check_closed_loop(session, sc))
            )
            if sc.requirements:
                checks.append(
                    _timed(
                        f"requirements[{sc.name}]", lambda sc=sc: _check_requirements(session, sc)
                    )
                )
    tmp.cleanup()
    return checks


def _check_symbols(d: Path, name: str) -> Check:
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


def _check_sanitizers(d: Path, name: str) -> Check:
    (d / "main.c").write_text(HARNESS.replace("@N@", name).replace("@P@", name.upper()))
    exe = d / "sanitized"
    r = _gcc(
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


def _trajectory(
    spec: Spec, n: int, session: _Session | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A realistic measurement/reference sequence: the Python closed loop of the spec's first
    scenario if it has one (unsaturated data; with saturation a last-bit difference can move a
    clip by a sample), else a small consistent motion of every joint."""
    if spec.scenarios:
        res = (session or _Session(spec)).python_run(spec.scenarios[0])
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


def _saturating(joints: list[Any], Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first samples of the sequence with every reference offset far from the measurement
    (1 rad, or 1 + the torque limit in N m), so that every limited joint clips: the branch an
    unsaturated replay never takes."""
    Ys, Rs = Y[:SATURATING_STEPS].copy(), R[:SATURATING_STEPS].copy()
    for i, j in enumerate(joints):
        lim = j.torque_limit if math.isfinite(j.torque_limit) else 0.0
        Rs[:, 5 * i] += SATURATING_OFFSET * (1.0 if j.mode.value == "position" else 1.0 + lim)
    return Ys, Rs


def _replay(ctrl: Any, Y: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, ...]:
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


def _check_back_to_back(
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
    Ys, Rs = _saturating(joints, Y, R)
    mismatched = clipped = 0
    Up = np.empty(0)
    for Yk, Rk, sat in ((Y, R, False), (Ys, Rs, True)):
        Uc, Fc, rc = _replay(c, Yk, Rk)
        Upk, Fp, rp = _replay(prog, Yk, Rk)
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
        err = _rel(Up, U)
        detail += f"; program vs matrix reference {err:.2g} of the peak torque"
        ok = ok and err <= PROGRAM_RTOL
    return Check(f"back_to_back[{prec}]", ok, float(mismatched), 0.0, detail)


#: PIL replays at most this many samples (QEMU with semihosting I/O: ~0.15 ms per sample).
PIL_STEPS = 2000


def _check_pil(name: str, joints: list[Any], Y: np.ndarray, R: np.ndarray, root: Path) -> Check:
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


def _check_coupled(session: _Session, sc: Any) -> Check:
    """The decentralised design closed around the arm's inertia matrix along the scenario."""
    from seadesign.sim.coupling import scan, scenario_postures

    d, plant = session.setup(sc)
    res = scan(d, plant.arms[0], scenario_postures(session.spec, sc))
    return Check(
        f"coupled[{sc.name}]",
        res.stable,
        res.check.worst.real,
        0.0,
        f"linearised arm loop: {res.summary()}",
    )


def _check_closed_loop(session: _Session, sc: Any) -> Check:
    from seadesign.design.controller import discretise
    from seadesign.embedded.sil import CompiledController
    from seadesign.sim.metrics import metrics
    from seadesign.sim.simulate import simulate

    spec = session.spec
    d, plant = session.setup(sc)
    py = metrics(session.python_run(sc))
    cj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    cm = metrics(simulate(d.spec, sc, CompiledController(spec.name, cj, "float64"), plant))
    session.c_metrics[sc.name] = cm
    worst, where = 0.0, ""
    for j, m in py["joints"].items():
        a, b = m["rms_error"], cm["joints"][j]["rms_error"]
        rel = (
            abs(b - a) / max(abs(a), 1e-300)
            if math.isfinite(a) and math.isfinite(b)
            else (0.0 if (math.isnan(a) and math.isnan(b)) else math.inf)
        )
        if rel >= worst:
            worst, where = rel, j
    return Check(
        f"closed_loop[{sc.name}]",
        worst <= CLOSED_LOOP_RTOL,
        worst,
        CLOSED_LOOP_RTOL,
        f"rms error of C vs Python closed loop (worst joint {where})",
    )


#: Requirement keys and the metric each limits.
REQUIREMENTS = {
    "max_error": "max_error",
    "rms_error": "rms_error",
    "settling_time": "settling_time",
    "max_torque": "peak_torque",
    "max_saturation_time": "saturation_time",
}


def _check_requirements(session: _Session, sc: Any) -> Check:
    """The compiled controller's closed-loop metrics against the scenario's requirements."""
    m = session.c_metrics.get(sc.name)
    if m is None:
        return Check(f"requirements[{sc.name}]", False, None, None, "no closed-loop run")
    worst, worst_text, failures = -math.inf, "", []
    for req in sc.requirements:
        got = m["joints"][req["joint"]]
        for key, metric in REQUIREMENTS.items():
            if key not in req:
                continue
            value = got[metric]
            limit = req[key]
            if not math.isfinite(value):
                ratio = math.inf
            elif limit == 0.0:
                ratio = 0.0 if value == 0.0 else math.inf
            else:
                ratio = value / limit
            text = f"{req['joint']}.{key} {value:.3g} vs {req[key]:.3g}"
            if ratio > worst:
                worst, worst_text = ratio, text
            if not ratio <= 1.0:
                failures.append(text)
    return Check(
        f"requirements[{sc.name}]",
        not failures,
        worst,
        1.0,
        ("failed: " + "; ".join(failures)) if failures else f"worst {worst_text}",
    )


def junit(checks: list[Check], suite: str) -> str:
    from xml.sax.saxutils import escape, quoteattr

    fails = sum(not c.passed for c in checks)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<testsuite name={quoteattr(suite)} tests="{len(checks)}" failures="{fails}">',
    ]
    for c in checks:
        lines.append(
            f"  <testcase classname={quoteattr(suite)} name={quoteattr(c.name)} "
            f'time="{c.seconds:.3f}">'
        )
        if not c.passed:
            lines.append(
                f"    <failure message={quoteattr(c.detail[:200])}>{escape(c.detail)}</failure>"
            )
        lines.append("  </testcase>")
    lines.append("</testsuite>")
    return "\n".join(lines) + "\n"


def as_json(checks: list[Check]) -> str:
    def num(x: float | None) -> Any:
        return None if x is None or not math.isfinite(x) else x

    return (
        json.dumps(
            {
                "passed": all(c.passed for c in checks),
                "checks": [
                    {
                        "name": c.name,
                        "passed": c.passed,
                        "value": num(c.value),
                        "limit": num(c.limit),
                        "detail": c.detail,
                        "seconds": c.seconds,
                    }
                    for c in checks
                ],
            },
            indent=1,
        )
        + "\n"
    )
