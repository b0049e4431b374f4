"""Optional native compilation of the plant's step Function, cached on disk.

CasADi's SX virtual machine evaluates the arm's RK4 period in ~11 us (n = 3, 4 substeps); the
same Function generated as C and compiled with ``-O2`` runs in ~3.5 us. Compiling costs ~1.4 s,
so the shared library is cached under ``seadesign.cache.cache_dir("plants")``,
keyed by the SHA-256 of the generated source and the compiler command: the same plant never
compiles twice, and a changed plant can never load a stale library. No ``-ffast-math`` and
``-ffp-contract=off``: the compiled step performs the same IEEE operations as the VM.

Set ``SEADESIGN_COMPILE=0`` to disable (or when no C compiler is found it is skipped).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from seadesign.cache import cache_dir
from seadesign.plants.symbolic import ArmSymbolic

CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")


def enabled() -> bool:
    return os.environ.get("SEADESIGN_COMPILE", "1") != "0" and shutil.which("cc") is not None


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as a compiled external Function (cached), or ``f`` itself if that is not possible."""
    if not enabled():
        return f
    with tempfile.TemporaryDirectory() as tmp:
        name = f"{f.name()}.c"
        gen = ca.CodeGenerator(name, {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        source = Path(tmp, name).read_bytes()
    key = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:24]
    lib = cache_dir("plants") / f"{f.name()}_{key}.so"
    if not cached_library(lib, name, source, CFLAGS):
        return f
    try:
        return ca.external(f.name(), str(lib))
    except RuntimeError:
        return f


def cached_library(
    lib: Path, name: str, source: bytes, flags: Sequence[str], libs: Sequence[str] = ("-lm",)
) -> bool:
    """Compile the C ``source`` (file ``name``) to the shared library ``lib`` with ``cc
    flags... -o lib libs...`` unless ``lib`` exists (the caller keys its path by the source and
    the command); False if the compiler fails or the cache cannot be written (the caller then
    falls back to its uncompiled path). The library is built in a temporary directory next to
    ``lib`` and moved into place atomically, so concurrent builders agree."""
    if lib.exists():
        return True
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as build:
            src = Path(build, name)
            src.write_bytes(source)
            out = Path(build, lib.name)
            subprocess.run(
                ["cc", *flags, str(src), "-o", str(out), *libs],
                check=True,
                capture_output=True,
                timeout=120,
            )
            os.replace(out, lib)
    except (OSError, subprocess.SubprocessError):
        return False
    return True


def rk4_step(sym: ArmSymbolic, dt: float, substeps: int) -> ca.Function:
    """``step(x, u, w) -> x(t + dt)``: ``substeps`` classical RK4 steps of ``dt / substeps``
    with ``u`` and ``w`` held constant (zero-order hold), expanded into one SX Function."""
    n, P = sym.n, sym.n_payloads
    x0, u, w = ca.SX.sym("x", 5 * n), ca.SX.sym("u", n), ca.SX.sym("w", P)
    h = dt / substeps
    x = x0
    for _ in range(substeps):
        k1 = sym.ode(x, u, w)
        k2 = sym.ode(x + 0.5 * h * k1, u, w)
        k3 = sym.ode(x + 0.5 * h * k2, u, w)
        k4 = sym.ode(x + h * k3, u, w)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("arm_step", [x0, u, w], [x], ["x", "u", "w"], ["x_next"])
