"""The loop that runs: the exact discrete closed loop of one joint under its implementation
assumptions, and its certificate over the delay interval and the actuator tolerances.

The loop, per sample ``T``, with ``x = [qJ, qJ', qm, qm']`` the plant state at ``t_k``:

* the plant (Eq. 7 with the actual parameters, no disturbance), integrated exactly with the
  torque held. A delay ``d = m T + delta`` (``0 < delta <= T``) means the torque computed at
  sample ``k`` reaches the motor at ``t_k + d``: over ``[t_k, t_{k+1}]`` the motor sees
  ``u_{k-m-1}`` for ``delta`` and ``u_{k-m}`` for ``T - delta``, so (Franklin, Powell &
  Workman, *Digital Control of Dynamic Systems*, sec. 6.3.4: fractional delay)::

      x_{k+1} = Phi x_k + G_old u_{k-m-1} + G_new u_{k-m},
      G_new = int_0^{T-delta} e^{A s} ds b,   G_old = int_{T-delta}^{T} e^{A s} ds b,

  with the past torques as extra states (a delay line of ``m + 1``);
* the velocity estimate as configured: ``measured`` (the true velocity) or ``difference``,
  ``v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / T``, ``a = exp(-w_f T)``, on both angles (the
  previous angle and estimate are states);
* the discrete controller exactly as exported (``ProposedController.linear_map``: the matrix
  the step multiplies), at zero reference and without saturation.

Encoder quantisation and noise do not enter (they are bounded inputs of a linear loop, not a
change of its dynamics); saturation is covered by ``torque_limit_certificate`` in the synthesis.

Certificate: the spectral radius of that loop is at most ``exp(-min_decay_rate T)`` for every
delay in ``[0, max_delay]`` and every vertex of the tolerance box (stiffness, motor inertia and
link inertia each at ``1 +- tolerance`` times nominal, plus the nominal point). The radius is a
continuous function of the delay (the loop matrix is analytic in ``delta`` within each sample,
and continuous across sample boundaries, where ``delta = T`` of ``m`` equals ``delta = 0`` of
``m + 1``); it is evaluated on a uniform grid of ``DELAY_GRID`` points per interval plus both
ends, and refined by golden-section search around the worst grid point. Force joints carry the
free joint's position and the reference generator's free states as eigenvalues at exactly 1
(reference states, not feedback); they are counted apart, like the continuous check does.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint, ProposedController
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import NominalParameters

Array = NDArray[np.float64]

#: Delay grid points over [0, max_delay] (both ends included), before refinement. The worst case
#: of the bundled specs sits at an end of the interval; the refinement catches an interior one.
DELAY_GRID = 17
#: Golden-section iterations of the refinement (bracket shrinks by 0.618 each: 1e-4 of a grid
#: step after 20).
REFINE_ITERATIONS = 20
#: A loop eigenvalue this close to a reference mode of the generator (``slow_targets``) is that
#: mode (they come out of the loop matrix to ~1e-12; the tolerance corners do not move them:
#: the generator is part of the controller).
EXEMPT_TOL = 1e-6
#: The discrete delay margin is searched up to this many samples (beyond, "more than").
DELAY_MARGIN_SAMPLES = 8.0
#: Bisection steps for the delay margin (relative resolution 2^-30 of the search range).
DELAY_MARGIN_BISECTIONS = 30


def plant_matrices(p: NominalParameters) -> tuple[Array, Array]:
    """``x' = A x + b u`` of Eq. (7) without disturbance, ``x = [qJ, qJ', qm, qm']``."""
    J, bJ, k, m, bm = p.as_tuple()
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / J, -bJ / J, k / J, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [k / m, 0.0, -k / m, -bm / m],
        ]
    )
    return A, np.array([0.0, 1.0 / J, 0.0, 0.0])


