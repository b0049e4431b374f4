"""The tuning family of the baselines and its evaluation on the nominal plant, by exact
polynomial arithmetic (``tuning.BaselineTuning``, steps 1-4): the gains at a design frequency
``W`` and derivative weight ``alpha``, the characteristic roots, the gain crossovers as the real
roots of ``|N(jw)|^2 - |D(jw)|^2`` in ``w^2``, the phase and delay margins and the feedback
bandwidth, and whether a gain set is admissible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.polynomial.polynomial as npoly
from numpy.typing import NDArray

from seadesign.design.analysis import BANDWIDTH_DROP
from seadesign.design.pipeline import JointDesign
from seadesign.spec.spec import Mode

Array = NDArray[np.float64]
Kind = Literal["pid", "dob-pd"]

#: Admissible loops keep at least this phase margin at the plant input (the smallest over all
#: gain crossovers, as ``analysis.margins`` reports it).
MIN_PHASE_MARGIN_DEG = 30.0
#: ... and at least this delay margin, in sample times. The continuous tuning must not pick a
#: loop the sampled implementation cannot carry: the hold alone delays by T/2, and the proposed
#: bench designs have 1.1-1.3 T. Without it the force-mode PD's tuning (whose static gain only
#: grows with the gain) would take the largest gain scanned, crossing over near Nyquist.
MIN_DELAY_MARGIN_SAMPLES = 1.0
#: A closed-loop pole with Re > -STABILITY_TOL * omega_s (omega_s: the joint's spring resonance)
#: counts as unstable: roots of the scaled characteristic polynomial are good to ~1e-12.
STABILITY_TOL = 1e-9
#: A root x = omega^2 of the crossing polynomial counts as real if |Im x| <= this * |x|: simple
#: real roots come out with ~1e-12, a double one (a resonance peak just touching 0 dB) splits
#: into a pair ~sqrt(eps) = 1e-8 off the axis, which must still count as a crossing.
REAL_ROOT_TOL = 1e-7


def _mul(a: Array | list[float], b: Array | list[float]) -> Array:
    """Product of two polynomials (coefficient arrays, lowest power first)."""
    return np.asarray(np.convolve(a, b), dtype=np.float64)


def _add(a: Array, b: Array) -> Array:
    out = np.zeros(max(a.size, b.size))
    out[: a.size] += a
    out[: b.size] += b
    return out


def _roots(p: Array) -> NDArray[np.complex128]:
    """Roots of a polynomial given lowest power first."""
    return np.asarray(np.roots(p[::-1]), dtype=np.complex128)


@dataclass(frozen=True)
class NominalPlant:
    """``P = num / den`` (coefficients lowest power first) and the design model of the family."""

    num: Array
    den: Array
    a2: float
    a1: float
    a0: float
    c: float
    scale: float  # rad/s, the free joint's spring resonance sqrt(k (J + m) / (J m))


def nominal_plant(jd: JointDesign) -> NominalPlant:
    """The joint's nominal plant from ``u`` to its controlled output and the design model of the
    family (``tuning.BaselineTuning``, 1. and 2.)."""
    J, bJ, k, m, bm = jd.model.parameters.as_tuple()
    delta1 = np.array([k * (bJ + bm), k * (J + m) + bJ * bm, J * bm + bJ * m, J * m])
    scale = math.sqrt(k * (J + m) / (J * m))
    if jd.spec.mode is Mode.POSITION:
        den = _mul([0.0, 1.0], delta1)
        return NominalPlant(np.array([k]), den, J + m, bJ + bm, 0.0, 1.0, scale)
    return NominalPlant(np.array([k * bm, k * m]), delta1, J, bJ, k, k, scale)


def _gains(kind: Kind, plant: NominalPlant, W: float, alpha: float) -> tuple[float, float, float]:
    """(Kp, Ki, Kd) of the family at design frequency W and derivative weight alpha."""
    a2, a1, a0, c = plant.a2, plant.a1, plant.a0, plant.c
    if kind == "pid":
        kp, ki, kd = (3 * a2 * W**2 - a0) / c, a2 * W**3 / c, (3 * a2 * W - a1) / c
    else:
        kp, ki, kd = (a2 * W**2 - a0) / c, 0.0, (2 * a2 * W - a1) / c
    return max(kp, 0.0), max(ki, 0.0), alpha * max(kd, 0.0)


@dataclass(frozen=True)
class GainPoint:
    """One gain set evaluated on the nominal plant."""

    W: float
    alpha: float
    gains: tuple[float, float, float]
    stable: bool
    phase_margin: float
    delay_margin: float
    bandwidth: float
    static_gain: float

    def admissible(self, sample_time: float) -> bool:
        return (
            self.stable
            and self.phase_margin >= MIN_PHASE_MARGIN_DEG
            and self.delay_margin >= MIN_DELAY_MARGIN_SAMPLES * sample_time
        )

    def rank(self) -> tuple[float, float, float]:
        """Order of preference when the target is out of reach."""
        return (self.bandwidth, self.static_gain, self.phase_margin)


@dataclass(frozen=True)
class _Polys:
    loop_num: Array
    loop_den: Array
    char: Array
    t_num: Array


def _polys(kind: Kind, plant: NominalPlant, g: float, gains: tuple[float, float, float]) -> _Polys:
    """Loop at the plant input, characteristic polynomial and numerator of T
    (``tuning.BaselineTuning``, 3. and 4.)."""
    kp, ki, kd = gains
    if kind == "pid":
        nc, dc, nr = np.array([ki, kp, kd]), np.array([0.0, 1.0]), np.array([ki, kp])
    else:
        nc, dc, nr = np.array([kp, kd]), np.array([1.0]), np.array([kp])
    nl, dl = _mul(nc, plant.num), _mul(dc, plant.den)
    char = _add(dl, nl)
    if kind == "dob-pd":
        nl, dl = _add(g * dl, _mul([g, 1.0], nl)), _mul([0.0, 1.0], dl)
    return _Polys(nl, dl, char, _mul(nr, plant.num))


def _scaled(p: Array, scale: float) -> Array:
    """Coefficients of p(scale * s)."""
    return np.asarray(p * scale ** np.arange(p.size), dtype=np.float64)


def _magnitude_squared(p: Array) -> Array:
    """Coefficients in x = w^2 of |p(j w)|^2 (p real, lowest power first)."""
    pj = p * (1j) ** np.arange(p.size)
    sq = np.convolve(pj, np.conj(pj)).real
    return np.asarray(sq[::2], dtype=np.float64)


def _crossovers(num: Array, den: Array, scale: float) -> Array:
    """Frequencies w > 0 with |num(jw)| = |den(jw)|, from the real roots of a polynomial in w^2."""
    q = _add(_magnitude_squared(_scaled(num, scale)), -_magnitude_squared(_scaled(den, scale)))
    q = np.trim_zeros(q / np.max(np.abs(q)), "b")
    if q.size < 2:
        return np.zeros(0)
    x = _roots(q)
    real = x[(np.abs(x.imag) <= REAL_ROOT_TOL * np.abs(x)) & (x.real > 0)].real
    return np.asarray(np.sort(np.sqrt(real)) * scale, dtype=np.float64)


def _phase_and_delay(num: Array, den: Array, scale: float) -> tuple[float, float, float]:
    """(smallest phase margin in degrees, its crossover, delay margin) as ``analysis`` does."""
    wc = _crossovers(num, den, scale)
    if wc.size == 0:
        return math.inf, math.nan, math.inf
    L = npoly.polyval(1j * wc, num) / npoly.polyval(1j * wc, den)
    pm = np.remainder(np.angle(L, deg=True), 360.0) - 180.0
    delay = float(np.min(np.radians(np.remainder(pm, 360.0)) / wc))
    j = int(np.argmin(pm))
    return float(pm[j]), float(wc[j]), delay


def bandwidth_of(magnitude: Array, w: Array, static_gain: float) -> float:
    """First frequency where ``magnitude`` falls below BANDWIDTH_DROP
    (``tuning.BaselineTuning``, 4.)."""
    drop = BANDWIDTH_DROP
    if static_gain < drop or magnitude[0] < drop:
        return 0.0
    below = np.nonzero(magnitude < drop)[0]
    if not below.size:
        return math.inf
    k = int(below[0])
    x0, x1 = math.log(w[k - 1]), math.log(w[k])
    y0, y1 = math.log(magnitude[k - 1]), math.log(magnitude[k])
    return math.exp(x0 + (math.log(drop) - y0) * (x1 - x0) / (y1 - y0))


def _evaluate(
    kind: Kind, plant: NominalPlant, g: float, W: float, alpha: float, w: Array
) -> GainPoint:
    gains = _gains(kind, plant, W, alpha)
    p = _polys(kind, plant, g, gains)
    roots = _roots(_scaled(p.char, plant.scale))
    stable = bool(np.all(roots.real < -STABILITY_TOL))
    static = float(abs(p.t_num[0] / p.char[0])) if p.char[0] != 0.0 else math.inf
    if not stable:
        return GainPoint(W, alpha, gains, False, -math.inf, 0.0, 0.0, static)
    pm, _, delay = _phase_and_delay(p.loop_num, p.loop_den, plant.scale)
    T = np.abs(npoly.polyval(1j * w, p.t_num) / npoly.polyval(1j * w, p.char))
    return GainPoint(W, alpha, gains, True, pm, delay, bandwidth_of(T, w, static), static)


class Evaluator:
    """``(W, alpha) -> GainPoint``: one baseline kind's family on one joint's nominal plant, with
    the DOb's ``g`` and the frequencies ``w`` of the bandwidth."""

    def __init__(self, kind: Kind, plant: NominalPlant, g: float, w: Array) -> None:
        self.kind, self.plant, self.g, self.w = kind, plant, g, w

    def __call__(self, W: float, alpha: float) -> GainPoint:
        return _evaluate(self.kind, self.plant, self.g, W, alpha, self.w)
