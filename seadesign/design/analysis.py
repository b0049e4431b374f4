"""Frequency-domain analysis of the continuous nominal closed loop.

The loop is the nominal plant of Eq. (7), the two-channel DOb (``observer.stacked``), the force
reference generator where present, and the law of ``law.py``. Two views:

* the loop broken at the plant input, ``L(s) = -C(s) P(s)``, where ``C`` maps the measured state
  to the commanded torque (the observer is fed the commanded torque, as in the implementation):
  gain, phase and delay margins (the delay margin is the smallest ``PM / w_c`` over all gain
  crossovers);
* the closed loop from the reference to the link angle (position) or spring torque (force, with
  the link held still) with the reference's derivatives *not* fed forward: the feedback
  bandwidth. With the derivatives fed
  forward the nominal transfer is exactly 1 (the error system is not excited), so that is the
  number a user would otherwise misread.

The numbers are python-control's (``series``, ``stability_margins``, ``frequency_response``,
without slycot), computed with numpy alone by the same operations in the same order, so that they
are the same bits (tests/test_analysis.py compares them) without importing python-control, which
brings scipy.signal and matplotlib.pyplot (~0.4 s) to the command's critical path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from seadesign.design.law import ControlLaw, continuous_controller
from seadesign.design.model import JointModel
from seadesign.design.observer import StackedObserver
from seadesign.spec.spec import Mode

if TYPE_CHECKING:
    import control

Array = NDArray[np.float64]

#: Frequencies (rad/s) of the Bode plots and of the bandwidth search: from well below the decay
#: rate to well above the fastest pole.
BODE_POINTS = 600
#: The -3 dB bandwidth is where |T| first falls below |T(0)| / sqrt(2).
BANDWIDTH_DROP = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class StateSpaceData:
    """(A, B, C, D) of a continuous LTI system; plain arrays, so designs pickle and compare."""

    A: Array
    B: Array
    C: Array
    D: Array

    def system(self) -> control.StateSpace:
        import control

        return control.ss(self.A, self.B, self.C, self.D)


@dataclass(frozen=True)
class LoopModels:
    """The continuous systems the analysis is done on."""

    loop: StateSpaceData  # L(s) = -C(s) P(s), SISO
    closed: StateSpaceData  # r0 -> controlled output, derivatives of r not fed forward
    closed_poles: tuple[complex, ...]


@dataclass(frozen=True)
class Margins:
    """Robustness of the loop at the plant input and the feedback bandwidth.

    The DOb makes the loop gain very large at low frequency, so the loop is typically
    conditionally stable: besides the usual (upper) gain margin there is a gain-reduction margin,
    the factor by which the loop gain may *drop* before instability (negative dB).
    """

    gain_margin_db: float  # upper; inf when no phase crossover has |L| < 1
    gain_margin_frequency: float  # rad/s (nan if none)
    gain_reduction_margin_db: float  # lower, <= 0; -inf when no phase crossover has |L| > 1
    gain_reduction_frequency: float
    phase_margin_deg: float
    gain_crossover: float  # rad/s
    delay_margin: float  # s
    stability_margin: float  # min |1 + L(jw)| on the analysis grid
    bandwidth: float  # rad/s, feedback bandwidth (see module doc)
    bandwidth_output: str


def loop_models(model: JointModel, obs: StackedObserver, law: ControlLaw) -> LoopModels:
    """Build the loop transfer at the plant input and the closed loop (nominal, continuous)."""
    A, b = model.A, model.b
    ng = law.n_generator
    # Controller states q = [z, g]; u_c = Cq q + Dx x (r = 0 for the loop).
    cc = continuous_controller(law, obs.Az, obs.Bzx, obs.Bzu, obs.Lx)
    Ac, Bc, Cq, Dx = cc.Ac, cc.Bc, cc.Cq, cc.Dx
    loop = _negated_series(
        StateSpaceData(*_ss(A, b[:, None], np.eye(4), np.zeros((4, 1)))),
        StateSpaceData(*_ss(Ac, Bc, Cq, Dx)),
    )
    # Closed loop, states [x, q]; input r0 only; output qm or tau_s.
    Br = (
        np.concatenate([b * law.Fr[0], obs.Bzu * law.Fr[0], law.Bgr[:, 0]])
        if ng
        else np.concatenate([b * law.Fr[0], obs.Bzu * law.Fr[0]])
    )
    Acl = np.block([[A + np.outer(b, Dx), b[:, None] @ Cq], [Bc, Ac]])
    if law.mode is Mode.POSITION:
        out = np.concatenate([np.eye(4)[2], np.zeros(6 + ng)])
    else:
        k = model.parameters.stiffness
        out = np.concatenate([k * np.array([1.0, 0.0, -1.0, 0.0]), np.zeros(6 + ng)])
    poles = np.linalg.eigvals(Acl)
    if law.mode is Mode.POSITION:
        closed = StateSpaceData(Acl, Br[:, None], out[None, :], np.zeros((1, 1)))
    else:
        closed = _locked_link_loop(model, law, Cq, Dx, Ac, Bc, obs, ng)
    return LoopModels(
        loop=loop,
        closed=closed,
        closed_poles=tuple(complex(p) for p in sorted(poles, key=lambda z: (z.real, z.imag))),
    )


def _locked_link_loop(
    model: JointModel,
    law: ControlLaw,
    Cq: Array,
    Dx: Array,
    Ac: Array,
    Bc: Array,
    obs: StackedObserver,
    ng: int,
) -> StateSpaceData:
    """tau_ref -> tau_s with the link held still (qm = 0): the usual torque-control bandwidth.

    In free space a regularised force joint has no static spring torque (nothing to push
    against), so its free-space bandwidth is not meaningful; an SEA's torque bandwidth is
    measured against a locked output, as in the open SEA benchmark.
    """
    A, b = model.A, model.b
    E = np.eye(4)[:, :2]  # x = [qJ, qJ', 0, 0]
    Al, bl = A[:2, :2], b[:2]
    Acl = np.block([[Al + np.outer(bl, Dx[0] @ E), bl[:, None] @ Cq], [Bc @ E, Ac]])
    Br = np.concatenate([bl * law.Fr[0], obs.Bzu * law.Fr[0], law.Bgr[:, 0]])
    k = model.parameters.stiffness
    out = np.concatenate([[k, 0.0], np.zeros(6 + ng)])
    return StateSpaceData(Acl, Br[:, None], out[None, :], np.zeros((1, 1)))


def frequency_grid(low: float, high: float) -> Array:
    return np.geomspace(low, high, BODE_POINTS)


def _ss(*mats: Array) -> tuple[Array, ...]:
    """The matrices as ``control.ss`` stores them (float copies)."""
    out = tuple(np.array(m, dtype=float) for m in mats)
    assert all(m.ndim == 2 for m in out)
    return out


def _negated_series(p: StateSpaceData, c: StateSpaceData) -> StateSpaceData:
    """``-control.series(p, c)``, i.e. ``-(c * p)`` as python-control's ``StateSpace`` builds it."""
    A = np.concatenate(
        (
            np.concatenate((p.A, np.zeros((p.A.shape[0], c.A.shape[1]))), axis=1),
            np.concatenate((c.B @ p.C, c.A), axis=1),
        ),
        axis=0,
    )
    B = np.concatenate((p.B, c.B @ p.D), axis=0)
    C = np.concatenate((c.D @ p.C, c.C), axis=1)
    D = c.D @ p.D
    return StateSpaceData(*_ss(A, B, -C, -D))


