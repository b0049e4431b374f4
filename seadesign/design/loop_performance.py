"""Figures of the loop that runs beyond its stability: the force tracking bandwidth (frequency
response of the sampled loop from the torque reference) and the torque that the measurement
errors command (its stationary variance), both on the exact discrete loop of
``seadesign.design.sampled``."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint
from seadesign.design.sampled import (
    ControllerMap,
    LinearSEA,
    SampledLoop,
    sampled_loop,
    slow_targets,
    spectral_radius,
)
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import NominalParameters

Array = NDArray[np.float64]


#: Frequency grid of the tracking bandwidth (Hz, log-spaced up to Nyquist) and its points.
BANDWIDTH_LOW_HZ = 0.1


BANDWIDTH_POINTS = 400


#: The tracking bandwidth: the first frequency where the gain leaves +-3 dB.
BANDWIDTH_DB = 3.0


def reference_phasor(w: float, mode: str) -> NDArray[np.complex128]:
    """``r`` for a unit sinusoid ``e^{j w t}`` of the tracked quantity: its derivatives as the
    reference vector carries them (position: four; force: two, the rest zero)."""
    n = 5 if mode == "position" else 3
    out = np.zeros(5, dtype=np.complex128)
    out[:n] = (1j * w) ** np.arange(n)
    return out


def frequency_response(
    loop: SampledLoop, row: Array, mode: str, hz: Array, T: float
) -> NDArray[np.complex128]:
    """``Y / R`` at the frequencies ``hz`` of the tracked quantity (``row``: its loop-state
    row), from ``C (zI - A)^-1 B r(w)``, ``z = e^{j w T}``."""
    c = loop.output(row)
    N = loop.A.shape[0]
    out = np.empty(hz.size, dtype=np.complex128)
    for i, f in enumerate(hz):
        w = 2.0 * math.pi * float(f)
        z = np.exp(1j * w * T)
        rhs = loop.B @ reference_phasor(w, mode)
        out[i] = c @ np.linalg.solve(z * np.eye(N) - loop.A, rhs)
    return out


def torque_response(loop: SampledLoop, mode: str, hz: Array, T: float) -> NDArray[np.complex128]:
    """``U / R`` at the frequencies ``hz``: the torque the (unsaturated) loop computes per unit
    sinusoid of the tracked quantity, ``U (zI - A)^-1 B r(w) + Ur r(w)``, ``z = e^{j w T}``."""
    N = loop.A.shape[0]
    out = np.empty(hz.size, dtype=np.complex128)
    for i, f in enumerate(hz):
        w = 2.0 * math.pi * float(f)
        z = np.exp(1j * w * T)
        r = reference_phasor(w, mode)
        out[i] = loop.U[0] @ np.linalg.solve(z * np.eye(N) - loop.A, loop.B @ r) + loop.Ur[0] @ r
    return out


def tracking_bandwidth(hz: Array, response: NDArray[np.complex128]) -> float:
    """First frequency (Hz, log-interpolated) where ``|response|`` leaves +-BANDWIDTH_DB dB;
    inf if it never does on the grid, 0 if it is outside already at the first point."""
    db = 20.0 * np.log10(np.maximum(np.abs(response), 1e-300))
    out = np.abs(db) > BANDWIDTH_DB
    if not out.any():
        return math.inf
    i = int(np.argmax(out))
    if i == 0:
        return 0.0
    edge = BANDWIDTH_DB if db[i] > 0 else -BANDWIDTH_DB
    f0, f1 = math.log(hz[i - 1]), math.log(hz[i])
    frac = (edge - db[i - 1]) / (db[i] - db[i - 1])
    return float(math.exp(f0 + frac * (f1 - f0)))


def force_bandwidth(
    joint: DiscreteJoint, nominal: NominalParameters, impl: Implementation
) -> tuple[float, Array, NDArray[np.complex128]]:
    """Force tracking bandwidth (Hz) of the sampled loop with the link against a rigid
    environment, nominal actuator, the assumed velocity estimate and the longest delay (nan if
    that loop is unstable); with
    the frequency grid and the response."""
    T = joint.sample_time
    act = LinearSEA.locked(nominal)
    loop = sampled_loop(act, T, impl.max_delay, ControllerMap.of(joint), impl)
    if spectral_radius(loop.A, slow_targets(joint, impl.min_decay_rate, nominal, free=False)) >= 1:
        hz0 = np.zeros(0)
        return math.nan, hz0, np.zeros(0, dtype=np.complex128)  # unstable: no bandwidth
    hz = np.geomspace(BANDWIDTH_LOW_HZ, 0.5 / T, BANDWIDTH_POINTS)
    resp = frequency_response(loop, act.torque, "force", hz, T)
    return tracking_bandwidth(hz, resp), hz, resp


def measurement_variance(impl: Implementation) -> Array:
    """Variance of the two angle measurements' errors (rad^2): the encoder quantum as uniform
    white noise (``q^2 / 12``, Widrow & Kollar, *Quantization Noise*, 2008: a fair model when
    the angle moves across many counts; at rest the error is constant) plus the stated noise."""
    q2 = impl.resolution**2 / 12.0
    return np.array([q2 + impl.motor_angle_noise**2, q2 + impl.link_angle_noise**2])


#: The impulse-response sum of ``torque_noise`` runs until the slowest mode has decayed to this
#: in energy (``rho^(2K)``; not stopped at a small term, which an oscillating response passes
#: through), at least ``NOISE_MIN_TERMS`` and at most ``NOISE_MAX_TERMS`` samples.
NOISE_RTOL = 1e-12
NOISE_MIN_TERMS = 100
NOISE_MAX_TERMS = 200_000
#: A force joint's response still at this share of the variance once its slowest
#: non-reference mode has decayed (``NOISE_RTOL``) is a reference mode the errors drive.
NOISE_UNDECAYED = 1e-6


def torque_noise(joint: DiscreteJoint, nominal: NominalParameters, impl: Implementation) -> float:
    """RMS of the torque that the measurement errors alone command in the sampled loop (N m),
    nominal actuator, longest delay: ``sum_i S_ii sum_k h_k,i^2`` with the impulse response
    ``h_0 = Un``, ``h_k = U A^(k-1) Bn`` from the errors to the torque (the stationary variance
    of a stable loop driven by white errors of covariance ``S``). Summed directly: the loop's
    state is scaled over ~16 decades, and a discrete Lyapunov solve returned a negative
    variance on the bench joint where the sum matches simulation to 1e-4. A position joint's
    loop is the free link; a force joint's is the link against a rigid environment (its
    ``running`` bench), whose reference modes (eigenvalues at 1, ``sampled.slow_targets``) the
    errors do not drive: the sum then converges at the rate of the other modes, and if a
    reference mode is driven after all (the response has not decayed) the torque random-walks
    and the result is inf, as it is for an unstable loop."""
    force = joint.mode.value != "position"
    act = LinearSEA.locked(nominal) if force else LinearSEA.free(nominal)
    loop = sampled_loop(act, joint.sample_time, impl.max_delay, ControllerMap.of(joint), impl)
    slow = slow_targets(joint, impl.min_decay_rate, nominal, free=False) if force else ()
    rho = spectral_radius(loop.A, np.asarray(slow))
    if rho >= 1.0:
        return math.inf
    total, last = stationary_energy(loop, loop.U[0], loop.Un[0], measurement_variance(impl), rho)
    if force and last > NOISE_UNDECAYED * total:
        return math.inf
    return math.sqrt(total)


def stationary_energy(
    loop: SampledLoop, out: Array, direct: Array, variance: Array, rho: float
) -> tuple[float, float]:
    """The stationary variance of the output ``y_k = out s_k + direct n_k`` of a stable loop
    driven by white measurement errors of covariance ``diag(variance)``: ``sum_i S_ii (d_i^2 +
    sum_k (out A^(k-1) Bn)_i^2)``, summed until the slowest mode (spectral radius ``rho``) has
    decayed (``NOISE_RTOL``; ``NOISE_MIN_TERMS`` to ``NOISE_MAX_TERMS`` terms); with the last
    term summed (a response that has not decayed by then is driven without bound)."""
    terms = NOISE_MIN_TERMS
    if rho > 0.0:
        terms = max(terms, math.ceil(math.log(NOISE_RTOL) / (2.0 * math.log(rho))))
    total = float(direct**2 @ variance)
    x = loop.Bn.copy()
    last = 0.0
    for _ in range(min(terms, NOISE_MAX_TERMS)):
        last = float((out @ x) ** 2 @ variance)
        total += last
        x = loop.A @ x
    return total, last
