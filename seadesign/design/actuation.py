"""When the torque a controller computes reaches the motors: the actuation delay schedule of a
period, as the simulator integrates it (``sim.simulate``) and the loop along the motion runs it
(``design.arm.motion``), the same fractional-delay hold the sampled certificates use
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

    @property
    def depth(self) -> int:
        """How many past torques the loop's state holds (``u_{k-1}, ..., u_{k-depth}``)."""
        return int(self.whole.max()) + 1 if self.whole.size else 1

    def lags(self) -> list[NDArray[np.intp]]:
        """Per segment, the lag of the torque each joint sees (0: the one just computed)."""
        return [np.where(on_old, self.whole + 1, self.whole) for _, on_old in self.segments]
