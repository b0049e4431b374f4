"""The sampled-loop certificate, the worst case of the loop that runs (``sampled``) over the
delay interval and the actuator tolerances: the spectral radius of that loop is at most
``exp(-min_decay_rate T)`` for every delay in ``[0, max_delay]`` and every vertex of the
tolerance box (stiffness, motor inertia and link inertia each at ``1 +- tolerance`` times
nominal, plus the nominal point). The radius is a continuous function of the delay (the loop
matrix is analytic in ``delta`` within each sample, and continuous across sample boundaries,
where ``delta = T`` of ``m`` equals ``delta = 0`` of ``m + 1``); it is evaluated on a uniform
grid of ``DELAY_GRID`` points per interval plus both ends, and refined by golden-section search
around the worst grid point. Force joints carry the free joint's position and the reference
generator's free states as eigenvalues at exactly 1 (reference states, not feedback); they are
counted apart, like the continuous check does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint
from seadesign.design.sampled import (
    ControllerMap,
    LinearSEA,
    sampled_loop,
    slow_targets,
    spectral_radius,
)
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import NominalParameters

Array = NDArray[np.float64]

#: Delay grid points over [0, max_delay] (both ends included), before refinement. The worst case
#: of the bundled specs sits at an end of the interval; the refinement catches an interior one.
DELAY_GRID = 17
#: Golden-section iterations of the refinement (bracket shrinks by 0.618 each: 1e-4 of a grid
#: step after 20).
REFINE_ITERATIONS = 20
#: The discrete delay margin is searched up to this many samples (beyond, "more than").
DELAY_MARGIN_SAMPLES = 8.0
#: Bisection steps for the delay margin (relative resolution 2^-30 of the search range).
DELAY_MARGIN_BISECTIONS = 30


def vertices(nominal: NominalParameters, impl: Implementation) -> list[NominalParameters]:
    """The nominal point and the corners of the tolerance box (stiffness, motor and link
    inertia; the dampings stay nominal)."""
    tol = impl.tolerance
    out = [nominal]
    signs = product((-1.0, 1.0), repeat=3)
    for sk, sJ, sm in signs:
        p = NominalParameters(
            motor_inertia=nominal.motor_inertia * (1.0 + sJ * tol.motor_inertia),
            motor_damping=nominal.motor_damping,
            stiffness=nominal.stiffness * (1.0 + sk * tol.stiffness),
            link_inertia=nominal.link_inertia * (1.0 + sm * tol.link_inertia),
            link_damping=nominal.link_damping,
        )
        if p not in out:
            out.append(p)
    return out


@dataclass(frozen=True)
class SampledCertificate:
    """The sampled loop's worst case over the delay interval and the tolerance box."""

    worst_radius: float  # spectral radius
    limit: float  # exp(-min_decay_rate T)
    worst_delay: float  # s
    worst_parameters: NominalParameters
    nominal_zero_delay_radius: float
    delay_margin: float  # s: largest delay with the nominal loop stable (inf: beyond the search)
    max_delay: float
    min_decay_rate: float
    sample_time: float
    worst_environment: str = "free"  # "free" link, or "rigid" environment (force joints)

    @property
    def holds(self) -> bool:
        return self.worst_radius <= self.limit

    @property
    def worst_decay_rate(self) -> float:
        """``-ln(rho) / T``: the decay rate the worst case keeps (negative: it diverges)."""
        if self.worst_radius == 0.0:
            return math.inf
        return (
            -math.log(self.worst_radius) / self.sample_time
            if self.worst_radius < math.inf
            else -math.inf
        )

    def summary(self) -> str:
        p = self.worst_parameters
        return (
            f"worst spectral radius {self.worst_radius:.6g} (decay {self.worst_decay_rate:.4g} "
            f"1/s) vs {self.limit:.6g} (min_decay_rate {self.min_decay_rate:g} 1/s) at delay "
            f"{self.worst_delay * 1e3:.4g} ms, k {p.stiffness:.6g}, J {p.motor_inertia:.6g}, "
            f"m {p.link_inertia:.6g}"
            + (", link against a rigid environment" if self.worst_environment == "rigid" else "")
            + (
                ""
                if math.isnan(self.delay_margin)
                else "; discrete delay margin "
                + (
                    f"{self.delay_margin * 1e3:.4g} ms"
                    if math.isfinite(self.delay_margin)
                    else f"> {DELAY_MARGIN_SAMPLES:g} samples"
                )
            )
        )


