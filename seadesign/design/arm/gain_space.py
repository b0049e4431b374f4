"""The gains the arm-level design searches, in normalised coordinates: each free gain of
``spec.arm_control.DESIGNED`` mapped from ``u in [0, 1]`` onto its range in ``SPACE`` (log-scaled
where it spans decades), the Rayleigh terms through the damping they add at the ends of the
links' locked-motor band, the motor stiffnesses above the energy certificate's floor."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from seadesign.spec.arm_control import DESIGNED

Array = NDArray[np.float64]

#: Each designable gain's range and default: (low, high, default, log-scaled). Stiffnesses are
#: multiples of the spring's k; the Rayleigh terms are the damping ratio they add at the band's
#: ends (``rayleigh_alpha = 2 zeta_a w_lo``, ``rayleigh_beta = 2 zeta_b / w_hi``, ``w_lo``/``w_hi``
#: the links' locked-motor modes), so that one range fits any arm.
SPACE: dict[str, tuple[float, float, float, bool]] = {
    "motor_stiffness": (3.0, 10.0, 3.0, True),
    "damping": (0.2, 2.0, 0.7, True),
    "integral_rate": (1.0, 5.0, 1.0, True),
    "lag_stiffness": (0.2, 10.0, 3.0, True),
    "lag_frequency": (0.3, 30.0, 2.0, True),
    "rayleigh_alpha": (0.0, 1.0, 0.0, False),
    "rayleigh_beta": (0.0, 0.5, 0.0, False),
    "payload_gain": (3.0, 30.0, 3.0, True),
}
assert tuple(SPACE) == DESIGNED, "one range per designable gain"


class Space:
    """The free gains' normalised coordinates ``u in [0, 1]`` and their values ``theta``."""

    def __init__(self, free: tuple[str, ...], band: tuple[float, float], floor: float) -> None:
        self.free, self.band = free, band
        self.ranges = {k: SPACE[k] for k in free}
        for k in ("motor_stiffness", "lag_stiffness"):
            if k in self.ranges:
                lo, hi, start, log = self.ranges[k]
                self.ranges[k] = (max(lo, floor), max(hi, floor), max(start, floor), log)

    def _value(self, name: str, u: float) -> float:
        lo, hi, _, log = self.ranges[name]
        if log:
            return float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))))
        return lo + u * (hi - lo)

    def start(self) -> Array:
        out = []
        for name in self.free:
            lo, hi, start, log = self.ranges[name]
            f = (math.log(start / lo) / math.log(hi / lo)) if log else (start - lo) / (hi - lo)
            out.append(min(max(f, 0.0), 1.0))
        return np.array(out)

    def theta(self, u: Array) -> Array:
        """The gains in the spec's units (the Rayleigh terms from their band damping)."""
        w_lo, w_hi = self.band
        out: list[float] = []
        for name, x in zip(self.free, u, strict=True):
            v = self._value(name, float(np.clip(x, 0.0, 1.0)))
            if name == "rayleigh_alpha":
                v = 2.0 * v * w_lo
            elif name == "rayleigh_beta":
                v = 2.0 * v / w_hi
            out.append(v)
        return np.array(out, dtype=np.float64)

    def at_bound(self, u: Array) -> tuple[str, ...]:
        return tuple(n for n, x in zip(self.free, u, strict=True) if x <= 1e-3 or x >= 1 - 1e-3)
