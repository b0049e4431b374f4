"""Sensors of an SEA drive: motor and link encoders, velocities derived as a drive does.

Angles: ``q_meas = res * round((q + n) / res)``, ``res = 2 pi / 2^bits`` (an absolute encoder
of ``bits`` bits per revolution, joint side), ``n`` white Gaussian noise of the given standard
deviation (explicit seed). Velocities: ``difference`` takes the backward difference of the
measured angle over one sample, ``(q_k - q_{k-1}) / T``, optionally through a first-order
low-pass ``v_k = a v_{k-1} + (1 - a) v_raw``, ``a = exp(-w_c T)`` (what a drive without a
velocity sensor does; it adds about half a sample of delay and the quantisation step / T of
noise); ``ideal`` passes the true velocity through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SensorModel:
    encoder_bits: int = 23
    motor_angle_noise: float = 0.0
    link_angle_noise: float = 0.0
    velocity: str = "difference"
    velocity_filter: float | None = None
    seed: int = 0

    @classmethod
    def from_data(cls, data: dict[str, Any] | None) -> SensorModel:
        if data is None:
            return cls()
        return cls(
            encoder_bits=data["encoder_bits"],
            motor_angle_noise=data["motor_angle_noise"],
            link_angle_noise=data["link_angle_noise"],
            velocity=data["velocity"],
            velocity_filter=data.get("velocity_filter"),
            seed=data["seed"],
        )

    @property
    def resolution(self) -> float:
        return 2.0 * math.pi / 2.0**self.encoder_bits


class Sensors:
    """Stateful measurement of ``n`` joints; ``measure`` maps the true ``[qJ, qJ', qm, qm']``
    per joint to what the controller sees."""

    def __init__(self, model: SensorModel, n: int, sample_time: float, steps: int) -> None:
        self.model = model
        self.n = n
        self.T = sample_time
        rng = np.random.default_rng(model.seed)
        std = np.tile([model.motor_angle_noise, model.link_angle_noise], n)
        # All noise drawn up front (in units of the resolution): the run is reproducible and the
        # hot loop draws nothing.
        self._noise = rng.standard_normal((steps + 1, 2 * n)) * std / model.resolution
        self._k = 0
        self._a = math.exp(-model.velocity_filter * sample_time) if model.velocity_filter else 0.0
        self._prev = np.zeros(2 * n)
        self._vel = np.zeros(2 * n)

    def _quantise(self, q: Array) -> Array:
        res = self.model.resolution
        c = q * (1.0 / res)
        c += self._noise[self._k]
        np.rint(c, out=c)
        c *= res
        return c

    def reset(self, x: Array) -> Array:
        """First measurement (at rest: velocities start from the true ones)."""
        self._k = 0
        q = self._quantise(x[0::2])
        self._prev = q
        self._vel = x[1::2].copy()
        return self._compose(q, self._vel)

    def measure(self, x: Array) -> Array:
        self._k += 1
        q = self._quantise(x[0::2])
        if self.model.velocity == "ideal":
            v = x[1::2]
        else:
            raw = (q - self._prev) / self.T
            v = self._a * self._vel + (1.0 - self._a) * raw
        self._prev, self._vel = q, v
        return self._compose(q, v)

    def _compose(self, q: Array, v: Array) -> Array:
        y = np.empty(4 * self.n)
        y[0::2] = q  # angles sit at even indices: [qJ, qJ', qm, qm'] per joint
        y[1::2] = v
        return y
