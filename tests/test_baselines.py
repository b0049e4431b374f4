"""The baseline controllers (PID, PD + DOb): tuning on the nominal model and discrete behaviour.

Simulations run on the exactly discretised nominal plant of Eq. (7) (as in test_controller.py),
with constant disturbance torques entering as in Eq. (7): ``x' = A x + b u - [0, tau_mtc / J_n,
0, tau_mmtc / m_n]``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from collections.abc import Callable
from typing import Any

import control
import numpy as np
import pytest
import scipy.linalg

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED
from seadesign.design.pipeline import JointDesign, design_joint
from seadesign.sim.baselines.controllers import DobPdController, PidController
from seadesign.sim.baselines.family import MIN_DELAY_MARGIN_SAMPLES, MIN_PHASE_MARGIN_DEG, Kind
from seadesign.sim.baselines.tuning import BaselineTuning, observer_bandwidth, tune
from seadesign.spec.spec import Mode, load_spec, validate_spec

from .conftest import SPECS

T = 0.0005
Controllers = [PidController, DobPdController]
Baseline = PidController | DobPdController

#: The tuning bisects to BANDWIDTH_RTOL = 1e-3 on its own polynomial evaluation; re-measured
#: here on an independently built state-space loop and a finer grid, 1 % is generous.
BANDWIDTH_CHECK_RTOL = 1e-2
#: Force joints: the common position of the free joint is a closed-loop pole at 0 that no torque
#: controller moves (unobservable from tau_s); eigenvalues of that mode come out ~1e-10.
COMMON_MODE_TOL = 1e-6
#: Steady sine error vs. the continuous prediction |S(jw)| * amplitude: the sampled loop at
#: T = 0.5 ms matches the continuous one to ~0.1 % at 0.5 Hz (measured); what is left is the
#: transient of the slowest closed-loop pole (force PID: -0.07 rad/s, the free link's
#: bm / m_n, measured 1.5 %). Position joints and the force PID: 5 %.
SINE_PREDICTION_RTOL = 5e-2
#: The force-mode PD + DOb has a slow pole at -0.3 rad/s whose transient is still 35 % of the
#: 0.084 * amplitude steady error after 4 s (measured 0.113 * amplitude); bounded is all it is.
FORCE_DOB_SINE_BOUND = 0.15
#: Nominal plant, no disturbance: the FOH-discretised DOb's estimate is only the plant's
#: curvature between samples (measured 5.5e-4 N m on the position sine), as for the proposed.
NOMINAL_ESTIMATE_TOL = 1e-2


# ---------------------------------------------------------------------------------------------
# Fixtures and helpers
# ---------------------------------------------------------------------------------------------


def _design(data: dict[str, Any], mode: str = "position", limit: float | None = None) -> Any:
    data = copy.deepcopy(data)
    data["joints"][0]["mode"] = mode
    if limit is not None:
        data["joints"][0]["torque_limit"] = limit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_joint(validate_spec(data), 0)


@pytest.fixture(scope="module")
def position_joint() -> JointDesign:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design_joint(load_spec(SPECS / "bench_sea.yaml"), 0)


@pytest.fixture(scope="module")
def force_joint(bench_data: dict[str, Any]) -> JointDesign:
    jd: JointDesign = _design(bench_data, "force")
    return jd


@pytest.fixture(scope="module")
def joints(position_joint: JointDesign, force_joint: JointDesign) -> dict[str, JointDesign]:
    return {"position": position_joint, "force": force_joint}


@pytest.fixture(scope="module")
def tunings(joints: dict[str, JointDesign]) -> dict[tuple[str, str], BaselineTuning]:
    kinds: tuple[Kind, ...] = ("pid", "dob-pd")
    return {(m, k): tune(jd, k, T) for m, jd in joints.items() for k in kinds}


def _controller(
    cls: type[Baseline], jd: JointDesign, tunings: dict[tuple[str, str], BaselineTuning]
) -> Baseline:
    return cls([jd], T, [tunings[(jd.spec.mode.value, cls.name)]])


def _plant(jd: JointDesign) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation with inputs [u, tau_mtc, tau_mmtc]."""
    m, p = jd.model, jd.model.parameters
    B = np.zeros((4, 3))
    B[:, 0] = m.b
    B[1, 1] = -1.0 / p.motor_inertia
    B[3, 2] = -1.0 / p.link_inertia
    E = scipy.linalg.expm(np.block([[m.A, B], [np.zeros((3, 7))]]) * T)
    return E[:4, :4], E[:4, 4:]