@dataclass(frozen=True)
class Actuator:
    """A linear SEA the loop is closed around: ``x' = A x + b u`` with the angles
    ``[qJ, qm] = angles @ x``, the velocities ``[qJ', qm'] = rates @ x`` and the spring torque
    ``tau_s = torque @ x``."""

    A: Array
    b: Array
    angles: Array
    rates: Array
    torque: Array

    @classmethod
    def free(cls, p: NominalParameters) -> Actuator:
        """The joint on its own: the link free (Eq. 7)."""
        A, b = plant_matrices(p)
        sel = np.eye(4)
        return cls(A, b, sel[[0, 2]], sel[[1, 3]], p.stiffness * (sel[0] - sel[2]))

    @classmethod
    def locked(cls, p: NominalParameters) -> Actuator:
        """The link against a rigid environment (``qm = 0``): motor and spring, ``x = [qJ, qJ']``;
        the environment's reaction is the mismatched disturbance the observer estimates."""
        J, bJ, k = p.motor_inertia, p.motor_damping, p.stiffness
        A = np.array([[0.0, 1.0], [-k / J, -bJ / J]])
        return cls(
            A,
            np.array([0.0, 1.0 / J]),
            np.array([[1.0, 0.0], [0.0, 0.0]]),
            np.array([[0.0, 1.0], [0.0, 0.0]]),
            np.array([k, 0.0]),
        )


def _augmented(A: Array, B: Array) -> Array:
    """``[[A, B], [0, 0]]`` for ``B`` of shape (n,) or (n, m)."""
    n = A.shape[0]
    B2 = B.reshape(n, -1)
    M = np.zeros((n + B2.shape[1], n + B2.shape[1]))
    M[:n, :n], M[:n, n:] = A, B2
    return M


@functools.lru_cache(maxsize=64)
def _exp_period(key: bytes, size: int, T: float) -> Array:
    """``exp([[A, B], [0, 0]] T)`` of the plant whose augmented generator (``size`` square) has
    the bytes ``key`` (the same for every delay of one plant: computed once)."""
    M = np.frombuffer(key, dtype=np.float64).reshape(size, size)
    return np.asarray(scipy.linalg.expm(M * T), dtype=np.float64)


def delayed_hold(A: Array, B: Array, T: float, delta: float) -> tuple[Array, Array, Array]:
    """``(Phi, G_new, G_old)`` of one period with the input switching at ``delta`` (module
    docstring), from exponentials of the augmented generator ``[[A, B], [0, 0]]``. ``B`` is a
    vector (one joint's torque: the G are vectors) or an (n, m) matrix (m torques switching
    together, the coupled arm of ``design.arm.loop``: the G are (n, m))."""
    n = A.shape[0]
    M = _augmented(A, B)
    E_T = _exp_period(M.tobytes(), M.shape[0], T)
    E_new = scipy.linalg.expm(M * (T - delta)) if delta > 0.0 else E_T
    cols = slice(n, None) if B.ndim == 2 else n
    return E_T[:n, :n], E_new[:n, cols], E_T[:n, cols] - E_new[:n, cols]


def split_delay(delay: float, T: float) -> tuple[int, float]:
    """``delay = m T + delta`` with ``0 < delta <= T`` (``delta = 0`` only for no delay): over
    a period the motor sees ``u_{k-m-1}`` for ``delta`` and ``u_{k-m}`` for ``T - delta``."""
    if delay < 0.0:
        raise ValueError(f"delay must be >= 0, got {delay}")
    m = math.floor(delay / T)
    delta = delay - m * T
    if m > 0 and delta <= 1e-12 * T:  # a whole number of samples: delta = T of m - 1
        m, delta = m - 1, T
    return m, delta


@dataclass(frozen=True)
class ControllerMap:
    """The controller as a linear system (``ProposedController.linear_map``)."""

    Ac: Array
    Bc: Array
    Rc: Array
    Cc: Array
    Dc: Array
    Ec: Array

    @classmethod
    def of(cls, joint: DiscreteJoint) -> ControllerMap:
        return cls(*ProposedController([joint]).linear_map())


@dataclass(frozen=True)
class SampledLoop:
    """``s_{k+1} = A s_k + B r_k + Bn n_k`` over the loop's state ``[x, u_{k-1}, ...,
    u_{k-m-1}, (q_prev, v_prev), S]``; ``u_k = U s_k + Ur r_k + Un n_k`` the torque computed at
    sample k; ``n_k = [n_J, n_m]`` the errors of the two angle measurements (quantisation and
    noise), which also enter the differenced velocities."""

    A: Array
    B: Array
    U: Array
    Ur: Array
    plant_states: int
    Bn: Array
    Un: Array

    def output(self, row: Array) -> Array:
        """A row of the plant state (e.g. ``Actuator.torque``) as a row of the loop state."""
        out = np.zeros(self.A.shape[0])
        out[: self.plant_states] = row
        return out


