"""The SEA joint model of Eq. (7) and its Brunovsky canonical form (Eqs. 13-14), with CasADi.

State ``x = [qJ, qJ', qm, qm']`` (motor angle and velocity, link angle and velocity), input
``u = tau_J`` (motor torque), and

    x' = A x + b u - tau_dis,   tau_dis = [0, tau_mtc / J_n, 0, tau_mmtc / m_n]          (7)

with the matched (motor side) and mismatched (link side) disturbance torques. The Brunovsky
transform is ``xi = T x`` with (Luenberger's construction for a single input)

    C = [b, A b, A^2 b, A^3 b],   t1 = e4^T C^-1,   T = [t1; t1 A; t1 A^2; t1 A^3],

so that ``Lambda = T A T^-1`` is a companion matrix whose last row is ``a_c^T``, ``beta = T b =
e4`` and the disturbance enters as ``Gamma = T tau_dis`` (13). The closed forms (checked in the
tests) are ``t1 = (J_n m_n / k_n) e3^T`` (the flat output is the scaled link angle) and
``Gamma_1 = 0``.

Everything is derived symbolically once, in the five nominal parameters, as named CasADi
Functions, and evaluated per joint. Evaluation is numeric; whether it can be trusted is judged by
the condition numbers of the controllability matrix and of T in frequency-scaled units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from seadesign.errors import ModelError, Problem, SpecError
from seadesign.spec.spec import NominalParameters, Spec

Array = NDArray[np.float64]

#: Parameter symbols in argument order (J_n, b_Jn, k_n, m_n, b_mn).
PARAMETER_SYMBOLS = ("J_n", "b_Jn", "k_n", "m_n", "b_mn")

#: Largest condition number accepted for the frequency-scaled controllability matrix and for the
#: scaled T. Evaluating Lambda = T A T^-1 loses about log10(cond) digits of float64's 16; above
#: 1e10 fewer than 6 remain, which is below what the certificate re-checks (1e-6 relative) need.
MAX_CONDITION = 1e10


@dataclass(frozen=True)
class SymbolicModel:
    """The named CasADi Functions of the model, each of the parameter vector ``p``."""

    A: ca.Function
    b: ca.Function
    ctrb: ca.Function
    T: ca.Function
    Lambda: ca.Function
    beta: ca.Function
    a_c: ca.Function
    Gamma: ca.Function  # (p, tau_mtc, tau_mmtc) -> Gamma = T tau_dis


@cache
def symbolic_model() -> SymbolicModel:
    """Derive the model symbolically (once per process)."""
    J, bJ, k, m, bm = (ca.SX.sym(n) for n in PARAMETER_SYMBOLS)
    p = ca.vertcat(J, bJ, k, m, bm)
    A = ca.vertcat(
        ca.horzcat(0, 1, 0, 0),
        ca.horzcat(-k / J, -bJ / J, k / J, 0),
        ca.horzcat(0, 0, 0, 1),
        ca.horzcat(k / m, 0, -k / m, -bm / m),
    )
    b = ca.vertcat(0, 1 / J, 0, 0)
    ctrb = ca.horzcat(b, A @ b, A @ A @ b, A @ A @ A @ b)
    e4 = ca.DM([0, 0, 0, 1])
    t1 = ca.solve(ctrb.T, e4).T
    T = ca.vertcat(t1, t1 @ A, t1 @ A @ A, t1 @ A @ A @ A)
    Lam = T @ A @ ca.inv(T)
    beta = T @ b
    tau_m, tau_mm = ca.SX.sym("tau_mtc"), ca.SX.sym("tau_mmtc")
    tau_dis = ca.vertcat(0, tau_m / J, 0, tau_mm / m)
    names = ["p"]
    return SymbolicModel(
        A=ca.Function("sea_A", [p], [A], names, ["A"]),
        b=ca.Function("sea_b", [p], [b], names, ["b"]),
        ctrb=ca.Function("sea_ctrb", [p], [ctrb], names, ["C"]),
        T=ca.Function("sea_T", [p], [T], names, ["T"]),
        Lambda=ca.Function("sea_Lambda", [p], [Lam], names, ["Lambda"]),
        beta=ca.Function("sea_beta", [p], [beta], names, ["beta"]),
        a_c=ca.Function("sea_a_c", [p], [Lam[3, :]], names, ["a_c"]),
        Gamma=ca.Function(
            "sea_Gamma", [p, tau_m, tau_mm], [T @ tau_dis], ["p", "tau_mtc", "tau_mmtc"], ["Gamma"]
        ),
    )


@dataclass(frozen=True)
class JointModel:
    """A joint's model evaluated numerically, with the transform that produced its Brunovsky form.

    Convention: ``xi = T x``; ``Lambda = T A T^-1``; ``beta = T b``; ``Gamma = G @ [tau_mtc,
    tau_mmtc]`` with ``G = T [e2 / J_n, e4 / m_n]`` (torques in N m).
    """

    parameters: NominalParameters
    A: Array
    b: Array
    ctrb: Array
    T: Array
    T_inv: Array
    Lambda: Array
    beta: Array
    a_c: Array
    G: Array  # 4x2 disturbance map into Brunovsky coordinates
    scale_frequency: float
    ctrb_condition: float
    T_condition: float

    @property
    def flat_output_gain(self) -> float:
        """``xi1 = c * qm`` with ``c = J_n m_n / k_n``."""
        return float(self.T[0, 2])

    def spring_torque_row(self) -> Array:
        """Row ``s`` with ``tau_s = k_n (qJ - qm) = s @ xi`` (Brunovsky coordinates)."""
        k = self.parameters.stiffness
        return np.asarray(k * np.array([1.0, 0.0, -1.0, 0.0]) @ self.T_inv, dtype=np.float64)


def _scaled_conditions(p: tuple[float, ...], omega: float) -> tuple[float, float]:
    """Condition numbers of C and T in units where angles are O(1), rates O(omega).

    With ``Sx = diag(1, w, 1, w)`` and time scaled by ``w``, ``A~ = Sx^-1 A Sx / w`` and the input
    scaled by ``J_n w^2`` (the torque that accelerates the motor at ``w``); ``T~`` is T with its
    rows scaled by ``w^-(i-1) / c`` and its columns by ``Sx``. These measures are invariant to the
    choice of units and large only when the joint is genuinely hard to control at ``w``.
    """
    sym = symbolic_model()
    with np.errstate(all="ignore"):
        A = np.array(sym.A(p))
        b = np.array(sym.b(p))
        T = np.array(sym.T(p))
        Sx = np.diag([1.0, omega, 1.0, omega])
        As = np.linalg.solve(Sx, A @ Sx) / omega
        bs = np.linalg.solve(Sx, b) * p[0] * omega
        Cs = np.hstack([np.linalg.matrix_power(As, i) @ bs for i in range(4)])
        D = np.diag([omega**-i for i in range(4)]) / T[0, 2]
        Ts = D @ T @ Sx
    if not (np.isfinite(Cs).all() and np.isfinite(Ts).all()):
        return math.inf, math.inf  # the parameters overflow float64 arithmetic
    try:
        return float(np.linalg.cond(Cs)), float(np.linalg.cond(Ts))
    except np.linalg.LinAlgError:
        return math.inf, math.inf


#: Dimensionless groups of the joint at the working frequency w: (name, parameter exponents in
#: the order J_n, b_Jn, k_n, m_n, b_mn, exponent of w, two-sided). Stiffness groups are bad when
#: far from 1 in either direction; damping groups only when large (zero damping is fine).
_GROUPS = (
    ("k_n / (J_n w^2)", (-1, 0, 1, 0, 0), -2, True),
    ("k_n / (m_n w^2)", (0, 0, 1, -1, 0), -2, True),
    ("b_Jn / (J_n w)", (-1, 1, 0, 0, 0), -1, False),
    ("b_mn / (m_n w)", (0, 0, 0, -1, 1), -1, False),
)


#: A dimensionless group this many decades away from 1 counts as extreme when blaming.
EXTREME_DECADES = 3.0


def _blame(p: tuple[float, ...], omega: float) -> tuple[int, str, float]:
    """What is most responsible for an ill-conditioned joint, and its worst group.

    Returns an index: 0-4 a nominal parameter, 5 the design frequency ``w`` itself. Condition
    numbers saturate in floating point, so instead of differentiating them, each candidate is
    scored by how changing it would move the extreme dimensionless groups (more than
    EXTREME_DECADES decades from 1; damping groups only when large) further out, weighted by
    how extreme each group is.
    """
    logs = []
    for _, exps, w_exp, _ in _GROUPS:
        if any(p[i] == 0.0 and e != 0 for i, e in enumerate(exps)):
            logs.append(-math.inf)
            continue
        logs.append(
            sum(e * math.log10(p[i]) for i, e in enumerate(exps) if e) + w_exp * math.log10(omega)
        )

    def badness(lg: float, two_sided: bool) -> float:
        return abs(lg) if two_sided else max(lg, 0.0)

    def scores(threshold: float) -> list[float]:
        out = [0.0] * 6
        for (_, exps, w_exp, two_sided), lg in zip(_GROUPS, logs, strict=True):
            excess = badness(lg, two_sided) - threshold if math.isfinite(lg) else 0.0
            if excess > 0:
                for k, e in enumerate((*exps, w_exp)):
                    if e:  # direction only: w enters squared, but is one quantity like k
                        out[k] += excess * math.copysign(1.0, lg) * math.copysign(1.0, e)
        return out

    sc = scores(EXTREME_DECADES)
    if not any(sc):
        sc = scores(0.0)

    # Ties go to the candidate whose stiffness groups are all extreme (had the other one been
    # wrong, its other groups would be off too), then to the one in fewer groups.
    def consistent(k: int) -> float:
        mine = [
            abs(lg) > EXTREME_DECADES
            for g, lg in zip(_GROUPS, logs, strict=True)
            if g[3] and (*g[1], g[2])[k] != 0 and math.isfinite(lg)
        ]
        return sum(mine) / len(mine) if mine else 1.0

    memberships = [sum(1 for g in _GROUPS if (*g[1], g[2])[k] != 0) for k in range(6)]
    i = max(range(6), key=lambda k: (round(abs(sc[k]), 9), consistent(k), -memberships[k]))
    worst = max(
        (badness(lg, g[3]), g[0], lg)
        for g, lg in zip(_GROUPS, logs, strict=True)
        if (*g[1], g[2])[i] != 0 and math.isfinite(lg)
    )
    return i, worst[1], 10.0 ** worst[2]


def joint_model(
    parameters: NominalParameters, scale_frequency: float, path: str = "nominal"
) -> JointModel:
    """Evaluate the symbolic model for one joint and judge whether it can be trusted.

    ``scale_frequency`` (rad/s) is the frequency the controller works at (the design's largest
    natural frequency); ``path`` locates the parameters in the spec for messages.
    Raises ModelError naming the parameter that makes the joint uncontrollable to working
    precision or its transform too ill-conditioned.
    """
    p = parameters.as_tuple()
    ctrb_cond, t_cond = _scaled_conditions(p, scale_frequency)
    for cond, what in (
        (ctrb_cond, "is not controllable to working precision"),
        (t_cond, "has a Brunovsky transform T too ill-conditioned to trust"),
    ):
        if not math.isfinite(cond) or cond > MAX_CONDITION:
            i, group, value = _blame(p, scale_frequency)
            if i == 5:
                field = path.rsplit(".", 1)[0] + ".design.max_natural_frequency"
                name, given = "max_natural_frequency", scale_frequency
            else:
                name = NominalParameters.NAMES[i]
                field, given = f"{path}.{name}", getattr(parameters, name)
            raise ModelError(
                [
                    Problem(
                        field,
                        f"the joint {what} at {scale_frequency:g} rad/s (scaled condition number "
                        f"{cond:.3g} > {MAX_CONDITION:.0e}): {name} = {given:g} gives "
                        f"{group} = {value:.3g}, far from the range where the Brunovsky design "
                        "is well posed; check its value and units",
                    )
                ]
            )
    sym = symbolic_model()
    T = np.array(sym.T(p))
    return JointModel(
        parameters=parameters,
        A=np.array(sym.A(p)),
        b=np.array(sym.b(p)).reshape(4),
        ctrb=np.array(sym.ctrb(p)),
        T=T,
        T_inv=np.asarray(np.linalg.inv(T), dtype=np.float64),
        Lambda=np.array(sym.Lambda(p)),
        beta=np.array(sym.beta(p)).reshape(4),
        a_c=np.array(sym.a_c(p)).reshape(4),
        G=np.hstack([np.array(sym.Gamma(p, 1.0, 0.0)), np.array(sym.Gamma(p, 0.0, 1.0))]),
        scale_frequency=scale_frequency,
        ctrb_condition=ctrb_cond,
        T_condition=t_cond,
    )


def models_of(spec: Spec) -> list[JointModel]:
    """Every joint's model; the problems of all joints are reported together, with the poles
    the sample time cannot support (``Spec.rate_problems``: deferred by the spec stage for
    ``synth --adjust``, which resolves them before designing; every other design is refused
    here, before any design work)."""
    out, problems = [], []
    for i in range(len(spec.joints)):
        try:
            out.append(model_of(spec, i))
        except ModelError as err:
            problems += err.problems
    if spec.rate_problems:
        raise SpecError([*spec.rate_problems, *problems], spec.source)
    if problems:
        raise ModelError(problems, spec.source)
    return out


def model_of(spec: Spec, index: int) -> JointModel:
    """The evaluated model of joint ``index``; a ModelError names the spec file and the field."""
    j = spec.joints[index]
    try:
        return joint_model(j.nominal, j.design.max_natural_frequency, f"joints[{index}].nominal")
    except ModelError as err:
        raise ModelError(err.problems, spec.source) from None
