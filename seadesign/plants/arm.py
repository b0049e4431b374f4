"""The simulated plant: an n-link planar arm in a vertical plane with an SEA at every joint.

Per joint i (joint side of the gearing), with the link-side dynamics of the whole chain
(``seadesign.plants.symbolic`` derives them):

    J qJ'' + bJ qJ' + f_motor(qJ') + tau_h = u - tau_s,          tau_s = k (qJ - qm),
    M(qm) qm'' + C(qm, qm') qm' + g(qm) + bm qm' + f_link(qm') = tau_s + J_tip(qm)^T F_contact,
    tau_h' = sigma (qJ' - |qJ'| tau_h / tau_h_max),

the per-joint form of Eq. (7) (``J qJ'' + bJ qJ' = u - k (qJ - qm)``, ``m qm'' + bm qm' =
k (qJ - qm)``) with the coupled rigid-body link side, smoothed Stribeck friction, Dahl gearbox
hysteresis and a Kelvin-Voigt ball contact at the tip.

State ``x = [qJ (n), qJ' (n), qm (n), qm' (n), tau_h (n)]``; input ``u`` (n motor torques, N m),
held constant over each controller period ``dt`` (zero-order hold, as a real drive); payload
masses ``w`` (kg, one per ``ArmParameters.payload_slots`` entry, 0 = not attached), a run-time
input so that a payload can be attached mid-simulation without rebuilding anything.

Integration is classical RK4 with a fixed step ``dt / substeps``:

* deterministic: the same inputs give bit-identical trajectories, with no error-controller
  decisions that depend on the state (which adaptive steppers make, and which make runs hard to
  compare and to reproduce);
* matched to the sampled controller: the step boundaries are the sampling instants, so the
  zero-order-held input is exact and no step straddles an input change;
* cheap: the whole period (``substeps`` RK4 steps, 4 evaluations each) is one expanded CasADi SX
  Function evaluated through a preallocated ``FunctionBuffer``, a few microseconds per call.

The price of a fixed step is that it must resolve the fastest plant mode: for every eigenvalue
lambda of the linearised plant, ``lambda dt / substeps`` must lie well inside RK4's stability
region (which reaches |h lambda| ~ 2.8 on the imaginary and the negative real axis). The fast
modes are the spring modes ``sqrt(k / J)`` (motor side) and ``sqrt(k / M)`` (link side), the
ball contact ``sqrt(K |J_tip|^2 / M)`` while touching, the Dahl element ``sqrt(sigma / J)`` and
the steep friction region ``Fs / (v_eps J)`` (a fast real mode). ``Arm.suggest_substeps``
computes them from the linearisation and returns a number that keeps ``|lambda| h`` below
``RK4_SAFE_STEP``, except for the overdamped modes that the contact friction's slope adds: they
decay within a substep whatever RK4 does to them, so they need stability only, ``|lambda| h <=
RK4_DECAY_STEP`` (see there).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from seadesign.plants.compiled import Lifted, compiled, lifted, rk4_step
from seadesign.plants.parameters import ArmParameters, PlantSizes
from seadesign.plants.symbolic import ArmSymbolic, build_arm

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: Largest ``|lambda| dt / substeps`` that ``suggest_substeps`` allows for an eigenvalue lambda
#: of the linearised plant. RK4 is stable up to ~2.8 along both axes; 0.5 leaves a factor of
#: more than 5 for the configurations and contact directions that the sampled linearisations
#: miss, and the fastest mode is then also resolved accurately (RK4's amplitude error for an
#: undamped mode at |h lambda| = 0.5 is ~1e-4 per step, against ~1e-2 at 1.0).
RK4_SAFE_STEP = 0.5

#: RK4's stability region ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` contains every ``z`` with
#: ``|z| <= RK4_DECAY_RADIUS`` within ``arccos(OVERDAMPED)`` (25.8 deg) of the negative real axis
#: (the radius is smallest on the axis itself, where it is 2.7853; 2.80 at 8 deg, 2.85 at 25 deg).
RK4_DECAY_RADIUS = 2.785

#: Damping ratio ``-Re(lambda) / |lambda|`` from which a mode counts as overdamped (the cone of
#: RK4_DECAY_RADIUS). The contact friction's modes are real (ratio 1) on the bundled specs.
OVERDAMPED = 0.9

#: Safety factor on the overdamped modes' step: stable up to twice the friction slope that
#: ``fastest_mode`` assumes (a normal force of twice ``normal_force_bound``, itself
#: ``FRICTION_FORCE_MARGIN`` times the largest contact-force reference of a scenario).
DECAY_MARGIN = 2.0

#: Largest ``|lambda| dt / substeps`` for the overdamped modes that the contact friction's slope
#: adds (the stuck tip's tangential damping ``mu F_n / v_eps``, up to ~9000 1/s on planar3's
#: balls): RK4 need not resolve a mode that decays to 28 % per substep (exactly: 25 %), only keep
#: it stable. The contact-free modes, the joints' friction included, keep RK4_SAFE_STEP (the
#: Dahl element's rate at speed is not in the linearisation).
RK4_DECAY_STEP = RK4_DECAY_RADIUS / DECAY_MARGIN

#: Configurations sampled by ``suggest_substeps`` besides the stretched arm (qm = 0): the inertia
#: seen by the link-side modes depends on the configuration (smallest when the arm is folded).
SUGGEST_SAMPLES = 32

#: Tangent directions sampled by ``sampled_modes`` for the contact friction's slope (the tangent
#: depends on where the tip touches the ball, which the linearisation at rest does not know).
FRICTION_DIRECTIONS = 16

#: Seed of those samples (the suggestion is a deterministic function of the parameters).
SUGGEST_SEED = 20240607


@dataclass(frozen=True)
class ArmOutputs:
    """Derived signals at one state (numpy arrays; n joints).

    ``motor_acceleration`` qJ'' and ``link_acceleration`` qm'' (rad/s^2); ``spring_torque``
    ``k (qJ - qm)`` (N m); ``points`` (n + 1, 2): base (the origin), joints and tip in the
    plane (m); ``tip_velocity`` (2, m/s); ``contact_force`` (2, N): force of the ball on the
    tip; ``energy`` (J): kinetic energy of motors and links + gravity potential (zero at the base
    height) + spring potential (the contact's and the hysteresis element's stored energy are not
    included); ``hysteresis_torque`` tau_h (N m).
    """

    motor_acceleration: Array
    link_acceleration: Array
    spring_torque: Array
    points: Array
    tip_velocity: Array
    contact_force: Array
    energy: float
    hysteresis_torque: Array


def _vector(value: ArrayLike, size: int, name: str) -> Array:
    out = np.asarray(value, dtype=np.float64).reshape(-1)
    if out.shape != (size,):
        raise ValueError(f"{name} needs {size} values, got shape {np.shape(value)}")
    return out


@lru_cache(maxsize=16)
def _period(params: ArmParameters, dt: float, substeps: int) -> tuple[Any, Lifted | None]:
    """The period's Function and its compiled template (``plants.compiled.lifted``), once per
    parameter set and sampling (the scenarios of one sweep sample share them)."""
    f = rk4_step(build_arm(params), dt, substeps)
    return f, lifted(f)


class Arm(PlantSizes):
    """The simulated arm: ``step`` advances one controller period ``dt`` with ``u`` held.

    Build cost: the symbolic derivation (cached per parameter set) and one expanded SX Function
    of the period, tens of milliseconds for n = 3. ``step`` reuses preallocated buffers, so one
    Arm must not be stepped from several threads at once.
    """

    def __init__(self, params: ArmParameters, dt: float, substeps: int | None = None) -> None:
        """``substeps`` RK4 steps per ``dt``; None = ``suggest_substeps(params, dt)``."""
        self.params = params
        self.dt, self.substeps = Arm.period(params, dt, substeps)
        self._sym: ArmSymbolic = build_arm(params)
        n, P = params.n_joints, params.n_payloads
        period, self._lifted = _period(params, self.dt, self.substeps)
        self._x_in = np.zeros(5 * n)
        self._u_in = np.zeros(n)
        self._w_in = np.zeros(P)
        self._x_out = np.zeros(5 * n)
        # One compiled template for every parameter set of this structure (a sweep's samples
        # compile nothing), else a compiled Function of these numbers, else CasADi's VM.
        if self._lifted is not None:
            self._eval = self._lifted.bind([self._x_in, self._u_in, self._w_in], [self._x_out])
            return
        self._step_fn = compiled(period)
        # The buffer holds raw pointers into the arrays above: both live as long as self. Typed
        # Any: casadi's stub declares a byte-size argument that the binding takes from the
        # memoryview itself (and refuses if given).
        buffer: Any
        buffer, self._eval = self._step_fn.buffer()
        buffer.set_arg(0, self._x_in.data)
        buffer.set_arg(1, self._u_in.data)
        buffer.set_arg(2, self._w_in.data)
        buffer.set_res(0, self._x_out.data)
        self._buffer = buffer

    def __reduce__(self) -> tuple[type[Arm], tuple[ArmParameters, float, int]]:
        """Pickle (and copy) by rebuilding: the CasADi buffer holds raw pointers."""
        return (Arm, (self.params, self.dt, self.substeps))

    # ------------------------------------------------------------------------------------------
    # Simulation

    def step(self, x: Array, u: Array, payload: Array | None = None) -> Array:
        """The state one period ``dt`` later, ``u`` (and ``payload``) held constant.

        The hot path: inputs are copied into preallocated buffers (numpy checks that the shapes
        broadcast; pass float64 arrays of the right sizes), one CasADi evaluation, a copy out.
        ``payload`` None = no payload attached.
        """
        self._x_in[:] = x
        self._u_in[:] = u
        if self._w_in.size:
            self._w_in[:] = 0.0 if payload is None else payload
        self._eval()
        return self._x_out.copy()

    def native(self) -> tuple[int, NDArray[np.float64]] | None:
        """The compiled period for a compiled caller: the address of the template's
        ``seadesign_points`` and its constants (``plants.compiled.lifted``), or None."""
        if self._lifted is None:
            return None
        return self._lifted.address, self._lifted.constants

    def derivative(self, x: ArrayLike, u: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """The ODE's right-hand side ``x'`` (5n)."""
        return self._flat(self._sym.ode(*self._args(x, u, payload)))

    def outputs(self, x: ArrayLike, u: ArrayLike, payload: ArrayLike | None = None) -> ArmOutputs:
        """Accelerations, spring torques, geometry, contact force and energy at ``(x, u)``."""
        res = self._sym.outputs(*self._args(x, u, payload))
        return ArmOutputs(
            motor_acceleration=self._flat(res[0]),
            link_acceleration=self._flat(res[1]),
            spring_torque=self._flat(res[2]),
            points=np.array(res[3], dtype=np.float64),
            tip_velocity=self._flat(res[4]),
            contact_force=self._flat(res[5]),
            energy=float(res[6]),
            hysteresis_torque=self._flat(res[7]),
        )

    def contact_forces(self, states: ArrayLike) -> Array:
        """``outputs(x, 0).contact_force`` for every row ``x`` of ``states`` (N, 5n), no
        payload: (N, 2), N. One mapped evaluation (a call per row costs ~100 us of argument
        conversions); the force depends on the link angles and velocities only."""
        X = np.asarray(states, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_states:
            raise ValueError(f"states needs shape (N, {self.n_states}), got {X.shape}")
        N = X.shape[0]
        f = self._sym.outputs.map(N)
        res = f(X.T, np.zeros((self.n_joints, N)), np.zeros((self.n_payloads, N)))
        return np.array(res[5], dtype=np.float64).T.reshape(N, 2)

    def measurement(self, x: ArrayLike) -> Array:
        """``y = [qJ, qJ', qm, qm']`` per joint (length 4n, the convention of results.py)."""
        n = self.n_joints
        xv = _vector(x, 5 * n, "x")
        return np.asarray(xv[: 4 * n].reshape(4, n).T.reshape(-1), dtype=np.float64)

    def rest_state(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """Static equilibrium at link angles ``qm``: zero velocities, zero hysteresis torque and
        the spring deflection that holds the arm, ``k (qJ - qm) = g(qm) - J_tip^T F(qm)`` (the
        contact force at zero velocity if the tip touches the ball). It is at rest under the
        input ``holding_torque(qm, payload)``."""
        n = self.n_joints
        q = _vector(qm, n, "qm")
        k = np.array([a.stiffness for a in self.params.actuators])
        qJ = q + self.holding_torque(q, payload) / k
        return np.concatenate([qJ, np.zeros(n), q, np.zeros(n), np.zeros(n)])

    def holding_torque(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """The motor torques that keep ``rest_state(qm, payload)`` at rest (the static load)."""
        return self._flat(self._sym.static_load(_vector(qm, self.n_joints, "qm"), self._w(payload)))

    # ------------------------------------------------------------------------------------------
    # Link-side model, for callers choosing nominal parameters and for checks

    def mass_matrix(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """``M(qm)`` (n, n), link side, payload included."""
        M = self._sym.mass_matrix(_vector(qm, self.n_joints, "qm"), self._w(payload))
        return np.array(M, dtype=np.float64)

    def link_inertia_diagonal(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """The diagonal of ``M(qm)``: the inertia each joint sees with the others held (a
        natural choice of nominal link inertia, ``link_inertia`` of Eq. 7)."""
        return np.asarray(np.diag(self.mass_matrix(qm, payload)), dtype=np.float64)

    def gravity_torque(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """``g(qm) = dV/dqm`` (n), payload included."""
        return self._flat(self._sym.gravity(_vector(qm, self.n_joints, "qm"), self._w(payload)))

    def coriolis(self, qm: ArrayLike, vm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """``C(qm, qm') qm'`` (n): Coriolis and centrifugal torques at link velocities ``vm``
        (``M qm'' + C qm' + g = tau``), payload included."""
        n = self.n_joints
        return self._flat(
            self._sym.coriolis(_vector(qm, n, "qm"), _vector(vm, n, "vm"), self._w(payload))
        )

    def gravity_stiffness(self, qm: ArrayLike, payload: ArrayLike | None = None) -> Array:
        """``dg/dqm`` (n, n), payload included: what gravity adds to the link side's stiffness
        when the arm is linearised at ``qm`` (``M dq'' + dg/dq dq = k (dqJ - dq)``)."""
        G = self._sym.gravity_stiffness(_vector(qm, self.n_joints, "qm"), self._w(payload))
        return np.array(G, dtype=np.float64)

    def points(self, qm: ArrayLike) -> Array:
        """Base, joints and tip in the plane, (n + 1, 2)."""
        return np.array(self._sym.kinematics(_vector(qm, self.n_joints, "qm"))[0])

    def tip_jacobian(self, qm: ArrayLike) -> Array:
        """``d tip / d qm`` (2, n)."""
        return np.array(self._sym.kinematics(_vector(qm, self.n_joints, "qm"))[1])

    # ------------------------------------------------------------------------------------------
    # Choosing the substeps

    @staticmethod
    def sampled_modes(params: ArmParameters) -> Iterator[tuple[ComplexArray, bool]]:
        """Eigenvalues of the plant linearised at static equilibrium, over the stretched arm
        and SUGGEST_SAMPLES seeded random configurations, without payload, each array with
        whether it includes the contact friction's slope.

        With a ball, its stiffness and damping are added in the worst direction at every
        sample, whether or not the tip touches there: ``K J_tip^T J_tip`` and ``D J_tip^T
        J_tip`` bound ``K J_tip^T n n^T J_tip`` (and the same for D) for every normal n.

        With contact friction, the slope of its tanh at zero slip is a damping ``D_t = mu F_n
        / v_eps`` on the slip velocity ``v_s = c^T qm'``, ``c = J_tip^T t - r 1`` (tangent t,
        tip radius r), with ``F_n`` the ball's ``normal_force_bound`` (default ``K (R + r)``).
        It is added for FRICTION_DIRECTIONS tangents evenly spread over the circle (on top of
        the ball's worst-direction terms), one array (flagged True) per tangent.
        """
        sym = build_arm(params)
        n = params.n_joints
        rng = np.random.default_rng(SUGGEST_SEED)
        configs = np.vstack([np.zeros(n), rng.uniform(-math.pi, math.pi, (SUGGEST_SAMPLES, n))])
        no_payload = np.zeros(params.n_payloads)
        rows, cols_q, cols_v = slice(3 * n, 4 * n), slice(2 * n, 3 * n), slice(3 * n, 4 * n)
        for q in configs:
            A = np.array(sym.linearisation(q), dtype=np.float64)
            b = params.ball
            if b is not None:
                M = np.array(sym.mass_matrix(q, no_payload))
                Jt = np.array(sym.kinematics(q)[1])
                G = np.linalg.solve(M, Jt.T @ Jt)
                A[rows, cols_q] -= b.stiffness * G
                A[rows, cols_v] -= b.damping * G
                if b.has_friction:
                    normal = b.normal_force_bound or b.stiffness * (b.radius + params.tip_radius)
                    slope = b.friction * normal / b.slip_velocity
                    for k in range(FRICTION_DIRECTIONS):
                        angle = 2.0 * math.pi * k / FRICTION_DIRECTIONS
                        c = Jt.T @ np.array([math.cos(angle), math.sin(angle)]) - params.tip_radius
                        Af = A.copy()
                        Af[rows, cols_v] -= slope * np.linalg.solve(M, np.outer(c, c))
                        yield np.linalg.eigvals(Af).astype(np.complex128), True
            yield np.linalg.eigvals(A).astype(np.complex128), False

    @staticmethod
    def period(params: ArmParameters, dt: float, substeps: int | None) -> tuple[float, int]:
        """``(dt, substeps)`` checked (``dt`` finite and > 0, ``substeps`` an integer >= 1;
        None: ``suggest_substeps``): the sampling of any plant of ``params``."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        if substeps is None:
            substeps = Arm.suggest_substeps(params, dt)
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        return float(dt), int(substeps)

    @staticmethod
    def fastest_mode(params: ArmParameters) -> float:
        """The largest ``|lambda|`` (1/s) of ``sampled_modes``."""
        return max(float(np.abs(ev).max()) for ev, _ in Arm.sampled_modes(params))

    @staticmethod
    @lru_cache(maxsize=64)
    def suggest_substeps(params: ArmParameters, dt: float) -> int:
        """Substeps per ``dt`` that keep ``|lambda| dt / substeps`` below its limit for every
        eigenvalue lambda of ``sampled_modes(params)``: RK4_DECAY_STEP for the overdamped ones
        (damping ratio >= OVERDAMPED) of the linearisations with the contact friction's slope,
        RK4_SAFE_STEP for all others (every mode of the contact-free linearisations, whose
        overdamped joint-friction modes therefore keep the resolving step).

        Not covered (state dependent, not in the linearisation at rest): the Dahl element's
        decay rate ``sigma |qJ'| / tau_h_max`` at speed, and contact damping at impact
        velocities; for fast motions with hysteresis check ``sigma |qJ'|max / tau_h_max *
        dt / substeps`` stays below RK4_SAFE_STEP as well.
        """
        rate = 0.0  # steps per second
        for ev, friction in Arm.sampled_modes(params):
            size = np.abs(ev)
            limit = np.full(ev.shape, RK4_SAFE_STEP)
            if friction:
                overdamped = -ev.real >= OVERDAMPED * size
                limit[overdamped] = RK4_DECAY_STEP
            rate = max(rate, float((size / limit).max()))
        return max(1, math.ceil(rate * dt))

    # ------------------------------------------------------------------------------------------

    def _w(self, payload: ArrayLike | None) -> Array:
        P = self.n_payloads
        return np.zeros(P) if payload is None else _vector(payload, P, "payload")

    def _args(
        self, x: ArrayLike, u: ArrayLike, payload: ArrayLike | None
    ) -> tuple[Array, Array, Array]:
        n = self.n_joints
        return _vector(x, 5 * n, "x"), _vector(u, n, "u"), self._w(payload)

    @staticmethod
    def _flat(value: object) -> Array:
        return np.array(value, dtype=np.float64).reshape(-1)
