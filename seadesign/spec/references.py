"""Reference signals and their derivatives, sampled at the controller's instants.

A step is a C4-smooth transition ``a + (b - a) s(tau)``, ``tau = (t - t0) / T`` in [0, 1], with

    s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9,

the polynomial of least degree whose first four derivatives vanish at both ends: position mode
feeds the reference's 4th derivative forward (Eq. 16), so a raw step is not admissible.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from seadesign.spec.scenarios import Reference

Array = NDArray[np.float64]

#: Coefficients of s(tau) by power, and of its derivatives.
_S = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
_S_DERIVS = [_S.deriv(k) for k in range(5)]


def smoothstep(tau: Array) -> Array:
    """``s`` and its first four derivatives with respect to tau (rows), clipped to [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    inside = (tau > 0.0) & (tau < 1.0)
    out = np.array([p(t) for p in _S_DERIVS])
    out[1:] *= inside  # derivatives vanish outside the transition
    return np.asarray(out, dtype=np.float64)


def sample(ref: Reference, t: Array, rest: float) -> Array:
    """The reference and its first four derivatives at times ``t``: shape (len(t), 5).

    ``rest`` is the value used where the reference gives none (``start`` of a step, ``value``
    of a constant): where the robot is at t = 0.
    """
    out = np.zeros((t.size, 5))
    if ref.relative:
        out[:, 0] = rest
        rest = 0.0
    base = out[:, 0].copy()
    out[:, 0] = 0.0
    if ref.type == "constant":
        out[:, 0] = rest if ref.value is None else ref.value
    elif ref.type == "sine":
        w = 2.0 * math.pi * ref.frequency
        arg = w * t + ref.phase
        s, c = np.sin(arg), np.cos(arg)
        out[:, 0] = ref.offset + ref.amplitude * s
        out[:, 1] = ref.amplitude * w * c
        out[:, 2] = -ref.amplitude * w**2 * s
        out[:, 3] = -ref.amplitude * w**3 * c
        out[:, 4] = ref.amplitude * w**4 * s
    else:  # step
        level = rest if ref.start is None else ref.start
        out[:, 0] = level
        T = ref.transition
        for t0, target in ref.steps:
            s = smoothstep((t - t0) / T)
            delta = target - level
            out[:, 0] += delta * s[0]
            for k in range(1, 5):
                out[:, k] += delta * s[k] / T**k
            level = target
    out[:, 0] += base
    return out
