"""Optional native compilation of the plant's step Function, cached on disk.

CasADi's SX virtual machine evaluates the arm's RK4 period in ~11 us (n = 3, 4 substeps); the
same Function generated as C and compiled with ``-O2`` runs in ~3.5 us. Compiling costs ~1.4 s,
so the shared library is cached under ``seadesign.cache.cache_dir("plants")``,
keyed by the SHA-256 of the generated source and the compiler command: the same plant never
compiles twice, and a changed plant can never load a stale library. No ``-ffast-math`` and
``-ffp-contract=off``: the compiled step performs the same IEEE operations as the VM.

Set ``SEADESIGN_COMPILE=0`` to disable (or when no C compiler is found it is skipped).

**Lifted constants** (``lifted``): the generated C of an SX Function sets every number it uses
in a statement of its own, ``aNNN=<17 significant digits>;``. Two plants that differ only in
their parameter values (the samples of a sweep) therefore generate the same text once those
statements read ``aNNN=arg[n_in][i];`` instead: one *template*, compiled once (cached like
above, keyed by the template), its numbers passed at run time. The values are parsed back
exactly (17 significant digits round-trip a double; C's literal and Python's ``float`` both
round correctly) and gcc without ``-ffast-math`` folds no constant in a way that changes a
result, so the template computes bit for bit what the literal source, and the VM, computes
(``tests/test_compiled.py`` checks both). A number printed in another form stays in the
text, and so in the template's key.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.cache import cache_dir
from seadesign.plants.parameters import ArmParameters
from seadesign.plants.symbolic import ArmSymbolic, build_arm

CFLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")


def enabled() -> bool:
    return os.environ.get("SEADESIGN_COMPILE", "1") != "0" and shutil.which("cc") is not None


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as a compiled external Function (cached), or ``f`` itself if that is not possible."""
    if not enabled():
        return f
    name = f"{f.name()}.c"
    source = generated_source(f)
    key = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:24]
    lib = cache_dir("plants") / f"{f.name()}_{key}.so"
    if not cached_library(lib, name, source, CFLAGS):
        return f
    try:
        return ca.external(f.name(), str(lib))
    except RuntimeError:
        return f


