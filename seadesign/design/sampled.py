"""The loop that runs: the exact discrete closed loop of one joint under its implementation
assumptions, and its spectrum apart from the reference modes (its certificate over the delay
interval and the actuator tolerances: ``sampled_certificate``).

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
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint, ProposedController
from seadesign.spec.implementation import Implementation
from seadesign.spec.spec import NominalParameters

Array = NDArray[np.float64]

#: A loop eigenvalue this close to a reference mode of the generator (``slow_targets``) is that
#: mode (they come out of the loop matrix to ~1e-12; the tolerance corners do not move them:
#: the generator is part of the controller).
EXEMPT_TOL = 1e-6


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
class LinearSEA:
    """A linear SEA the loop is closed around: ``x' = A x + b u`` with the angles
    ``[qJ, qm] = angles @ x``, the velocities ``[qJ', qm'] = rates @ x`` and the spring torque
    ``tau_s = torque @ x``."""

    A: Array
    b: Array
    angles: Array
    rates: Array
    torque: Array

    @classmethod
    def free(cls, p: NominalParameters) -> LinearSEA:
        """The joint on its own: the link free (Eq. 7)."""
        A, b = plant_matrices(p)
        sel = np.eye(4)
        return cls(A, b, sel[[0, 2]], sel[[1, 3]], p.stiffness * (sel[0] - sel[2]))

    @classmethod
    def locked(cls, p: NominalParameters) -> LinearSEA:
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


@functools.lru_cache(maxsize=2048)
def _exp_period(key: bytes, size: int, T: float) -> Array:
    """``exp([[A, B], [0, 0]] T)`` of the plant whose augmented generator (``size`` square) has
    the bytes ``key``: the period's (the same for every delay of one plant) and each part of a
    period a delay splits off (the same for every controller closed around that plant: the
    designs ``--adjust`` compares share them; ``adjustment``)."""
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
    E_new = _exp_period(M.tobytes(), M.shape[0], T - delta) if delta > 0.0 else E_T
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

    @property
    def stored_torque(self) -> int:
        """The index in the stored state ``S = [z, g, x_prev, u_prev, r_prev]`` of the torque
        the step stores (one joint: ``u_prev``, just before the reference's ``Rc.shape[1]``
        entries), which the controller keeps as applied (clipped)."""
        return int(self.Ac.shape[0] - self.Rc.shape[1] - 1)


@dataclass(frozen=True)
class SampledLoop:
    """``s_{k+1} = A s_k + B r_k + Bn n_k`` over the loop's state ``[x, u_{k-1}, ...,
    u_{k-m-1}, (q_prev, v_prev), S]``; ``u_k = U s_k + Ur r_k + Un n_k`` the torque computed at
    sample k; ``n_k = [n_J, n_m]`` the errors of the two angle measurements (quantisation and
    noise), which also enter the differenced velocities. ``Bu`` is where the torque applied at
    sample k enters the next state (the plant without delay, the delay line, the controller's
    stored torque): a torque clipped to ``u`` adds ``Bu (u - u_k)`` (``running_bench``)."""

    A: Array
    B: Array
    U: Array
    Ur: Array
    plant_states: int
    Bn: Array
    Un: Array
    Bu: Array

    def output(self, row: Array) -> Array:
        """A row of the plant state (e.g. ``LinearSEA.torque``) as a row of the loop state."""
        out = np.zeros(self.A.shape[0])
        out[: self.plant_states] = row
        return out


def sampled_loop(
    act: LinearSEA, T: float, delay: float, ctrl: ControllerMap, impl: Implementation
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
    Bu = np.zeros(N)
    if m == 0:
        Bu[:n] = G_new
    Bu[iW] = 1.0
    Bu[iS + ctrl.stored_torque] = 1.0
    return SampledLoop(A, B, U, ctrl.Ec, n, Bn, Un, Bu)


def closed_loop(
    A: Array, b: Array, T: float, delay: float, ctrl: ControllerMap, impl: Implementation
) -> Array:
    """The closed-loop matrix of the free joint with plant matrices ``A``, ``b`` (Eq. 7)."""
    sel = np.eye(4)
    act = LinearSEA(A, b, sel[[0, 2]], sel[[1, 3]], np.zeros(4))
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