def sampled_loop(
    act: Actuator, T: float, delay: float, ctrl: ControllerMap, impl: Implementation
) -> SampledLoop:
    """The exact discrete closed loop of the module docstring."""
    m, delta = split_delay(delay, T)
    Phi, G_new, G_old = delayed_hold(act.A, act.b, T, delta)
    n = act.A.shape[0]
    nd = m + 1
    differenced = impl.velocity == "difference"
    ne = 4 if differenced else 0
    nS = ctrl.Ac.shape[0]
    N = n + nd + ne + nS
    iW, iE, iS = n, n + nd, n + nd + ne
    eye = np.eye(N)
    angles = np.zeros((2, N))
    angles[:, :n] = act.angles
    # Measurement y_k = Y @ s_k, [qJ, qJ', qm, qm'] with the velocities as estimated at k.
    Y = np.zeros((4, N))
    Y[[0, 2]] = angles
    Yn = np.zeros((4, 2))  # the measurement errors' share of y_k
    Yn[0, 0] = Yn[2, 1] = 1.0
    if differenced:
        a = math.exp(-impl.velocity_filter * T)
        for c in range(2):  # v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / T
            Y[2 * c + 1] = a * eye[iE + 2 + c] + (1.0 - a) / T * (angles[c] - eye[iE + c])
            Yn[2 * c + 1, c] = (1.0 - a) / T
    else:
        Y[[1, 3], :n] = act.rates
    U = ctrl.Cc @ eye[iS:] + ctrl.Dc @ Y  # u_k = U s_k + Ec r_k + Un n_k
    Un = ctrl.Dc @ Yn
    nr = ctrl.Ec.shape[1]
    old = eye[iW + m]  # u_{k-m-1}
    A = np.zeros((N, N))
    B = np.zeros((N, nr))
    Bn = np.zeros((N, 2))
    if m == 0:  # u_{k-m} = u_k
        A[:n] = Phi @ eye[:n] + np.outer(G_old, old) + np.outer(G_new, U[0])
        B[:n] = np.outer(G_new, ctrl.Ec[0])
        Bn[:n] = np.outer(G_new, Un[0])
    else:
        A[:n] = Phi @ eye[:n] + np.outer(G_old, old) + np.outer(G_new, eye[iW + m - 1])
    A[iW], B[iW], Bn[iW] = U[0], ctrl.Ec[0], Un[0]
    for i in range(1, nd):
        A[iW + i] = eye[iW + i - 1]
    if differenced:  # the estimator keeps the measured angles and its own estimates
        A[iE], A[iE + 1] = angles[0], angles[1]
        A[iE + 2], A[iE + 3] = Y[1], Y[3]
        Bn[iE : iE + 2] = np.eye(2)
        Bn[iE + 2], Bn[iE + 3] = Yn[1], Yn[3]
    A[iS:] = ctrl.Ac @ eye[iS:] + ctrl.Bc @ Y
    B[iS:] = ctrl.Rc
    Bn[iS:] = ctrl.Bc @ Yn
    return SampledLoop(A, B, U, ctrl.Ec, n, Bn, Un)


def closed_loop(
    A: Array, b: Array, T: float, delay: float, ctrl: ControllerMap, impl: Implementation
) -> Array:
    """The closed-loop matrix of the free joint with plant matrices ``A``, ``b`` (Eq. 7)."""
    sel = np.eye(4)
    act = Actuator(A, b, sel[[0, 2]], sel[[1, 3]], np.zeros(4))
    return sampled_loop(act, T, delay, ctrl, impl).A


