"""Why no gains of the collocated family damp a loop's mode: the mode's shape and the phase the
loop that runs loses at its frequency, for the refusal's diagnosis (``design.arm.gains``).

The collocated law acts on a link only through its motor and spring. A mode in which the links
ring on their springs while the motors barely move (a *locked-motor link mode*, near
``sqrt(eig(M^-1 (K + G)))``: ``gain_models.locked_link_modes``) is damped by the motors only
through the energy their torque takes out of the motors' small motion. For a motor PD
``u = -(Kp theta + Kd theta')`` whose position and velocity paths lag by ``phi_p`` and
``phi_v`` at the mode's frequency ``w``, that energy per cycle is ``pi |theta|^2 (Kd w
cos(phi_v) - Kp sin(phi_p))`` (the power ``w Im(H(jw)) |theta|^2 / 2`` a torque ``u = H theta``
takes out): the lagging stiffness feeds the mode, and the velocity feedback's damping is gone
at ``phi_v = 90`` degrees; the Rayleigh terms act on differenced velocities too and lose their
effect the same way. (The law's observer and lag add their own phases; the refusal states the
lags, not a verdict.)

The lags at a frequency ``w`` (rad/s), per joint (exact for the sampled chain's phase):

    phi_p(w) = w d + w T / 2                 the delay d (max_delay) and the hold (a zero-order
                                             hold's phase, Franklin, Powell & Workman, 4.3)
    phi_v(w) = phi_p(w) + w T / 2 + atan2(a sin(wT), 1 - a cos(wT))     differenced velocities
                                             (the backward difference lags the derivative by
                                             w T / 2; the filter v_k = a v_{k-1} + (1 - a) x_k,
                                             a = exp(-w_f T), adds its own phase)
    phi_v(w) = phi_p(w)                      measured velocities

The remedies the refusal names move the mode (a softer spring lowers it as ``sqrt(k)``) or
shorten the lag; the engineering notes measure them on the Franka Panda.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import Model, ParametricLaw, loop_matrix
from seadesign.design.arm.loop import damping_ratios
from seadesign.spec.spec import Spec

Array = NDArray[np.float64]

#: A joint takes part in a mode when its link's (or motor's) angle swings at least this fraction
#: of the mode's largest angle amplitude (the eigenvector's angle entries; 0.3: about 10 % of
#: the mode's energy at equal stiffness).
PARTICIPATION = 0.3
#: A mode is a locked-motor link mode when the motors' largest angle amplitude is below this
#: fraction of the links' (the motors then move less than half as much as the links: above
#: their own mode the motors are mass-like, ``k / (J w^2 - k)`` of the spring's swing).
LOCKED_RATIO = 0.5


@dataclass(frozen=True)
class ModeCause:
    """The least damped mode of one loop: its damping ratio, frequency (rad/s), the joints whose
    links and motors move in it (names, largest first), whether the motors are nearly still,
    and the lags of the position and velocity paths at its frequency (degrees, the worst joint
    of the mode)."""

    damping: float
    frequency: float
    links: tuple[str, ...]
    motors: tuple[str, ...]
    locked_motor: bool
    position_lag: float
    velocity_lag: float


def path_lags(spec: Spec, joint: int, w: float) -> tuple[float, float]:
    """``(phi_p, phi_v)`` of the module docstring in radians, for joint ``joint`` at ``w``."""
    T = spec.sample_time
    impl = spec.joints[joint].implementation
    phi_p = w * (impl.max_delay + T / 2.0)
    if impl.velocity != "difference":
        return phi_p, phi_p
    a = math.exp(-impl.velocity_filter * T)
    filt = math.atan2(a * math.sin(w * T), 1.0 - a * math.cos(w * T))
    return phi_p, phi_p + w * T / 2.0 + filt


def least_damped_mode(spec: Spec, law: ParametricLaw, m: Model, theta: Array) -> ModeCause:
    """The least damped mode of loop ``m`` under gains ``theta`` (``ModeCause``)."""
    T, n = spec.sample_time, len(spec.joints)
    z, V = np.linalg.eig(loop_matrix(spec, law, m, theta))
    zeta = damping_ratios(z.astype(np.complex128), T)
    mag = np.abs(np.log(np.where(z != 0, z, 1.0).astype(np.complex128)) / T)
    i = int(np.argmin(zeta))
    angles = np.abs(V[: 4 * n, i]).reshape(n, 4)  # per joint [qJ, qJ', qm, qm']
    motor, link = angles[:, 0], angles[:, 2]
    scale = max(float(motor.max()), float(link.max()))
    names = [j.name for j in spec.joints]

    def moving(a: Array) -> tuple[str, ...]:
        return tuple(names[j] for j in np.argsort(-a) if a[j] >= PARTICIPATION * scale)

    links = moving(link)
    w = float(mag[i])
    lags = [path_lags(spec, names.index(name), w) for name in links or names]
    return ModeCause(
        damping=float(zeta[i]),
        frequency=w,
        links=links,
        motors=moving(motor),
        locked_motor=float(motor.max()) < LOCKED_RATIO * float(link.max()),
        position_lag=math.degrees(max(p for p, _ in lags)),
        velocity_lag=math.degrees(max(v for _, v in lags)),
    )


def explain(spec: Spec, cause: ModeCause) -> str:
    """The diagnosis of a mode no gains damped: what rings, where, and what the spec can
    change; empty when the mode is not a locked-motor link mode (the gains' search is then
    what the refusal's other diagnosis judges)."""
    if not cause.locked_motor or not cause.links:
        return ""
    joints = ", ".join(cause.links)
    impl = {spec.joints[[j.name for j in spec.joints].index(n)].implementation for n in cause.links}
    velocity = (
        "measured velocities"
        if all(i.velocity != "difference" for i in impl)
        else "differenced velocities (filter "
        + "/".join(sorted({f"{i.velocity_filter:g}" for i in impl}))
        + " rad/s)"
    )
    delay = max(i.max_delay for i in impl)
    return (
        f"the least damped mode ({cause.damping:.3g} at {cause.frequency:.0f} rad/s) is the links "
        f"of {joints} ringing on their springs with the motors nearly still (a locked-motor "
        f"link mode), which the motors damp only through their small motion; at "
        f"{cause.frequency:.0f} rad/s the delay ({1e3 * delay:.3g} ms) and the hold of "
        f"sample_time {1e3 * spec.sample_time:.3g} ms lag the motors' position feedback by "
        f"{cause.position_lag:.0f} deg (its stiffness feeds the mode) and, with {velocity}, "
        f"their velocity feedback by {cause.velocity_lag:.0f} deg (90: no damping left): softer "
        f"springs at {joints} (the mode falls as sqrt(k)), or less lag (a faster sample_time, "
        "a shorter implementation.max_delay, measured velocities or a higher velocity_filter)"
    )