def _output(jd: JointDesign, x: np.ndarray) -> float:
    if jd.spec.mode is Mode.POSITION:
        return float(x[2])
    return float(jd.model.parameters.stiffness * (x[0] - x[2]))


def _run(
    ctrl: Baseline,
    jd: JointDesign,
    ref: Callable[[float], np.ndarray],
    duration: float,
    disturbance: tuple[float, float] = (0.0, 0.0),
) -> dict[str, np.ndarray]:
    Ad, Bd = _plant(jd)
    x = np.zeros(4)
    ctrl.reset(x)
    n = round(duration / T)
    err, out, u_log, est = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        r = ref(k * T)
        u = ctrl.step(x, r)
        out[k] = _output(jd, x)
        err[k] = out[k] - r[0]
        u_log[k] = u[0]
        e = ctrl.estimates()
        est[k] = 0.0 if e is None else e[0]
        x = Ad @ x + Bd @ np.array([u[0], *disturbance])
    return {"err": err, "out": out, "u": u_log, "est": est}


def _sine(amp: float, force: bool) -> Callable[[float], np.ndarray]:
    w = 2 * math.pi * 0.5

    def ref(t: float) -> np.ndarray:
        s, c = math.sin(w * t), math.cos(w * t)
        r = amp * np.array([s, w * c, -(w**2) * s, -(w**3) * c, w**4 * s])
        if force:
            r[3:] = 0.0
        return r

    return ref


def _constant(value: float) -> Callable[[float], np.ndarray]:
    return lambda t: np.array([value, 0.0, 0.0, 0.0, 0.0])


def _output_rows(jd: JointDesign) -> tuple[np.ndarray, np.ndarray]:
    k = jd.model.parameters.stiffness
    if jd.spec.mode is Mode.POSITION:
        return np.array([0.0, 0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])
    return k * np.array([1.0, 0.0, -1.0, 0.0]), k * np.array([0.0, 1.0, 0.0, -1.0])


def _static(D: np.ndarray, inputs: list[str], output: str) -> Any:
    D = np.atleast_2d(D)
    empty = np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((1, 0))
    return control.ss(*empty, D, inputs=inputs, outputs=output)


def _loops(jd: JointDesign, t: BaselineTuning) -> tuple[Any, Any]:
    """Independent construction by signal flow (``control.interconnect``), not substitution.

    Returns (L, T): the loop at the plant input (``-u / u_p`` with the plant driven by ``u_p``
    and r = 0; the DOb fed the commanded torque) and the closed loop r -> y with the reference's
    derivative not fed forward.
    """
    A, b = jd.model.A, jd.model.b
    x = ["qJ", "dqJ", "qm", "dqm"]
    c, cd = _output_rows(jd)
    blocks = [
        _static(c, x, "y"),
        _static(cd, x, "dy"),
        _static(np.array([1.0, -1.0]), ["r", "y"], "e"),
    ]
    if t.controller == "pid":
        blocks += [
            control.ss([[0.0]], [[1.0]], [[t.ki]], [[0.0]], inputs="e", outputs="ui"),
            _static(np.array([t.kp, -t.kd, 1.0]), ["e", "dy", "ui"], "u"),
        ]
    else:
        J, bJ, k, _, _ = jd.model.parameters.as_tuple()
        g = t.observer_bandwidth
        # z' = -g z + g (u - tau_s + (g J - bJ) qJ'), tau_hat = z - g J qJ'
        Bz = g * np.array([-k, g * J - bJ, k, 0.0, 1.0])
        Dz = np.array([0.0, -g * J, 0.0, 0.0, 0.0])
        dob = control.ss([[-g]], Bz[None, :], [[1.0]], Dz[None, :], inputs=[*x, "u"])
        dob.output_labels = ["tau_hat"]
        blocks += [dob, _static(np.array([t.kp, -t.kd, 1.0]), ["e", "dy", "tau_hat"], "u")]

    def plant(inp: str) -> Any:
        return control.ss(A, b[:, None], np.eye(4), np.zeros((4, 1)), inputs=inp, outputs=x)

    closed = control.interconnect([plant("u"), *blocks], inplist=["r"], outlist=["y"])
    zero_r = _static(np.zeros(1), ["up"], "r")  # r = 0 while the loop is broken
    L = -control.interconnect([plant("up"), zero_r, *blocks], inplist=["up"], outlist=["u"])
    return L, closed


