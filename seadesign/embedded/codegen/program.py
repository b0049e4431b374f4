"""The exported controller as a small straight-line program, and its exact Python interpreter.

``joint_program`` turns one ``DiscreteJoint`` into term lists - for each assigned quantity the
ordered list of (coefficient, operand) over the non-zero coefficients, with the coefficients
already rounded to the target precision. The C printer (``emit``) prints these lists; the
interpreter (``ProgramController``) evaluates the same lists in the same order with IEEE
arithmetic of the same precision (Python floats, numpy float32 scalars). Since the C is built
without contraction (``-ffp-contract=off``) and x86-64 and the Cortex-M4F evaluate float and
double without excess precision, the two agree bit for bit: the C is checked against the
program, and the program against the matrix reference ``controller.ProposedController``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED, DiscreteJoint

Terms = tuple[tuple[Any, str], ...]


def rounder(precision: str) -> Any:
    return np.float32 if precision == "float32" else float


@dataclass(frozen=True)
class JointProgram:
    name: str
    mode: str
    ng: int
    zn: tuple[Terms, ...]  # integrating observer step, 6 rows
    d: tuple[Terms, ...]  # dhat = zn - Lx y, 6 rows
    gn: tuple[Terms, ...]  # integrating generator step, ng rows
    raw: Terms  # the law
    limit: Any  # None = no saturation
    reset_z: tuple[Terms, ...]
    reset_g: tuple[Terms, ...]


def _terms(pairs: list[tuple[float, str]], rnd: Any) -> Terms:
    return tuple((rnd(c), a) for c, a in pairs if c != 0.0)


#: Derived operands, computed once per step before any sum: the spring deflection ``qJ - qm``
#: of this sample (``w``) and of the last one (``wp``).
DEFLECTION = {"w": ("y0", "y2"), "wp": ("xp0", "xp2")}


def _measurement(coef: Any, prefix: str) -> list[tuple[float, str]]:
    """Terms of ``coef @ x`` over the four measurements ``<prefix>0..3``. Where the motor and
    link angle enter with exactly opposite coefficients (the spring deflection, as in the
    observer: ``discretise`` keeps that structure exactly), one term on the deflection
    operand replaces the two: ``c x0 - c x2 = c (x0 - x2)``."""
    c = [float(v) for v in coef]
    if c[0] != 0.0 and c[0] == -c[2]:
        name = "w" if prefix == "y" else "wp"
        return [(c[0], name), (c[1], f"{prefix}1"), (c[3], f"{prefix}3")]
    return [(c[k], f"{prefix}{k}") for k in range(4)]


def uses(rows: tuple[Terms, ...], operand: str) -> bool:
    return any(a == operand for row in rows for _, a in row)


def joint_program(j: DiscreteJoint, precision: str) -> JointProgram:
    """Operands: ``z0..z5, g0.., xp0..xp3, up, rp0..rp4, dp0..dp5`` (state), ``y0..y3,
    r0..r4`` (inputs), ``w, wp`` (``DEFLECTION``), ``zn0.., d0.., gn0..`` (computed in this
    order)."""
    rnd = rounder(precision)
    ng = j.n_generator
    zn = tuple(
        _terms(
            [(j.Phi[k, c], f"z{c}") for c in range(6)]
            + _measurement(j.G0[k], "xp")
            + _measurement(j.G1[k], "y")
            + [(j.Gu[k], "up")],
            rnd,
        )
        for k in range(6)
    )
    d = tuple(
        _terms([(1.0, f"zn{k}")] + [(-j.Lx[k, c], f"y{c}") for c in range(4)], rnd)
        for k in range(6)
    )
    gn = tuple(
        _terms(
            [(j.Phi_g[k, c], f"g{c}") for c in range(ng)]
            + [(j.Gg0[k, c], f"rp{c}") for c in range(5)]
            + [(j.Gg0[k, 5 + c], f"dp{c}") for c in range(6)]
            + [(j.Gg1[k, c], f"r{c}") for c in range(5)]
            + [(j.Gg1[k, 5 + c], f"d{c}") for c in range(6)],
            rnd,
        )
        for k in range(ng)
    )
    raw = _terms(
        [(j.Fx[c], f"y{c}") for c in range(4)]
        + [(j.Fr[c], f"r{c}") for c in range(5)]
        + [(j.Fg[c], f"gn{c}") for c in range(ng)]
        + [(j.Fd[c], f"d{c}") for c in range(6)],
        rnd,
    )
    init_z = j.init_d + j.Lx
    reset_z = tuple(_terms(_measurement(init_z[k], "y"), rnd) for k in range(6))
    reset_g = tuple(_terms([(j.init_g[k, c], f"y{c}") for c in range(4)], rnd) for k in range(ng))
    limit = rnd(j.torque_limit) if math.isfinite(j.torque_limit) else None
    return JointProgram(j.name, j.mode.value, ng, zn, d, gn, raw, limit, reset_z, reset_g)


def evaluate(terms: Terms, env: dict[str, Any], zero: Any) -> Any:
    """Left to right, as the C expression ``c1 * a1 + c2 * a2 + ...`` associates."""
    if not terms:
        return zero
    acc = terms[0][0] * env[terms[0][1]]
    for c, a in terms[1:]:
        acc = acc + c * env[a]
    return acc


class ProgramController:
    """Interpreter of the exported programs (the C's arithmetic, in Python)."""

    def __init__(self, joints: list[DiscreteJoint], precision: str) -> None:
        self.name = f"program_{precision}"
        self.programs = [joint_program(j, precision) for j in joints]
        self.rnd = rounder(precision)
        self.n_joints = len(joints)
        self.sample_time = joints[0].sample_time
        self.flags = np.zeros(self.n_joints, dtype=np.int32)
        self._st: list[dict[str, Any]] = []

    def reset(self, y: Any) -> None:
        z0 = self.rnd(0.0)
        self._st = []
        for i, p in enumerate(self.programs):
            env = {f"y{c}": self.rnd(y[4 * i + c]) for c in range(4)}
            env["w"] = env["y0"] - env["y2"]
            st: dict[str, Any] = {f"z{k}": evaluate(t, env, z0) for k, t in enumerate(p.reset_z)}
            st.update({f"g{k}": evaluate(t, env, z0) for k, t in enumerate(p.reset_g)})
            st.update({f"xp{c}": env[f"y{c}"] for c in range(4)})
            st.update({f"rp{c}": z0 for c in range(5)})
            st.update({f"dp{c}": z0 for c in range(6)})
            st.update(up=z0, first=True)
            self._st.append(st)
        self.flags[:] = 0

    def step(self, y: Any, r: Any) -> Any:
        z0 = self.rnd(0.0)
        u = np.zeros(self.n_joints)
        for i, (p, st) in enumerate(zip(self.programs, self._st, strict=True)):
            yi = [self.rnd(y[4 * i + c]) for c in range(4)]
            ri = [self.rnd(r[5 * i + c]) for c in range(5)]
            if not all(math.isfinite(float(v)) for v in yi + ri):
                u[i] = float(st["up"])
                self.flags[i] = FLAG_NONFINITE
                continue
            env = dict(st)
            env.update({f"y{c}": yi[c] for c in range(4)})
            env.update({f"r{c}": ri[c] for c in range(5)})
            env["w"] = yi[0] - yi[2]
            env["wp"] = st["xp0"] - st["xp2"]
            for k in range(6):
                env[f"zn{k}"] = st[f"z{k}"] if st["first"] else evaluate(p.zn[k], env, z0)
            for k in range(6):
                env[f"d{k}"] = evaluate(p.d[k], env, z0)
            for k in range(p.ng):
                env[f"gn{k}"] = st[f"g{k}"] if st["first"] else evaluate(p.gn[k], env, z0)
            raw = evaluate(p.raw, env, z0)
            v = raw
            if p.limit is not None:
                v = p.limit if raw > p.limit else (-p.limit if raw < -p.limit else raw)
            self.flags[i] = FLAG_SATURATED if v != raw else 0
            u[i] = float(v)
            st["up"] = v
            for k in range(6):
                st[f"z{k}"] = env[f"zn{k}"]
            for k in range(p.ng):
                st[f"g{k}"] = env[f"gn{k}"]
            if p.ng:
                for c in range(5):
                    st[f"rp{c}"] = ri[c]
                for c in range(6):
                    st[f"dp{c}"] = env[f"d{c}"]
            for c in range(4):
                st[f"xp{c}"] = yi[c]
            st["first"] = False
        return u

    def estimates(self) -> None:
        return None