def generated_source(f: ca.Function) -> bytes:
    """CasADi's C of ``f`` (no header), as ``compiled`` builds it."""
    name = f"{f.name()}.c"
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(name, {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        return Path(tmp, name).read_bytes()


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


#: A statement of CasADi's generated SX code that sets a work variable to a number (``%.16e``,
#: or ``1.`` for an integer).
_CONSTANT = re.compile(rb"^(  a\d+=)(-?\d+\.\d*(?:e[+-]\d+)?);$", re.M)
#: The generated body of an SX Function: from its signature to the closing brace.
_BODY = re.compile(rb"^static int casadi_f0\(.*?^}$", re.M | re.S)

_WRAPPER = """
/* seadesign: f0 at `count` points, arguments and results `stride` apart (in doubles), with the
   lifted numbers `c` as its last argument. */
CASADI_SYMBOL_EXPORT int seadesign_points(const casadi_real** arg, casadi_real** res,
    const long long* arg_stride, const long long* res_stride, long long count,
    const casadi_real* c) {
  const casadi_real* a[%(n_arg)d];
  casadi_real* r[%(n_res)d];
  long long k;
  int i;
  for (k = 0; k < count; ++k) {
    for (i = 0; i < %(n_in)d; ++i) a[i] = arg[i] ? arg[i] + k * arg_stride[i] : 0;
    a[%(n_in)d] = c;
    for (i = 0; i < %(n_out)d; ++i) r[i] = res[i] ? res[i] + k * res_stride[i] : 0;
    if (casadi_f0(a, r, 0, 0, 0)) return 1;
  }
  return 0;
}
"""


def _template(f: ca.Function) -> tuple[bytes, NDArray[np.float64]] | None:
    """``f``'s generated C with its numbers read from the extra argument ``n_in``, and those
    numbers (module docstring); None where that is not the whole story (a body that is not one
    ``casadi_f0``, or one that uses the work arrays). Numbers in another form (``casadi_inf``,
    the ``2.`` of ``(2.*a1)``) stay in the text, so in the template's key: it is shared only
    by Functions that have them too."""
    if not f.is_a("SXFunction"):
        return None
    source = generated_source(f)
    bodies = _BODY.findall(source)
    if len(bodies) != 1 or re.search(rb"\bi?w\[", bodies[0]):
        return None  # not one body, or one that uses the work arrays the template passes as 0
    values: list[float] = []
    slot = f"arg[{f.n_in()}]".encode()

    def lift(m: re.Match[bytes]) -> bytes:
        values.append(float(m.group(2)))
        return m.group(1) + slot + b"[%d];" % (len(values) - 1)

    body = _CONSTANT.sub(lift, bodies[0])
    wrapper = _WRAPPER % {
        "n_in": f.n_in(),
        "n_out": f.n_out(),
        "n_arg": f.n_in() + 1,
        "n_res": max(1, f.n_out()),
    }
    source = source.replace(bodies[0], body) + wrapper.encode()
    return source, np.array(values, dtype=np.float64)


class Lifted:
    """A compiled template of an SX Function with its numbers (``lifted``): ``bind`` gives a
    call over preallocated float64 arrays."""

    def __init__(self, f: ca.Function, library: ctypes.CDLL, constants: NDArray[np.float64]):
        self.n_in, self.n_out = f.n_in(), f.n_out()
        self.nnz_in = [f.nnz_in(i) for i in range(self.n_in)]
        self.nnz_out = [f.nnz_out(i) for i in range(self.n_out)]
        self.constants = constants
        self._fn = library.seadesign_points
        self._fn.restype = ctypes.c_int

    def rows(self, inputs: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
        """The Function at every row of ``inputs`` (each (N, its entries)): its outputs, (N,
        their entries) each, a matrix's entries column by column as CasADi stores them."""
        count = inputs[0].shape[0]
        outputs = [np.empty((count, nnz)) for nnz in self.nnz_out]
        args = [np.ascontiguousarray(a, dtype=np.float64) for a in inputs]
        if self.bind(args, outputs)() != 0:
            raise RuntimeError("a compiled template failed")
        return outputs

    @property
    def address(self) -> int:
        """Where ``seadesign_points`` is (for a compiled caller; the constants are its last
        argument)."""
        return int(ctypes.cast(self._fn, ctypes.c_void_p).value or 0)

    def bind(
        self, inputs: Sequence[NDArray[np.float64]], outputs: Sequence[NDArray[np.float64]]
    ) -> Callable[[], int]:
        """A call evaluating the Function at every point of ``inputs`` into ``outputs``: each a
        C-contiguous float64 array of ``count`` rows of that argument's entries (or of just
        them, ``count`` = 1); the call returns non-zero on failure and keeps the arrays alive
        (it holds raw pointers into them)."""
        arrays = [*inputs, *outputs]
        sizes = [*self.nnz_in, *self.nnz_out]
        if len(inputs) != self.n_in or len(outputs) != self.n_out:
            raise ValueError(f"{self.n_in} inputs and {self.n_out} outputs expected")
        counts = set()
        for a, nnz in zip(arrays, sizes, strict=True):
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("arguments must be C-contiguous float64 arrays")
            if nnz:
                if a.size % nnz:
                    raise ValueError(f"an argument of {a.size} entries for rows of {nnz}")
                counts.add(a.size // nnz)
        if len(counts) > 1:
            raise ValueError(f"arguments of different point counts: {sorted(counts)}")
        count = counts.pop() if counts else 1
        P = ctypes.POINTER(ctypes.c_double)

        def pointers(group: Sequence[NDArray[np.float64]]) -> ctypes.Array[Any]:
            return (P * max(1, len(group)))(*(a.ctypes.data_as(P) for a in group))

        stride = ctypes.c_longlong * max(1, len(sizes))
        keep = (
            pointers(inputs),
            pointers(outputs),
            stride(*self.nnz_in),
            stride(*self.nnz_out),
            self.constants.ctypes.data_as(P),
        )
        call = functools.partial(
            self._fn, keep[0], keep[1], keep[2], keep[3], ctypes.c_longlong(count), keep[4]
        )
        call.keep = (keep, arrays, self.constants)  # type: ignore[attr-defined]
        return call


#: Template libraries loaded by this process, by path.
_LOADED: dict[Path, ctypes.CDLL] = {}


def lifted(f: ca.Function) -> Lifted | None:
    """``f`` as its compiled template and numbers (module docstring), or None where that is not
    possible (compilation disabled or failing, a source the template does not cover)."""
    if not enabled():
        return None
    made = _template(f)
    if made is None:
        return None
    source, constants = made
    name = f"{f.name()}_lifted.c"
    key = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:24]
    lib = cache_dir("plants") / f"{f.name()}_lifted_{key}.so"
    if lib not in _LOADED:
        if not cached_library(lib, name, source, CFLAGS):
            return None
        try:
            _LOADED[lib] = ctypes.CDLL(str(lib))
        except OSError:
            return None
    return Lifted(f, _LOADED[lib], constants)


@functools.lru_cache(maxsize=16)
def _kinematics(params: ArmParameters) -> Lifted | None:
    """The arm's kinematics Function as its compiled template (cached per parameter set)."""
    return lifted(build_arm(params).kinematics)


def points_along(params: ArmParameters, qm: NDArray[np.float64]) -> NDArray[np.float64]:
    """Base, joints and tip in the plane at every row of the link angles ``qm`` (N, n): (N,
    n + 1, 2), from ``build_arm(params).kinematics`` (its compiled template where there is one:
    the same arithmetic as CasADi's VM, ~100x faster over a 10 s run)."""
    N, n = qm.shape
    fn = _kinematics(params)
    if fn is None:
        flat = np.array(build_arm(params).kinematics.map(N)(qm.T)[0])  # (n+1, 2N)
        return np.asarray(flat.reshape(n + 1, N, 2).transpose(1, 0, 2), dtype=np.float64)
    return np.asarray(fn.rows([qm])[0].reshape(N, 2, n + 1).transpose(0, 2, 1), dtype=np.float64)