def _actuator(p: NominalParameters, kind: str) -> LinearSEA:
    return LinearSEA.free(p) if kind == "free" else LinearSEA.locked(p)


def _rho_of(
    p: NominalParameters,
    kind: str,
    T: float,
    ctrl: ControllerMap,
    impl: Implementation,
    slow: Array,
) -> Any:
    act = _actuator(p, kind)

    def rho(d: float) -> float:
        return spectral_radius(sampled_loop(act, T, d, ctrl, impl).A, slow)

    return rho


def _refine(rho: Any, lo: float, hi: float) -> tuple[float, float]:
    """Golden-section search for the largest ``rho`` in ``[lo, hi]``: (radius, delay)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    rc, rd = rho(c), rho(d)
    for _ in range(REFINE_ITERATIONS):
        if rc >= rd:
            hi, d, rd = d, c, rc
            c = hi - g * (hi - lo)
            rc = rho(c)
        else:
            lo, c, rc = c, d, rd
            d = lo + g * (hi - lo)
            rd = rho(d)
    return (rc, c) if rc >= rd else (rd, d)


def delay_margin(
    p: NominalParameters,
    kind: str,
    T: float,
    ctrl: ControllerMap,
    impl: Implementation,
    slow: Array,
) -> float:
    """Largest delay for which the loop (parameters ``p``) is stable, scanning from 0 in
    quarter samples up to ``DELAY_MARGIN_SAMPLES`` and bisecting the first crossing (inf if it
    never crosses; 0 if unstable without delay); ``kind`` free or rigid (environment)."""
    act = _actuator(p, kind)

    def stable(d: float) -> bool:
        return spectral_radius(sampled_loop(act, T, d, ctrl, impl).A, slow) < 1.0

    if not stable(0.0):
        return 0.0
    step = T / 4.0
    lo = 0.0
    while lo < DELAY_MARGIN_SAMPLES * T:
        hi = lo + step
        if not stable(hi):
            for _ in range(DELAY_MARGIN_BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stable(mid) else (lo, mid)
            return lo
        lo = hi
    return math.inf


def certify(
    joint: DiscreteJoint,
    nominal: NominalParameters,
    impl: Implementation,
    with_margin: bool = True,
) -> SampledCertificate:
    """The sampled-loop certificate of one joint (module docstring; ``with_margin`` False:
    without the discrete delay margin, nan, for screening candidates): the free joint, and for a
    force joint also the link against a rigid environment (the loop its force figures use)."""
    T = joint.sample_time
    ctrl = ControllerMap.of(joint)

    def slow(p: NominalParameters, kind: str) -> Array:
        return slow_targets(joint, impl.min_decay_rate, p, kind == "free")

    kinds = ("free", "rigid") if joint.mode.value == "force" else ("free",)
    # Every corner on the delay grid, then the golden-section refinement around the worst grid
    # point (measured: equal to a 401-point grid on every bundled joint).
    grid = np.linspace(0.0, impl.max_delay, DELAY_GRID) if impl.max_delay > 0 else np.zeros(1)
    worst: tuple[float, float, NominalParameters, int, str] = (-math.inf, 0.0, nominal, 0, "free")
    for kind in kinds:
        for p in vertices(nominal, impl):
            rho = _rho_of(p, kind, T, ctrl, impl, slow(p, kind))
            vals = [rho(float(d)) for d in grid]
            i = int(np.argmax(vals))
            if vals[i] > worst[0]:
                worst = (vals[i], float(grid[i]), p, i, kind)
    if grid.size > 1:
        i = worst[3]
        lo, hi = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, grid.size - 1)])
        r, d = _refine(_rho_of(worst[2], worst[4], T, ctrl, impl, slow(worst[2], worst[4])), lo, hi)
        if r > worst[0]:
            worst = (r, d, worst[2], i, worst[4])
    free0 = sampled_loop(LinearSEA.free(nominal), T, 0.0, ctrl, impl).A
    r0 = spectral_radius(free0, slow(nominal, "free"))
    margin = (
        min(delay_margin(nominal, k, T, ctrl, impl, slow(nominal, k)) for k in kinds)
        if with_margin
        else math.nan
    )
    return SampledCertificate(
        worst_radius=worst[0],
        limit=math.exp(-impl.min_decay_rate * T),
        worst_delay=worst[1],
        worst_parameters=worst[2],
        nominal_zero_delay_radius=r0,
        delay_margin=margin,
        worst_environment=worst[4],
        max_delay=impl.max_delay,
        min_decay_rate=impl.min_decay_rate,
        sample_time=T,
    )
