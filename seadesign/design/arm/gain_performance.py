"""What the arm-level gains are refined for once the damping goal is met: the peak link error
after a payload step, through the same coupled sampled loop (``loop``) the damping is judged
on, weighted by each joint's error requirement.

A payload of masses ``w`` attached at rest at posture ``q`` adds the link torque
``d = load(q, w) - load(q, 0)`` (``plants.symbolic``'s static load: gravity and the springs'
share). Linearised about the loaded posture, the arm's link side gets ``M(q) qm'' = ... + d``,
so over a sample (``d`` constant) the loop's plant state gets ``Gamma d`` with

    Gamma = int_0^T exp(A s) ds  B_d,      B_d = [0; M^-1] in the link-velocity rows,

(``exp([[A, B_d d], [0, 0]] T)``'s last column, Van Loan, IEEE TAC 23(3), 1978), and the
deviations ``x_{k+1} = A_cl x_k + [Gamma d; 0]`` from rest. The measure is

    p(u) = max_i max_{k T <= PEAK_HORIZON}  |qm_i(k)| / e_i,

``e_i`` joint i's smallest ``max_error`` over the position scenarios (joints without one get the
smallest of the others'; none at all: 1 rad). It is what the regulation scenario's worst error
is made of on planar3 and UR5: the link deflects on the spring and the motor PD before the
integral and the payload estimate take the load over (planar3's shoulder peaks 0.14 s after the
step). ``p``'s gradient in the normalised gains ``u`` comes from the same forward differences of
the law's linearisation as the damping's (``gain_search.DIFFERENCE_STEP``), each perturbed loop
propagated to the peak's sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from seadesign.design.arm.gain_models import (
    Model,
    ParametricLaw,
    design_postures,
    link_side,
    loop_matrix,
    make_models,
    spread,
)
from seadesign.design.arm.postures import Posture
from seadesign.spec.modes import scenario_modes
from seadesign.spec.spec import Mode, Spec

Array = NDArray[np.float64]

#: How long after the step the peak is looked for (s): planar3's and UR5's links peak within
#: 0.2 s, before the integral and the payload estimate take the load over.
PEAK_HORIZON = 0.5
#: Loaded postures the measure is taken at (evenly spread over the scenarios' postures with
#: their full payload: each costs a loop per free gain and a response per step).
PERFORMANCE_POSTURES = 3


@dataclass(frozen=True)
class PayloadStep:
    """A loop at a loaded posture, the link torque ``torque`` the payload adds there and the
    per-joint weights ``1 / e_i``."""

    model: Model
    torque: Array
    weight: Array


def payload_steps(spec: Spec, law: ParametricLaw) -> list[PayloadStep]:
    """The nominal arm at up to ``PERFORMANCE_POSTURES`` postures where payloads are attached
    at their declared masses (each scenario's own), at the largest delay; empty when no
    position scenario carries a payload."""
    slots, postures = design_postures(spec)
    top = _full(postures)
    full = [
        p
        for p in postures
        if p.payload.any() and np.all(p.payload[p.payload > 0] == top[p.payload > 0])
    ]
    if not full:
        return []
    arm = link_side(spec, slots)
    delay = max(j.implementation.max_delay for j in spec.joints)
    weight = 1.0 / _error_scale(spec)
    out = []
    for p in spread(full, PERFORMANCE_POSTURES):
        empty = dataclasses.replace(p, payload=np.zeros_like(p.payload))
        torque = arm.at(p.q, p.payload)[2] - arm.at(empty.q, empty.payload)[2]
        (m,) = make_models(law, spec, ((1.0, 1.0), arm), [(1.0, 1.0)], p, [delay])
        out.append(PayloadStep(m, torque, weight))
    return out


def _full(postures: list[Posture]) -> Array:
    """The largest payload masses the postures carry (each slot's declared mass)."""
    if not postures or not postures[0].payload.size:
        return np.zeros(0)
    return np.asarray(np.max(np.array([p.payload for p in postures]), axis=0), dtype=np.float64)


def _error_scale(spec: Spec) -> Array:
    """``e_i`` of the module docstring."""
    names = [j.name for j in spec.joints]
    best = np.full(len(names), np.inf)
    for sc in spec.scenarios:
        if set(scenario_modes(spec, sc)) != {Mode.POSITION}:
            continue
        for r in sc.requirements:
            if r.get("max_error") is not None and r.get("joint") in names:
                i = names.index(r["joint"])
                best[i] = min(best[i], float(r["max_error"]))
    if not np.isfinite(best).any():
        return np.ones(len(names))
    return np.where(np.isfinite(best), best, best[np.isfinite(best)].min())


def disturbance_input(spec: Spec, step: PayloadStep) -> Array:
    """``Gamma d`` of the module docstring: the plant state a sample of the payload's torque
    adds. ``B_d``'s rows are ``M^-1``, read off ``loop.linearised_arm``'s ``A``: its
    link-velocity rows hold ``M^-1 k`` in the motor-angle columns, ``k = A[vJ, qm] / B[vJ]``."""
    import scipy.linalg

    m, n = step.model, len(spec.joints)
    A, B = m.A, m.B
    vJ, qJ, vm = 4 * np.arange(n) + 1, 4 * np.arange(n), 4 * np.arange(n) + 3
    k = A[vJ, 4 * np.arange(n) + 2] / B[vJ, np.arange(n)]
    Bd = np.zeros((A.shape[0], n))
    Bd[vm] = A[np.ix_(vm, qJ)] / k[None, :]
    aug = np.zeros((A.shape[0] + 1, A.shape[0] + 1))
    aug[:-1, :-1], aug[:-1, -1] = A, Bd @ step.torque
    return np.asarray(scipy.linalg.expm(aug * spec.sample_time)[:-1, -1], dtype=np.float64)


@dataclass(frozen=True)
class Peaks:
    """Each step's weighted peak per joint and its gradient in ``u``."""

    value: Array  # (steps * n,)
    gradient: Array  # (steps * n, d)

    @property
    def worst(self) -> float:
        return float(self.value.max()) if self.value.size else 0.0


def step_peaks(
    spec: Spec,
    law: ParametricLaw,
    steps: list[PayloadStep],
    theta_of: Callable[[Array], Array],
    u: Array,
    h: float,
) -> Peaks:
    """``p``'s terms and their forward-difference gradients (step ``h`` in ``u``)."""
    values, grads = [], []
    for s in steps:
        b = disturbance_input(spec, s)
        points = [u] + [_nudge(u, j, h) for j in range(u.size)]
        loops = np.array([loop_matrix(spec, law, s.model, theta_of(x)) for x in points])
        e = _responses(loops, b, spec.sample_time, len(spec.joints)) * s.weight[None, None, :]
        k = np.abs(e[0]).argmax(axis=0)  # each joint's peak sample, unperturbed
        cols = np.arange(e.shape[2])
        peak = e[:, k, cols]  # (d + 1, n)
        sign = np.sign(peak[0])
        values.append(np.abs(peak[0]))
        steps_u = np.array([points[j + 1] - u for j in range(u.size)]).sum(axis=1)
        grads.append(((peak[1:] - peak[0]) * sign).T / steps_u[None, :])
    if not values:
        return Peaks(np.zeros(0), np.zeros((0, u.size)))
    return Peaks(np.concatenate(values), np.vstack(grads))


def _nudge(u: Array, j: int, h: float) -> Array:
    out = u.copy()
    out[j] += h if u[j] + h <= 1.0 else -h
    return out


def _responses(loops: Array, b: Array, T: float, n: int) -> Array:
    """The link angles' deviations ``(loops, samples, n)`` after the step, every loop of
    ``loops`` (stacked ``A_cl``) driven by ``[b; 0]`` from rest."""
    N = loops.shape[1]
    steps = round(PEAK_HORIZON / T)
    x = np.zeros((loops.shape[0], N))
    drive = np.zeros(N)
    drive[: b.size] = b
    out = np.empty((loops.shape[0], steps, n))
    links = 4 * np.arange(n) + 2
    for k in range(steps):
        x = np.einsum("lij,lj->li", loops, x) + drive
        out[:, k] = x[:, links]
    return out