def _min_pm(L: Any) -> tuple[float, float]:
    """Smallest phase margin over all gain crossovers (deg) and the delay margin (s)."""
    _, pm, _, _, wc, _ = control.stability_margins(L, returnall=True)
    pm, wc = np.atleast_1d(pm).astype(float), np.atleast_1d(wc).astype(float)
    delay = float(np.min(np.radians(np.remainder(pm, 360.0)) / wc))
    return float(np.min(pm)), delay


def _bandwidth(T_r: Any, low: float, high: float) -> float:
    """First frequency with |T| < 1/sqrt(2), on a fine grid from 0 (0 if already below at DC)."""
    w = np.concatenate([[1e-6], np.geomspace(low, high, 20000)])
    mag = np.abs(np.asarray(control.frequency_response(T_r, w).complex).reshape(-1))
    if mag[0] < 1 / math.sqrt(2) or mag[1] < 1 / math.sqrt(2):
        return 0.0
    below = np.nonzero(mag < 1 / math.sqrt(2))[0]
    return float(w[below[0]]) if below.size else math.inf


def _family(jd: JointDesign, kind: str, W: float, alpha: float) -> tuple[float, float, float]:
    """The gains of the documented family (BaselineTuning, step 2), re-derived here."""
    J, bJ, k, m, bm = jd.model.parameters.as_tuple()
    a2, a1, a0, c = (J + m, bJ + bm, 0.0, 1.0) if jd.spec.mode is Mode.POSITION else (J, bJ, k, k)
    if kind == "pid":
        kp, ki, kd = (3 * a2 * W**2 - a0) / c, a2 * W**3 / c, (3 * a2 * W - a1) / c
    else:
        kp, ki, kd = (a2 * W**2 - a0) / c, 0.0, (2 * a2 * W - a1) / c
    return max(kp, 0.0), max(ki, 0.0), alpha * max(kd, 0.0)


def _admissible(jd: JointDesign, t: BaselineTuning) -> bool:
    L, closed = _loops(jd, t)
    poles = np.linalg.eigvals(np.asarray(closed.A))
    if jd.spec.mode is Mode.FORCE:  # drop the free joint's common mode
        poles = poles[np.abs(poles) > COMMON_MODE_TOL]
    pm, delay = _min_pm(L)
    return bool(
        np.all(poles.real < 0)
        and pm >= MIN_PHASE_MARGIN_DEG
        and delay >= MIN_DELAY_MARGIN_SAMPLES * T
    )


# ---------------------------------------------------------------------------------------------
# Tuning
# ---------------------------------------------------------------------------------------------

#: What the tuning achieves on the bench joint (see the module's report): only the force PID
#: reaches the proposed controller's bandwidth. Position loops on the link angle are capped near
#: 10 rad/s by the non-collocated spring mode; the force PD + DOb on a free link has static gain
#: Kp bm / (bJ + bm + Kp bm) < 1/sqrt(2), i.e. bandwidth 0 by the unit-referenced definition.
BENCH_REACHED = {
    ("position", "pid"): False,
    ("position", "dob-pd"): False,
    ("force", "pid"): True,
    ("force", "dob-pd"): False,
}