def _response(sys: StateSpaceData, w: Array) -> Array:
    """``control.frequency_response(sys, w)`` of a SISO system: ``C (jw I - A)^-1 B + D``.

    python-control without slycot solves one linear system per frequency with numpy; the same
    LAPACK solve runs here on the stack of them (numpy's solve is a gufunc: one call per matrix).
    """
    A, B, C, D = _ss(sys.A, sys.B, sys.C, sys.D)
    n = A.shape[0]
    s = 1j * np.sort(np.array(w, ndmin=1))
    if n < 2 or B.shape[1] != 1 or C.shape[0] != 1:  # python-control's special cases
        return _control_response(sys, w)
    x = np.linalg.solve(s[:, None, None] * np.eye(n) - A, B)
    return np.asarray((C @ x + D)[:, 0, 0], dtype=complex)


def _control_response(sys: StateSpaceData, w: Array) -> Array:
    import control

    resp = control.frequency_response(sys.system(), w)
    return np.asarray(resp.complex, dtype=complex).reshape(-1)


def _transfer_function(sys: StateSpaceData) -> tuple[Array, Array]:
    """num, den of a SISO system as python-control converts it (``scipy.signal.ss2tf``, then
    leading zeros dropped)."""
    A, B, C, D = _ss(sys.A, sys.B, sys.C, sys.D)
    den = np.poly(A)
    num = np.empty((1, A.shape[0] + 1))
    num[0] = np.poly(A - np.dot(B[:, 0:1], np.atleast_2d(C[0, :]))) + (D[0, 0:1] - 1) * den
    return _trim(num[0]), _trim(np.asarray(den, dtype=float))


def _trim(p: Array) -> Array:
    nz = [k for k in range(p.size) if p[k]]
    return p[nz[0] :] if nz else np.zeros(1)