def slow_targets(
    joint: DiscreteJoint,
    min_decay_rate: float,
    p: NominalParameters | None = None,
    free: bool = True,
) -> Array:
    """The reference modes slower than ``min_decay_rate`` of a force joint (position joints
    have none): its generator's (the eigenvalues of ``Phi_g``: the free link it models and its
    anchor) and, with the link free, the actual link's own (position at 1, velocity at
    ``exp(-b_m / m T)`` for the parameters ``p``: a force loop holds the spring torque, not the
    link's motion). They are reference states, not feedback: only modes that sit on one of
    them (``EXEMPT_TOL``) are exempt from the decay requirement."""
    if joint.n_generator == 0:
        return np.zeros(0, dtype=np.complex128)
    z = list(np.linalg.eigvals(joint.Phi_g))
    if free and p is not None:
        z += [1.0, math.exp(-p.link_damping / p.link_inertia * joint.sample_time)]
    arr = np.array(z, dtype=np.complex128)
    return np.asarray(arr[np.abs(arr) > math.exp(-min_decay_rate * joint.sample_time)])


def spectral_radius(Acl: Array, slow: Array) -> float:
    """Largest |eigenvalue| apart from those that are the ``slow`` reference modes (an
    eigenvalue within ``EXEMPT_TOL`` of one, nearest first; a reference mode that the loop
    does not have exempts nothing)."""
    lam = list(np.linalg.eigvals(Acl))
    for z in slow:
        if not lam:
            break
        i = int(np.argmin([abs(x - z) for x in lam]))
        if abs(lam[i] - z) <= EXEMPT_TOL:
            lam.pop(i)
    return float(max(abs(x) for x in lam)) if lam else 0.0


def vertices(nominal: NominalParameters, impl: Implementation) -> list[NominalParameters]:
    """The nominal point and the corners of the tolerance box (stiffness, motor and link
    inertia; the dampings stay nominal)."""
    tol = impl.tolerance
    out = [nominal]
    signs = product((-1.0, 1.0), repeat=3)
    for sk, sJ, sm in signs:
        p = NominalParameters(
            motor_inertia=nominal.motor_inertia * (1.0 + sJ * tol.motor_inertia),
            motor_damping=nominal.motor_damping,
            stiffness=nominal.stiffness * (1.0 + sk * tol.stiffness),
            link_inertia=nominal.link_inertia * (1.0 + sm * tol.link_inertia),
            link_damping=nominal.link_damping,
        )
        if p not in out:
            out.append(p)
    return out


@dataclass(frozen=True)
class SampledCertificate:
    """The sampled loop's worst case over the delay interval and the tolerance box."""

    worst_radius: float  # spectral radius
    limit: float  # exp(-min_decay_rate T)
    worst_delay: float  # s
    worst_parameters: NominalParameters
    nominal_zero_delay_radius: float
    delay_margin: float  # s: largest delay with the nominal loop stable (inf: beyond the search)
    max_delay: float
    min_decay_rate: float
    sample_time: float
    worst_environment: str = "free"  # "free" link, or "rigid" environment (force joints)

    @property
    def holds(self) -> bool:
        return self.worst_radius <= self.limit

    @property
    def worst_decay_rate(self) -> float:
        """``-ln(rho) / T``: the decay rate the worst case keeps (negative: it diverges)."""
        if self.worst_radius == 0.0:
            return math.inf
        return (
            -math.log(self.worst_radius) / self.sample_time
            if self.worst_radius < math.inf
            else -math.inf
        )

    def summary(self) -> str:
        p = self.worst_parameters
        return (
            f"worst spectral radius {self.worst_radius:.6g} (decay {self.worst_decay_rate:.4g} "
            f"1/s) vs {self.limit:.6g} (min_decay_rate {self.min_decay_rate:g} 1/s) at delay "
            f"{self.worst_delay * 1e3:.4g} ms, k {p.stiffness:.6g}, J {p.motor_inertia:.6g}, "
            f"m {p.link_inertia:.6g}"
            + (", link against a rigid environment" if self.worst_environment == "rigid" else "")
            + "; discrete delay margin "
            + (
                f"{self.delay_margin * 1e3:.4g} ms"
                if math.isfinite(self.delay_margin)
                else f"> {DELAY_MARGIN_SAMPLES:g} samples"
            )
        )


def _actuator(p: NominalParameters, kind: str) -> Actuator:
    return Actuator.free(p) if kind == "free" else Actuator.locked(p)


