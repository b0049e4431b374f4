"""The closed loop of ``simulate`` in C, for a compiled controller on a compiled plant.

``simulate``'s Python loop spends ~30 us per sample on argument marshalling around ~10 us of
arithmetic (the plant's RK4 period, the controller's step). When the controller is the
generated C (``embedded.sil``: ``native()`` gives its step, joint-flags function, state and
argument buffers) and every arm that integrates a period is one compiled template
(``plants.compiled.lifted``: ``Arm.native()``), this module runs the same samples as one C
loop (``LOOP_SOURCE``, compiled once and cached beside the plants) between the run's events
(payloads landing, progress reports), which stay in Python.

It performs the Python loop's arithmetic in the same order on the same doubles (``-O2
-ffp-contract=off``, no ``-ffast-math``): per sample ``k``

    u_k = step(y_k, R_k)          (in the controller's real type, as CompiledController.step)
    X_k, Y_k, U_k, flags_k        logged
    state = period(state, u_k)    (the drives' ring of past torques and the period's segments,
                                   sim.simulate._Drives)
    x = state[perm]; y = sensors  (quantised angles c = rint(q (1/res) + noise) res, velocities
                                   a v + (1 - a) (c - c_prev) / T or the true ones,
                                   sim.sensors.Sensors.measure)

so a run gives bit-identical results either way (``tests/test_simulate.py`` compares them).
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.cache import cache_dir
from seadesign.plants.compiled import CFLAGS, cached_library, enabled

Array = NDArray[np.float64]

LOOP_SOURCE = r"""
#include <math.h>
#include <string.h>

typedef int (*step_fn)(void *s, const void *y, const void *r, void *u);
typedef int (*flags_fn)(const void *s, int joint);
typedef int (*plant_fn)(const double **arg, double **res, const long long *as,
                        const long long *rs, long long count, const double *c);

typedef struct {
    long long n, nx, nr;
    void *step, *flags, *cstate, *fstate;
    long long f32;
    void *cy, *cr, *cu;
    long long returned;
    const double *R;
    double *X, *Y, *U;
    int *F;
    long long nseg, depth, head;
    void **seg_fn;
    const double **seg_c;
    const long long *seg_lag;
    double *history, *applied, *state, *next, *w;
    const long long *perm;
    double *x;
    const double *noise, *res, *inv_res, *a, *oma;
    const unsigned char *measured;
    double *prev, *vel;
    double T;
    long long sk;
    double *y;
} loop_t;

static int advance(loop_t *L, long long s, const double *u)
{
    static const long long zero[3] = {0, 0, 0};
    const double *arg[3];
    double *res[1];
    arg[0] = L->state;
    arg[1] = u;
    arg[2] = L->w;
    res[0] = L->next;
    if (((plant_fn)L->seg_fn[s])(arg, res, zero, zero, 1, L->seg_c[s])) return 1;
    memcpy(L->state, L->next, (size_t)L->nx * sizeof(double));
    return 0;
}

