"""Sensors of an SEA drive: motor and link encoders, velocities derived as a drive does.

What each joint's sensors are is the spec's implementation assumptions
(``seadesign.spec.implementation``: the one definition that synth designs for, verify checks
and the simulations apply). Angles: ``q_meas = res * round((q + n) / res)``,
``res = 2 pi / 2^bits`` (an absolute encoder of ``bits`` bits per revolution, joint side),
``n`` white Gaussian noise of the given standard deviation (explicit seed). Velocities:
``difference`` takes the backward difference of the measured angle over one sample,
``(q_k - q_{k-1}) / T``, through a first-order low-pass ``v_k = a v_{k-1} + (1 - a) v_raw``,
``a = exp(-w_c T)`` (what a drive without a velocity sensor does; it adds about half a sample
of delay and the quantisation step / T of noise); ``measured`` passes the true velocity
through (a velocity sensor).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.spec.implementation import Implementation

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SensorModel:
    """The sensors of every joint of a spec (per-joint values, spec order) and the noise seed."""

    encoder_bits: tuple[int, ...]
    motor_angle_noise: tuple[float, ...]
    link_angle_noise: tuple[float, ...]
    velocity: tuple[str, ...]  # "difference" | "measured"
    velocity_filter: tuple[float, ...]  # rad/s
    seed: int = 0

    @classmethod
    def of(cls, implementations: Sequence[Implementation]) -> SensorModel:
        return cls(
            encoder_bits=tuple(i.encoder_bits for i in implementations),
            motor_angle_noise=tuple(i.motor_angle_noise for i in implementations),
            link_angle_noise=tuple(i.link_angle_noise for i in implementations),
            velocity=tuple(i.velocity for i in implementations),
            velocity_filter=tuple(i.velocity_filter for i in implementations),
            seed=implementations[0].seed if implementations else 0,
        )

    @property
    def resolution(self) -> Array:
        """Quantum per angle, in the order [qJ_0, qm_0, qJ_1, ...] (rad)."""
        bits = np.repeat(np.array(self.encoder_bits, dtype=np.float64), 2)
        return np.asarray(2.0 * math.pi / 2.0**bits, dtype=np.float64)


class Sensors:
    """Stateful measurement of ``n`` joints; ``measure`` maps the true ``[qJ, qJ', qm, qm']``
    per joint to what the controller sees."""

    def __init__(self, model: SensorModel, n: int, sample_time: float, steps: int) -> None:
        self.model = model
        self.n = n
        self.T = sample_time
        if len(model.encoder_bits) != n:
            raise ValueError(f"sensors of {len(model.encoder_bits)} joints for {n}")
        rng = np.random.default_rng(model.seed)
        std = np.ravel(np.column_stack([model.motor_angle_noise, model.link_angle_noise]))
        self._res = model.resolution
        # All noise drawn up front (in units of the resolution): the run is reproducible and the
        # hot loop draws nothing.
        self._noise = rng.standard_normal((steps + 1, 2 * n)) * std / self._res
        self._k = 0
        self._a = np.repeat(np.exp(-np.array(model.velocity_filter) * sample_time), 2)
        self._measured = np.repeat(np.array([v == "measured" for v in model.velocity]), 2)
        self._prev = np.zeros(2 * n)
        self._vel = np.zeros(2 * n)

    def _quantise(self, q: Array) -> Array:
        res = self._res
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
        raw = (q - self._prev) / self.T
        v = np.where(self._measured, x[1::2], self._a * self._vel + (1.0 - self._a) * raw)
        self._prev, self._vel = q, v
        return self._compose(q, v)

    def native(self) -> dict[str, NDArray[np.generic]]:
        """The arrays a compiled loop measures with (``sim.native_loop``), by its field names:
        the noise, the resolution, its inverse, the filter's ``a`` and ``1 - a`` (as
        ``measure`` computes them), the measured-velocity mask and the state ``prev``, ``vel``
        (from now on the loop's: it updates them in place)."""
        self._prev = np.array(self._prev, dtype=np.float64)
        self._vel = np.array(self._vel, dtype=np.float64)
        return {
            "noise": np.ascontiguousarray(self._noise),
            "res": np.ascontiguousarray(self._res),
            "inv_res": 1.0 / self._res,
            "a": np.ascontiguousarray(self._a),
            "oma": 1.0 - self._a,
            "measured": self._measured.astype(np.uint8),
            "prev": self._prev,
            "vel": self._vel,
        }

    def _compose(self, q: Array, v: Array) -> Array:
        y = np.empty(4 * self.n)
        y[0::2] = q  # angles sit at even indices: [qJ, qJ', qm, qm'] per joint
        y[1::2] = v
        return y