def _rho_of(
    p: NominalParameters,
    kind: str,
    T: float,
    ctrl: ControllerMap,
    impl: Implementation,
    slow: Array,
) -> Any:
    act = _actuator(p, kind)

    def rho(d: float) -> float:
        return spectral_radius(sampled_loop(act, T, d, ctrl, impl).A, slow)

    return rho


def _refine(rho: Any, lo: float, hi: float) -> tuple[float, float]:
    """Golden-section search for the largest ``rho`` in ``[lo, hi]``: (radius, delay)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    rc, rd = rho(c), rho(d)
    for _ in range(REFINE_ITERATIONS):
        if rc >= rd:
            hi, d, rd = d, c, rc
            c = hi - g * (hi - lo)
            rc = rho(c)
        else:
            lo, c, rc = c, d, rd
            d = lo + g * (hi - lo)
            rd = rho(d)
    return (rc, c) if rc >= rd else (rd, d)


def delay_margin(
    p: NominalParameters,
    kind: str,
    T: float,
    ctrl: ControllerMap,
    impl: Implementation,
    slow: Array,
) -> float:
    """Largest delay for which the loop (parameters ``p``) is stable, scanning from 0 in
    quarter samples up to ``DELAY_MARGIN_SAMPLES`` and bisecting the first crossing (inf if it
    never crosses; 0 if unstable without delay); ``kind`` free or rigid (environment)."""
    act = _actuator(p, kind)

    def stable(d: float) -> bool:
        return spectral_radius(sampled_loop(act, T, d, ctrl, impl).A, slow) < 1.0

    if not stable(0.0):
        return 0.0
    step = T / 4.0
    lo = 0.0
    while lo < DELAY_MARGIN_SAMPLES * T:
        hi = lo + step
        if not stable(hi):
            for _ in range(DELAY_MARGIN_BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stable(mid) else (lo, mid)
            return lo
        lo = hi
    return math.inf


def certify(
    joint: DiscreteJoint, nominal: NominalParameters, impl: Implementation
) -> SampledCertificate:
    """The sampled-loop certificate of one joint (module docstring): the free joint, and for a
    force joint also the link against a rigid environment (the loop its force figures use)."""
    T = joint.sample_time
    ctrl = ControllerMap.of(joint)

    def slow(p: NominalParameters, kind: str) -> Array:
        return slow_targets(joint, impl.min_decay_rate, p, kind == "free")

    kinds = ("free", "rigid") if joint.mode.value == "force" else ("free",)
    # Every corner on the delay grid, then the golden-section refinement around the worst grid
    # point (measured: equal to a 401-point grid on every bundled joint).
    grid = np.linspace(0.0, impl.max_delay, DELAY_GRID) if impl.max_delay > 0 else np.zeros(1)
    worst: tuple[float, float, NominalParameters, int, str] = (-math.inf, 0.0, nominal, 0, "free")
    for kind in kinds:
        for p in vertices(nominal, impl):
            rho = _rho_of(p, kind, T, ctrl, impl, slow(p, kind))
            vals = [rho(float(d)) for d in grid]
            i = int(np.argmax(vals))
            if vals[i] > worst[0]:
                worst = (vals[i], float(grid[i]), p, i, kind)
    if grid.size > 1:
        i = worst[3]
        lo, hi = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, grid.size - 1)])
        r, d = _refine(_rho_of(worst[2], worst[4], T, ctrl, impl, slow(worst[2], worst[4])), lo, hi)
        if r > worst[0]:
            worst = (r, d, worst[2], i, worst[4])
    free0 = sampled_loop(Actuator.free(nominal), T, 0.0, ctrl, impl).A
    r0 = spectral_radius(free0, slow(nominal, "free"))
    margin = min(delay_margin(nominal, k, T, ctrl, impl, slow(nominal, k)) for k in kinds)
    return SampledCertificate(
        worst_radius=worst[0],
        limit=math.exp(-impl.min_decay_rate * T),
        worst_delay=worst[1],
        worst_parameters=worst[2],
        nominal_zero_delay_radius=r0,
        delay_margin=margin,
        worst_environment=worst[4],
        max_delay=impl.max_delay,
        min_decay_rate=impl.min_decay_rate,
        sample_time=T,
    )