@pytest.mark.parametrize(("mode", "kind"), sorted(BENCH_REACHED))
def test_tuned_nominal_loop_is_admissible_and_meets_or_reports_the_bandwidth(
    joints: dict[str, JointDesign],
    tunings: dict[tuple[str, str], BaselineTuning],
    mode: str,
    kind: str,
) -> None:
    jd, t = joints[mode], tunings[(mode, kind)]
    assert t.target_bandwidth == jd.margins.bandwidth
    assert (t.kp, t.ki, t.kd) == pytest.approx(
        _family(jd, kind, t.design_frequency, t.derivative_weight), rel=1e-12
    )
    # Independent state-space loops: stable, margins as recorded, bandwidth as recorded.
    assert _admissible(jd, t)
    L, closed = _loops(jd, t)
    pm, delay = _min_pm(L)
    assert pm == pytest.approx(t.phase_margin_deg, abs=1e-6)
    assert delay == pytest.approx(t.delay_margin, rel=1e-6)
    low = min(jd.analysis_range[0], 1e-3 * t.target_bandwidth)
    bw = _bandwidth(closed, low, jd.analysis_range[1])
    assert t.reached is BENCH_REACHED[(mode, kind)]
    if t.reached:
        assert bw == pytest.approx(t.target_bandwidth, rel=BANDWIDTH_CHECK_RTOL)
        return
    # Capped: below the target, and the next step up the family is no longer admissible.
    assert bw == pytest.approx(t.bandwidth, rel=BANDWIDTH_CHECK_RTOL, abs=1e-9)
    assert t.bandwidth < t.target_bandwidth
    up = _family(jd, kind, 1.01 * t.design_frequency, t.derivative_weight)
    bumped = dataclasses.replace(t, kp=up[0], ki=up[1], kd=up[2])
    assert not _admissible(jd, bumped)


def test_force_pd_dob_static_gain_is_the_structural_one(
    force_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning]
) -> None:
    t = tunings[("force", "dob-pd")]
    _, bJ, _, _, bm = force_joint.model.parameters.as_tuple()
    assert t.static_gain == pytest.approx(t.kp * bm / (bJ + bm + t.kp * bm), rel=1e-9)
    assert t.static_gain < 1 / math.sqrt(2) and t.bandwidth == 0.0


def test_tuning_is_deterministic(position_joint: JointDesign) -> None:
    a = tune(position_joint, "pid", T)
    b = tune(position_joint, "dob-pd", T)
    assert a == tune(position_joint, "pid", T) and b == tune(position_joint, "dob-pd", T)


def test_observer_bandwidth_of_explicit_poles_is_the_smallest_magnitude() -> None:
    spec = load_spec(SPECS / "bench_force.yaml")
    assert observer_bandwidth(spec.joints[0].observer) == pytest.approx(math.hypot(140, 70))
    assert observer_bandwidth(spec.joints[1].observer) == 140.0