def _crossings(sys: StateSpaceData) -> tuple[Array, Array, Array, Array]:
    """gm, pm, wpc, wgc of ``control.stability_margins(sys, returnall=True)`` (polynomial
    method of a continuous system), by the same numpy operations."""
    num, den = _transfer_function(sys)
    num_iw = (1j) ** np.arange(len(num) - 1, -1, -1) * num
    den_iw = (1j) ** np.arange(len(den) - 1, -1, -1) * den
    # phase crossings: Im(L(jw)) = 0
    test_w: Array = np.polysub(
        np.polymul(num_iw.imag, den_iw.real), np.polymul(num_iw.real, den_iw.imag)
    )
    w_180 = np.roots(test_w)
    w_180 = np.real(w_180[np.isreal(w_180)])
    w_180 = w_180[w_180 >= 0.0]
    # gain crossings: |num|^2 - |den|^2 = 0
    sqr = [np.real(np.polymul(p, p.conj())) for p in (num_iw, den_iw)]
    wc = np.roots(np.polysub(sqr[0], sqr[1]))
    wc = np.real(wc[np.isreal(wc)])
    wc = wc[wc > 0.0]
    with np.errstate(all="ignore"):  # a pole on the axis gives inf or nan, as in python-control
        r180 = _tf_at(num, den, 1j * w_180)
        rc = _tf_at(num, den, 1j * wc)
        w_180, r180 = w_180[r180 <= 0.0], r180[r180 <= 0.0]
    idx = np.argsort(w_180)
    w_180, r180 = w_180[idx], r180[idx]
    idx = np.argsort(wc)
    wc, rc = wc[idx], rc[idx]
    with np.errstate(all="ignore"):
        gm = 1.0 / np.abs(r180)
    pm = np.remainder(np.angle(rc, deg=True), 360.0) - 180.0
    return gm, pm, w_180, wc


def _tf_at(num: Array, den: Array, x: Array) -> Array:
    z = np.atleast_1d(x).astype(complex, copy=False)
    out: Array = np.polyval(num, z) / np.polyval(den, z)
    return out


@dataclass(frozen=True)
class BodeData:
    """Frequency responses on the analysis grid: the loop L and the closed loop T."""

    w: Array
    L: Array
    T: Array


def margins(models: LoopModels, mode: Mode, low: float, high: float) -> Margins:
    """Margins of ``L`` (python-control's crossings) and the closed loop's feedback bandwidth."""
    return analyse(models, mode, low, high)[0]


def analyse(models: LoopModels, mode: Mode, low: float, high: float) -> tuple[Margins, BodeData]:
    """``margins`` and the frequency responses they were computed from (what the plots show)."""
    loop, closed = models.loop, models.closed
    gm, pm, wpc, wgc = _crossings(loop)
    gm, pm = np.atleast_1d(gm).astype(float), np.atleast_1d(pm).astype(float)
    wpc, wgc = np.atleast_1d(wpc).astype(float), np.atleast_1d(wgc).astype(float)
    up = [(g, w) for g, w in zip(gm, wpc, strict=True) if g > 1.0]
    down = [(g, w) for g, w in zip(gm, wpc, strict=True) if 0.0 < g < 1.0]
    gm_up, w_up = min(up, default=(math.inf, math.nan))
    gm_down, w_down = max(down, default=(0.0, math.nan))
    if pm.size:
        j = int(np.argmin(pm))
        pm_deg, w_c = float(pm[j]), float(wgc[j])
        delay = min(
            (math.radians(p % 360.0) / w for p, w in zip(pm, wgc, strict=True) if w > 0),
            default=math.inf,
        )
    else:
        pm_deg, w_c, delay = math.inf, math.nan, math.inf
    w = frequency_grid(low, high)
    L_w, T_w = _response(loop, w), _response(closed, w)
    sm = float(np.min(np.abs(1.0 + L_w)))
    T = np.abs(T_w)
    t0 = T[0]
    below = np.nonzero(t0 * BANDWIDTH_DROP > T)[0]
    bw = math.inf
    if below.size:
        k = int(below[0])
        bw = float(w[0])
        if k > 0:  # interpolate the crossing in log-log coordinates
            x0, x1 = math.log(w[k - 1]), math.log(w[k])
            y0, y1 = math.log(T[k - 1]), math.log(T[k])
            yt = math.log(t0 * BANDWIDTH_DROP)
            bw = math.exp(x0 + (yt - y0) * (x1 - x0) / (y1 - y0))
    mg = Margins(
        gain_margin_db=20 * math.log10(gm_up) if math.isfinite(gm_up) else math.inf,
        gain_margin_frequency=float(w_up),
        gain_reduction_margin_db=20 * math.log10(gm_down) if gm_down > 0 else -math.inf,
        gain_reduction_frequency=float(w_down),
        phase_margin_deg=pm_deg,
        gain_crossover=w_c,
        delay_margin=float(delay),
        stability_margin=sm,
        bandwidth=bw,
        bandwidth_output="link angle" if mode is Mode.POSITION else "spring torque",
    )
    return mg, BodeData(w=w, L=L_w, T=T_w)


def bode_data(models: LoopModels, low: float, high: float) -> dict[str, Array]:
    """Frequency responses for the plots: loop L and closed loop T."""
    w = frequency_grid(low, high)
    return {
        "w": w,
        "L": _response(models.loop, w),
        "T": _response(models.closed, w),
    }