int seadesign_loop(loop_t *L, long long k0, long long k1)
{
    const long long n = L->n, m = 2 * n;
    long long k, i, s;
    for (k = k0; k < k1; ++k) {
        const double *r = L->R + k * L->nr;
        double *u = L->U + k * n;
        if (L->f32) {
            for (i = 0; i < 4 * n; ++i) ((float *)L->cy)[i] = (float)L->y[i];
            for (i = 0; i < L->nr; ++i) ((float *)L->cr)[i] = (float)r[i];
        } else {
            memcpy(L->cy, L->y, (size_t)(4 * n) * sizeof(double));
            memcpy(L->cr, r, (size_t)L->nr * sizeof(double));
        }
        L->returned = ((step_fn)L->step)(L->cstate, L->cy, L->cr, L->cu);
        for (i = 0; i < n; ++i)
            u[i] = L->f32 ? (double)((float *)L->cu)[i] : ((double *)L->cu)[i];
        for (i = 0; i < n; ++i) L->F[k * n + i] = ((flags_fn)L->flags)(L->fstate, (int)i);
        memcpy(L->X + k * 4 * n, L->x, (size_t)(4 * n) * sizeof(double));
        memcpy(L->Y + k * 4 * n, L->y, (size_t)(4 * n) * sizeof(double));
        if (L->depth == 0) {
            if (advance(L, 0, u)) return 1;
        } else {
            L->head = (L->head + 1) % L->depth;
            memcpy(L->history + L->head * n, u, (size_t)n * sizeof(double));
            for (s = 0; s < L->nseg; ++s) {
                for (i = 0; i < n; ++i) {
                    long long row = ((L->head - L->seg_lag[s * n + i]) % L->depth + L->depth)
                        % L->depth;
                    L->applied[i] = L->history[row * n + i];
                }
                if (advance(L, s, L->applied)) return 1;
            }
        }
        for (i = 0; i < 4 * n; ++i) L->x[i] = L->state[L->perm[i]];
        L->sk += 1;
        for (i = 0; i < m; ++i) {
            double c = L->x[2 * i] * L->inv_res[i], raw, v;
            c += L->noise[L->sk * m + i];
            c = rint(c);
            c *= L->res[i];
            raw = (c - L->prev[i]) / L->T;
            v = L->measured[i] ? L->x[2 * i + 1] : L->a[i] * L->vel[i] + L->oma[i] * raw;
            L->prev[i] = c;
            L->vel[i] = v;
            L->y[2 * i] = c;
            L->y[2 * i + 1] = v;
        }
    }
    return 0;
}
"""

_P = ctypes.c_void_p
_FIELDS: list[tuple[str, Any]] = (
    [(f, ctypes.c_longlong) for f in ("n", "nx", "nr")]
    + [(f, _P) for f in ("step", "flags", "cstate", "fstate")]
    + [("f32", ctypes.c_longlong)]
    + [(f, _P) for f in ("cy", "cr", "cu")]
    + [("returned", ctypes.c_longlong)]
    + [(f, _P) for f in ("R", "X", "Y", "U", "F")]
    + [(f, ctypes.c_longlong) for f in ("nseg", "depth", "head")]
    + [(f, _P) for f in ("seg_fn", "seg_c", "seg_lag")]
    + [(f, _P) for f in ("history", "applied", "state", "next", "w", "perm", "x")]
    + [(f, _P) for f in ("noise", "res", "inv_res", "a", "oma", "measured", "prev", "vel")]
    + [("T", ctypes.c_double), ("sk", ctypes.c_longlong), ("y", _P)]
)


class _Loop(ctypes.Structure):
    _fields_ = _FIELDS


#: The loop's library once loaded (None: not tried yet).
_LIBRARY: list[Any] = []


def _library() -> Any:
    """``seadesign_loop`` from the cached library, or None without a compiler."""
    if _LIBRARY:
        return _LIBRARY[0]
    fn = None
    if enabled():
        source = LOOP_SOURCE.encode()
        key = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:24]
        lib = cache_dir("plants") / f"closed_loop_{key}.so"
        if cached_library(lib, "closed_loop.c", source, CFLAGS):
            try:
                fn = ctypes.CDLL(str(lib)).seadesign_loop
                fn.restype = ctypes.c_int
                fn.argtypes = [ctypes.POINTER(_Loop), ctypes.c_longlong, ctypes.c_longlong]
            except OSError:
                fn = None
    _LIBRARY.append(fn)
    return fn


def _address(a: NDArray[Any] | None) -> int | None:
    return None if a is None or a.size == 0 else int(a.ctypes.data)


class NativeLoop:
    """The loop of module docstring over one run's arrays (all kept alive here): ``run(k0,
    k1)`` steps samples ``k0 <= k < k1``, ``sync()`` writes the loop's state back to the
    Python objects (drives, sensors, controller) so that they read as after the Python loop."""

    def __init__(self, fn: Any, ctrl: Any, drives: Any, sensors: Any, log: Any, run: Run) -> None:
        native, n = ctrl.native(), log.n
        R, state = run.R, run.state
        self.fn, self.ctrl, self.drives, self.sensors, self.log = fn, ctrl, drives, sensors, log
        seg = [a.native() for (a,) in drives.seg_arms]
        self.keep: list[Any] = [native, run, seg]
        L = _Loop(n=n, nx=state.size, nr=R.shape[1], f32=int(native.float32), T=sensors.T)
        L.sk = sensors._k
        L.step, L.flags, L.cstate, L.fstate = (
            native.step,
            native.flags,
            native.state,
            native.flags_state,
        )
        L.cy, L.cr, L.cu = (_address(b) for b in (native.y, native.r, native.u))
        L.R, L.X, L.Y, L.U, L.F = (_address(b) for b in (R, log.X, log.Y, log.U, log.flags))
        history = drives.history
        L.nseg, L.depth, L.head = len(seg), drives.depth, drives.head
        self.fns = (ctypes.c_void_p * len(seg))(*(f for f, _ in seg))
        self.cs = (ctypes.c_void_p * len(seg))(*(_address(c) for _, c in seg))
        self.lags = np.ascontiguousarray(np.concatenate(drives.lags), dtype=np.int64)
        L.seg_fn = ctypes.cast(self.fns, ctypes.c_void_p)
        L.seg_c = ctypes.cast(self.cs, ctypes.c_void_p)
        L.seg_lag = _address(self.lags)
        self.history = history
        self.applied, self.next = np.zeros(n), np.zeros(state.size)
        self.perm = np.ascontiguousarray(run.perm, dtype=np.int64)
        self.x = np.ascontiguousarray(state[self.perm])
        self.w = drives.w
        L.history, L.applied, L.state = _address(history), _address(self.applied), _address(state)
        L.next, L.w, L.perm, L.x = (_address(b) for b in (self.next, self.w, self.perm, self.x))
        self.sensor_arrays = sensors.native()
        for name, value in self.sensor_arrays.items():
            setattr(L, name, _address(value))
        self.y = np.array(run.y, dtype=np.float64)
        L.y = _address(self.y)
        self.loop = L

    def run(self, k0: int, k1: int) -> None:
        if self.fn(ctypes.byref(self.loop), k0, k1) != 0:
            raise RuntimeError("a compiled plant step failed in the closed loop")

    def run_all(
        self,
        N: int,
        events: dict[int, list[int]],
        w: Array,
        masses: Array,
        progress: Callable[[float], None] | None,
        every: int,
    ) -> None:
        """Samples ``0 <= k < N`` in stretches between the payload events (``w``, which the
        plant reads, updated in place at their samples as the Python loop does) and, with
        ``progress``, its reports every ``every`` samples; then ``sync``."""
        cuts = {0, N, *(k for k in events if k < N)}
        if progress is not None:
            cuts |= set(range(every, N, every))
        bounds = sorted(cuts)
        for k0, k1 in itertools.pairwise(bounds):
            for idx in events.get(k0, []):
                w[idx] = masses[idx]
            self.run(k0, k1)
            if progress is not None:
                progress(k0 / N)
        self.sync(N)

    def sync(self, N: int) -> None:
        """The drives', sensors' and controller's state as after ``N`` samples of the Python
        loop (what they hold that the loop advanced)."""
        L = self.loop
        self.drives.head = int(L.head)
        self.sensors._k = int(L.sk)
        self.ctrl.returned = int(L.returned)
        if N:
            self.ctrl.flags[:] = self.log.flags[N - 1]


@dataclass(frozen=True)
class Run:
    """A run's arrays the loop starts from: the references ``R`` (N, 5n), the plant state (which
    the loop advances in place), the permutation to ``[qJ, qJ', qm, qm']`` per joint and the
    first measurement ``y``."""

    R: Array
    state: Array
    perm: NDArray[np.intp]
    y: Array


def native_loop(
    controller: Any, drives: Any, sensors: Any, log: Any, run: Run
) -> NativeLoop | None:
    """The C loop for this run, or None where it does not apply (a Python controller or one
    with estimates or internals to log, a plant of several arms or without compiled
    templates, no compiler)."""
    if not hasattr(controller, "native") or log.E is not None or hasattr(controller, "internals"):
        return None
    step = controller.native()
    if step.y.size != 4 * log.n or step.r.size != run.R.shape[1]:
        return None  # arguments of another shape than the loop's y (4n) and reference rows
    if not drives.single or any(
        not hasattr(a, "native") or a.native() is None for (a,) in drives.seg_arms
    ):
        return None
    fn = _library()
    if fn is None:
        return None
    return NativeLoop(fn, controller, drives, sensors, log, run)
