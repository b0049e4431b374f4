"""When the torque a controller computes reaches the motors: the actuation delay schedule of a
simulated period (``simulate``), the same fractional-delay hold the sampled certificates use
(``design.sampled``)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Actuation:
    """When each joint's computed torque reaches its motor: the implementation's ``max_delay``
    (the worst case of the certified interval), ``d = m T + delta`` with ``0 <= delta < T``.
    Over a period joint ``j`` sees ``u_{k-m-1}`` until ``delta`` and ``u_{k-m}`` after it, so the
    period is split at the distinct ``delta`` into segments, each integrated with the torque
    held (exact as the held torque of the sampled-loop certificate)."""

    whole: NDArray[np.intp]  # m per joint
    segments: tuple[tuple[float, NDArray[np.bool_]], ...]  # (length, joint still on u_old)

    @classmethod
    def of(cls, delays: list[float], T: float) -> Actuation:
        d = np.array(delays, dtype=np.float64)
        m = np.floor(d / T + 1e-9).astype(np.intp)
        delta = np.where(np.abs(d - m * T) <= 1e-9 * T, 0.0, d - m * T)
        cuts = sorted({0.0, *(float(x) for x in delta if x > 0.0), T})
        segs = tuple(
            (b - a, np.asarray(delta > a, dtype=bool)) for a, b in itertools.pairwise(cuts)
        )
        return cls(m, segs)

    @property
    def immediate(self) -> bool:
        return len(self.segments) == 1 and not self.whole.any()