# ---------------------------------------------------------------------------------------------
# Discrete behaviour on the nominal plant
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", Controllers)
@pytest.mark.parametrize("mode", ["position", "force"])
def test_tracks_a_slow_sine_as_the_continuous_loop_predicts(
    joints: dict[str, JointDesign],
    tunings: dict[tuple[str, str], BaselineTuning],
    cls: type[Baseline],
    mode: str,
) -> None:
    jd = joints[mode]
    ctrl = _controller(cls, jd, tunings)
    t = ctrl.tunings[0]
    amp = 0.5 if mode == "position" else 10.0
    res = _run(ctrl, jd, _sine(amp, mode == "force"), 4.0)
    err = float(np.max(np.abs(res["err"][len(res["err"]) // 2 :])))
    # Continuous prediction, the reference derivative fed through Kd as implemented.
    w = 2 * math.pi * 0.5
    c, _ = _output_rows(jd)
    P = control.ss(jd.model.A, jd.model.b[:, None], c[None, :], [[0.0]])
    Pj = complex(np.asarray(control.frequency_response(P, [w]).complex).reshape(-1)[0])
    Cj = t.kp + t.ki / (1j * w) + t.kd * 1j * w
    predicted = abs(1.0 / (1.0 + Cj * Pj)) * amp
    if mode == "force" and cls is DobPdController:
        assert err < FORCE_DOB_SINE_BOUND * amp
    else:
        assert err == pytest.approx(predicted, rel=SINE_PREDICTION_RTOL)
    if cls is DobPdController and mode == "position":
        assert np.max(np.abs(res["est"])) < NOMINAL_ESTIMATE_TOL
    assert np.all(np.isfinite(res["u"]))


#: Position step of 0.1 rad: the slowest closed-loop poles are at -1.5 (PID) and -2.6 (DOb)
#: rad/s, so after 4 s the error is below 1e-3 of the step (measured 8e-4 and 2e-4).
STEP_REL_TOL = 1e-3


@pytest.mark.parametrize("cls", Controllers)
def test_regulates_a_position_step(
    position_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning], cls: type[Baseline]
) -> None:
    ctrl = _controller(cls, position_joint, tunings)
    res = _run(ctrl, position_joint, _constant(0.1), 4.0)
    assert abs(res["err"][-1]) < STEP_REL_TOL * 0.1


def test_pid_regulates_a_force_step(
    force_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning]
) -> None:
    """10 N m on the free link: the link accelerates, the motor must supply bJ qJ' growing
    linearly, which a single integrator follows with the constant lag bJ qm'' / Ki = 0.12 N m
    until the link's own damping limits the speed (time constant m_n / bm = 14 s)."""
    res = _run(_controller(PidController, force_joint, tunings), force_joint, _constant(10.0), 4.0)
    p = force_joint.model.parameters
    lag = p.motor_damping * (10.0 / p.link_inertia) / tunings[("force", "pid")].ki
    assert abs(res["err"][-1]) < 1.1 * lag, lag
    assert np.max(np.abs(res["err"][len(res["err"]) // 2 :])) < 1.5 * lag, lag


def test_dob_rejects_a_matched_but_not_a_mismatched_constant_disturbance(
    position_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning]
) -> None:
    jd = position_joint
    hold = _constant(0.0)
    matched = _run(_controller(DobPdController, jd, tunings), jd, hold, 4.0, (20.0, 0.0))
    assert abs(matched["err"][-1]) < 1e-4  # rad; 20 N m through Kp alone would be 0.13 rad
    assert matched["est"][-1] == pytest.approx(20.0, rel=1e-3)
    mismatched = _run(_controller(DobPdController, jd, tunings), jd, hold, 4.0, (0.0, 5.0))
    # Static: the spring holds the link load, the motor side sees nothing to estimate, and
    # the PD alone supplies it: qm = -tau_mmtc / Kp (still settling: 1 % after 4 s).
    kp = tunings[("position", "dob-pd")].kp
    assert mismatched["err"][-1] == pytest.approx(-5.0 / kp, rel=2e-2)
    assert abs(mismatched["est"][-1]) < 1e-2


# ---------------------------------------------------------------------------------------------
# Saturation, anti-windup, non-finite input, several joints
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", Controllers)
def test_saturation_clips_and_flags(
    bench_data: dict[str, Any], tunings: dict[tuple[str, str], BaselineTuning], cls: type[Baseline]
) -> None:
    jd = _design(bench_data, limit=5.0)
    ctrl = cls([jd], T, [tunings[("position", cls.name)]])
    ctrl.reset(np.zeros(4))
    u = ctrl.step(np.zeros(4), np.array([1.0, 0, 0, 0, 0]))
    assert u[0] == 5.0 and ctrl.flags[0] & FLAG_SATURATED
    u = ctrl.step(np.zeros(4), np.array([-1.0, 0, 0, 0, 0]))
    assert u[0] == -5.0 and ctrl.flags[0] & FLAG_SATURATED
    u = ctrl.step(np.zeros(4), np.zeros(5))
    assert abs(u[0]) < 5.0 and ctrl.flags[0] == 0


def test_pid_does_not_integrate_while_saturated(
    bench_data: dict[str, Any], tunings: dict[tuple[str, str], BaselineTuning]
) -> None:
    """Conditional integration: 1000 saturated samples with a constant error leave the
    integrator where it was; a naive one would hold Ki * 0.5 s * 1 rad = 79 N m afterwards."""
    jd = _design(bench_data, limit=30.0)
    ctrl = PidController([jd], T, [tunings[("position", "pid")]])
    x = np.zeros(4)
    ctrl.reset(x)
    for _ in range(1000):
        assert ctrl.step(x, np.array([1.0, 0, 0, 0, 0]))[0] == 30.0
    u = ctrl.step(x, np.zeros(5))
    assert u[0] == 0.0 and ctrl.flags[0] == 0


def test_pid_reset_at_rest_holds_the_spring_torque(
    position_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning]
) -> None:
    ctrl = _controller(PidController, position_joint, tunings)
    x = np.array([20.0 / position_joint.model.parameters.stiffness, 0.0, 0.0, 0.0])
    ctrl.reset(x)
    assert ctrl.estimates() is None
    assert ctrl.step(x, np.zeros(5))[0] == pytest.approx(20.0, rel=1e-9)


@pytest.mark.parametrize("cls", Controllers)
def test_non_finite_input_holds_output_and_state(
    position_joint: JointDesign, tunings: dict[tuple[str, str], BaselineTuning], cls: type[Baseline]
) -> None:
    ctrl = _controller(cls, position_joint, tunings)
    ref = _controller(cls, position_joint, tunings)
    x, x1, r = np.array([0.01, 0.2, 0.0, 0.1]), np.array([0.011, 0.25, 0.001, 0.1]), np.zeros(5)
    for c in (ctrl, ref):
        c.reset(x)
        c.step(x, r)
    u0 = ctrl.step(x1, r)
    assert ref.step(x1, r)[0] == u0[0]
    est = ctrl.estimates()
    u1 = ctrl.step(np.array([np.nan, 0, 0, 0]), r)
    assert u1[0] == u0[0] and ctrl.flags[0] & FLAG_NONFINITE
    u2 = ctrl.step(x1, np.array([np.inf, 0, 0, 0, 0]))
    assert u2[0] == u0[0] and ctrl.flags[0] & FLAG_NONFINITE
    after = ctrl.estimates()
    if est is None:
        assert after is None
    else:
        np.testing.assert_array_equal(after, est)
    # A clean sample afterwards continues as if the bad ones never happened.
    x2 = np.array([0.012, 0.3, 0.002, 0.12])
    assert ctrl.step(x2, r)[0] == ref.step(x2, r)[0]
    assert ctrl.flags[0] == 0


@pytest.mark.parametrize("cls", Controllers)
def test_joints_are_independent(
    joints: dict[str, JointDesign],
    tunings: dict[tuple[str, str], BaselineTuning],
    cls: type[Baseline],
) -> None:
    """A two-joint controller (force, position) equals the two single-joint ones; a non-finite
    input on one joint holds that joint only."""
    order = [joints["force"], joints["position"]]
    both = cls(order, T, [tunings[(jd.spec.mode.value, cls.name)] for jd in order])
    singles = [_controller(cls, jd, tunings) for jd in order]
    assert both.n_joints == 2 and both.sample_time == T and both.name == cls.name
    rng = np.random.default_rng(7)
    y = rng.normal(scale=1e-3, size=8)
    both.reset(y)
    for i, s in enumerate(singles):
        s.reset(y[4 * i : 4 * i + 4])
    u = np.zeros(2)
    for k in range(20):
        y = y + rng.normal(scale=1e-4, size=8)
        r = np.concatenate([[2.0, 1.0, 0, 0, 0], [0.01, 0.0, 0, 0, 0]])
        if k == 10:
            y_bad = y.copy()
            y_bad[5] = np.nan
            u_prev = u.copy()
            u = both.step(y_bad, r)
            assert u[1] == u_prev[1] and both.flags[1] == FLAG_NONFINITE
            assert u[0] == singles[0].step(y[:4], r[:5])[0]
            singles[1].step(np.array([np.nan, 0, 0, 0]), r[5:])
            continue
        u = both.step(y, r)
        for i, s in enumerate(singles):
            assert u[i] == s.step(y[4 * i : 4 * i + 4], r[5 * i : 5 * i + 5])[0]
    e = both.estimates()
    if cls is PidController:
        assert e is None
    else:
        assert e is not None and e.shape == (12,)
