"""The noise torque the arm-level gains are held to: ``NOISE_SIGMAS`` standard deviations of the
torque the angle measurements' errors alone command (``noise.torque_noise``) within each
joint's torque limit, the per-joint design's rule (``design.pipeline.NOISE_SIGMAS``), on the
nominal arm's loops at the largest delay.

A motor PD stiffer or more damped, a lag less deep, more injected link damping: each multiplies
the encoders' quantum into torque. The measure per loop and joint with a finite limit is

    r_i(u) = NOISE_SIGMAS sigma_i(u) / tau_max_i,

held at ``r_i <= 1`` by ``gain_refine``; its gradient in ``u`` by forward differences of the
law's linearisation (as the damping's and the error's).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import Model, ParametricLaw, spread
from seadesign.design.arm.loop import coupled_loop
from seadesign.design.arm.noise import error_covariance, torque_noise
from seadesign.design.pipeline import NOISE_SIGMAS
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: The nominal arm's loops the noise torque is taken on (evenly spread over the bank's
#: postures, at the largest delay: the noise torque moves little with the posture).
NOISE_POSTURES = 4


@dataclass(frozen=True)
class NoiseLoops:
    """The loops, the joints with a finite torque limit and those limits, the errors'
    covariance."""

    models: list[Model]
    joints: NDArray[np.intp]
    limits: Array
    covariance: Array


def noise_loops(spec: Spec, bank: list[Model]) -> NoiseLoops | None:
    """``NoiseLoops`` of the bank; None when no joint has a torque limit."""
    limits = np.array([j.torque_limit for j in spec.joints])
    joints = np.flatnonzero(np.isfinite(limits))
    nominal = [m for m in bank if m.nominal]
    if not joints.size or not nominal:
        return None
    longest = max(m.delay for m in nominal)
    models = spread([m for m in nominal if m.delay == longest], NOISE_POSTURES)
    return NoiseLoops(models, joints, limits[joints], error_covariance(spec))


def noise_torques(spec: Spec, law: ParametricLaw, loops: NoiseLoops, theta: Array) -> Array:
    """Each joint's rms noise torque (N m), the largest over the loops."""
    filters = [
        j.implementation.velocity_filter if j.implementation.velocity == "difference" else None
        for j in spec.joints
    ]
    out = np.zeros(len(spec.joints))
    for m in loops.models:
        loop = coupled_loop(
            m.A, m.B, spec.sample_time, m.delay, law.linear(m, theta), filters, m.hold
        )
        out = np.maximum(out, torque_noise(loop, loops.covariance))
    return out


@dataclass(frozen=True)
class NoiseRatios:
    """``r_i`` (the limited joints') and, where asked, their gradients in ``u``."""

    value: Array
    gradient: Array | None

    @property
    def worst(self) -> float:
        return float(self.value.max()) if self.value.size else 0.0


def noise_ratios(
    spec: Spec,
    law: ParametricLaw,
    loops: NoiseLoops,
    theta_of: Callable[[Array], Array],
    u: Array,
    h: float | None,
) -> NoiseRatios:
    """``r_i`` at ``u``; with ``h``, their forward-difference gradients (step ``h``)."""

    def ratios(x: Array) -> Array:
        sigma = noise_torques(spec, law, loops, theta_of(x))[loops.joints]
        return np.asarray(NOISE_SIGMAS * sigma / loops.limits, dtype=np.float64)

    r0 = ratios(u)
    if h is None or not np.all(np.isfinite(r0)):
        return NoiseRatios(r0, None)
    grads = np.zeros((r0.size, u.size))
    for j in range(u.size):
        x = u.copy()
        x[j] += h if u[j] + h <= 1.0 else -h
        grads[:, j] = (ratios(x) - r0) / (x[j] - u[j])
    return NoiseRatios(r0, grads)


def noise_warning(spec: Spec, torques: Array) -> str | None:
    """The warning when ``NOISE_SIGMAS`` of a joint's noise torque exceed its limit."""
    over = [
        f"{j.name} {s:.3g} N m rms against {j.torque_limit:g} N m"
        for j, s in zip(spec.joints, torques, strict=True)
        if math.isfinite(j.torque_limit) and NOISE_SIGMAS * s > j.torque_limit
    ]
    if not over:
        return None
    return (
        "robot.control: the angle measurements' errors command "
        + ", ".join(over)
        + f" through the arm-level law ({NOISE_SIGMAS:g} sigma over the limit): the drive "
        "saturates on noise; more encoder bits, less angle noise or a softer motor PD "
        "(robot.control.motor_stiffness, damping) lower it"
    )
