"""The exported C of the arm-level law (``robot.control.mode: collocated``):
``<name>_arm.h`` / ``<name>_arm.c`` with the API of the per-joint controller (``emit``):
``<name>_arm_reset``, ``<name>_arm_step`` (flags returned, per joint ``<name>_arm_joint_flags``),
the state in the caller's struct, no allocation, no static data besides constants.

The law and its reset are the CasADi Functions of ``seadesign.design.arm.law`` (one
definition: the simulation steps them compiled, the coupled check differentiates them), printed
as straight-line C by ``codegen.straightline``: the nominal arm's inverse dynamics along the
reference jet and its two time derivatives, the gravity model and its payload sensitivity,
the matched observers, the integral and the payload estimate. A non-finite measurement or
reference holds the last torques and the state and returns ``FLAG_NONFINITE``.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED
from seadesign.embedded.codegen.straightline import print_function, trig32_source
from seadesign.embedded.codegen.target import Target, file_stamp, header_open
from seadesign.spec.spec import Spec


def _source_open(p: str, stamp: str, precision: str) -> tuple[list[str], dict[str, Any]]:
    """A generated source's first lines and the sine and cosine its laws call (the options of
    ``print_function``): in float32 its own (``straightline.TRIG32``: the same bits on every
    target; their definitions follow once the laws are printed, ``_with_trig``), with one
    reduction for an angle's sine and cosine both; in float64 libm's."""
    c = [stamp, f'#include "{p}.h"', "#include <math.h>", ""]
    if precision != "float32":
        return c, {}
    return c, {"trig": (f"{p}_sin", f"{p}_cos"), "sincos": f"{p}_sincos"}


def _with_trig(p: str, c: list[str], body: list[str], precision: str) -> list[str]:
    """``c``, then in float32 the ``TRIG32`` functions ``body`` calls, then ``body``."""
    trig = trig32_source(p, body) if precision == "float32" else []
    return c + trig + body


def _finite_sum(P: str, references: str = "") -> list[str]:
    """``nf`` += ``x - x`` over the measurements and references (``references`` values, default
    ``5 * <P>_NUM_JOINTS``): +0 exactly when all are finite (one comparison tests them all)."""
    references = references or f"5 * {P}_NUM_JOINTS"
    return [
        f"    for (i = 0; i < 4 * {P}_NUM_JOINTS; ++i) {{ nf = nf + (y[i] - y[i]); }}",
        f"    for (i = 0; i < {references}; ++i) {{ nf = nf + (r[i] - r[i]); }}",
    ]


def _arm_header(p: str, stamp: str, t: Target, spec: Spec, ns: int, lag: int) -> list[str]:
    """``<name>_arm.h``: the constants, the real type, the law's state (``ns`` values, the last
    ``lag + 1`` torques among them) and the three functions."""
    P = p.upper()
    n = len(spec.joints)
    return [
        *header_open(P, stamp, "<stdint.h>"),
        f"#define {P}_NUM_JOINTS {n}",
        f"#define {P}_NUM_STATES {ns}",
        f"#define {P}_SAMPLE_TIME {t.lit(spec.sample_time)}",
        f"#define {P}_FLAG_SATURATED {FLAG_SATURATED}",
        f"#define {P}_FLAG_NONFINITE {FLAG_NONFINITE}",
        "/* Samples of preview: r holds the reference jet at t and, with a preview, at t + "
        f"{P}_PREVIEW samples. */",
        f"#define {P}_PREVIEW {spec.preview}",
        f"#define {P}_REFERENCE_SIZE ({2 if spec.preview else 1} * 5 * {P}_NUM_JOINTS)",
        "",
        f"typedef {t.ctype} {p}_real;",
        "",
        "/* The arm-level law's state: link integrals, matched observers (3 per joint), the last",
        f"   {lag + 1} torques (newest first), the last measurement, the tip-payload estimate and",
        "   the filtered residual; the joints' flags of the last step. */",
        "typedef struct {",
        f"    {p}_real s[{P}_NUM_STATES];",
        f"    int32_t flags[{P}_NUM_JOINTS];",
        "    int32_t first;",
        f"}} {p}_state;",
        "",
        "/* y: per joint qJ, qJ', qm, qm' (motor angle, motor velocity, link angle, link",
        "   velocity), at rest: the observers start with no disturbance estimated. */",
        f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS]);",
        "",
        "/* r: per joint the link reference and its first four derivatives at t, then (with a",
        f"   preview, {P}_PREVIEW > 0) the same jets at t + {P}_PREVIEW samples, as the",
        "   planner has them. u: motor torques. Returns the OR of the joints' flags (saturated:",
        "   clipped, or at the limit by choice ahead of a predicted excess); a non-finite",
        "   measurement or reference holds the last torques and the state (FLAG_NONFINITE). */",
        f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],",
        f"    const {p}_real r[{P}_REFERENCE_SIZE], {p}_real u[{P}_NUM_JOINTS]);",
        "",
        "/* The flags of one joint (0-based, spec order) at the last step; 0 out of range. */",
        f"int {p}_joint_flags(const {p}_state *s, int joint);",
        "",
        f"#endif /* {P}_H */",
        "",
    ]


def _at_limit(P: str, t: Target, limits: list[float]) -> list[str]:
    """Each joint with a limit flagged saturated where its torque is at the limit (the law's
    own bang, ``design.arm.preview``, asks for exactly the limit: clipping by choice)."""
    return [
        f"    if (u[{i}] >= {t.lit(L)} || u[{i}] <= -{t.lit(L)}) {{ s->flags[{i}] = "
        f"{P}_FLAG_SATURATED; }}"
        for i, L in enumerate(limits)
        if math.isfinite(L)
    ]


def _arm_entry_points(p: str, t: Target, u_start: int, limits: list[float]) -> list[str]:
    """``<name>_arm_reset``, ``<name>_arm_step`` (the finiteness check, then the law, its state
    stored and each joint's saturation flagged; the last torques at ``s[u_start:]``) and
    ``<name>_arm_joint_flags``."""
    P = p.upper()
    zero, one = t.lit(0.0), t.lit(1.0)
    return [
        f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS])",
        "{",
        "    int i;",
        f"    {p}_initial(y, s->s);",
        f"    for (i = 0; i < {P}_NUM_JOINTS; ++i) {{ s->flags[i] = 0; }}",
        "    s->first = 1;",
        "}",
        "",
        f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],",
        f"    const {p}_real r[{P}_REFERENCE_SIZE], {p}_real u[{P}_NUM_JOINTS])",
        "{",
        "    int i, flags = 0;",
        f"    {p}_real nf = {zero}, first, next[{P}_NUM_STATES], raw[{P}_NUM_JOINTS];",
        "    /* x - x is +0 for a finite x and NaN otherwise: one sum tests every input. */",
        *_finite_sum(P, f"{P}_REFERENCE_SIZE"),
        f"    if (!(nf == {zero})) {{",
        f"        for (i = 0; i < {P}_NUM_JOINTS; ++i) {{",
        f"            u[i] = s->s[{u_start} + i]; /* hold the last torques */",
        f"            s->flags[i] = {P}_FLAG_NONFINITE;",
        "        }",
        f"        return {P}_FLAG_NONFINITE;",
        "    }",
        f"    first = s->first ? {one} : {zero};",
        f"    {p}_law(s->s, y, r, &first, u, next, raw);",
        f"    for (i = 0; i < {P}_NUM_STATES; ++i) {{ s->s[i] = next[i]; }}",
        f"    for (i = 0; i < {P}_NUM_JOINTS; ++i) {{",
        f"        s->flags[i] = (u[i] != raw[i]) ? {P}_FLAG_SATURATED : 0;",
        "    }",
        *_at_limit(P, t, limits),
        f"    for (i = 0; i < {P}_NUM_JOINTS; ++i) {{ flags |= s->flags[i]; }}",
        "    s->first = 0;",
        "    return flags;",
        "}",
        "",
        f"int {p}_joint_flags(const {p}_state *s, int joint)",
        "{",
        f"    return (joint >= 0 && joint < {P}_NUM_JOINTS) ? (int)s->flags[joint] : 0;",
        "}",
        "",
    ]


def render_arm(
    name: str, spec: Spec, precision: str, design_sha: str, spec_sha: str
) -> tuple[str, str]:
    """``(<name>_arm.h, <name>_arm.c)`` as text."""
    from seadesign.design.arm.gains import collocated_gains
    from seadesign.design.arm.law import collocated_law

    colloc = collocated_law(spec, collocated_gains(spec))
    law, slices, reset = colloc.step, colloc.slices, colloc.reset
    s, y, r, first = (ca.SX.sym(v, law.size1_in(i)) for i, v in enumerate(("s", "y", "r", "f")))
    u, s_next, raw, _ = law(s, y, r, first)
    step = ca.Function("step", [s, y, r, first], [u, s_next, raw], {"cse": True})
    t = Target(precision)
    p = f"{name}_arm"
    n, ns = len(spec.joints), law.size1_in(0)
    lag = (slices["u"].stop - slices["u"].start) // n - 1
    stamp = file_stamp(design_sha, spec_sha, precision)
    h = _arm_header(p, stamp, t, spec, ns, lag)
    c, trig = _source_open(p, stamp, precision)
    io = (["s", "y", "r", "first"], ["u", "s_next", "raw"])
    body = print_function(step, f"{p}_law", t, *io, **trig)
    body.append("")
    body += print_function(reset, f"{p}_initial", t, ["y"], ["s"], **trig)
    body.append("")
    body += _arm_entry_points(p, t, slices["u"].start, [j.torque_limit for j in spec.joints])
    return "\n".join(h), "\n".join(_with_trig(p, c, body, precision))


def render_arm_force(
    name: str, spec: Spec, precision: str, stamp_shas: tuple[str, str], inner: str | None = None
) -> tuple[str, str]:
    """``(<name>_arm_force.h, <name>_arm_force.c)``: the contact-force law of
    ``design.arm.force`` - its outer map printed from the same CasADi Functions - around the
    per-joint law ``<inner>_step`` designed in force mode (``inner`` default ``name``; codegen
    exports it as ``<name>_force``). The contact surface's centre of curvature is an argument of
    the reset: one build serves every contact task."""
    from seadesign.design.arm.force import force_maps

    init, outer = force_maps(spec)
    t = Target(precision)
    p, q = f"{name}_arm_force", inner or name
    P, Q = p.upper(), q.upper()
    npar = init.size1_out(0)
    stamp = file_stamp(*stamp_shas, precision)
    h = [
        *header_open(P, stamp, f'"{q}.h"'),
        f"#define {P}_NUM_PARAMETERS {npar}",
        "",
        "/* The contact-force law: the reset's posture, springs' torque, gravity, contact",
        "   direction, posture impedance and contact centre, and the per-joint (force-mode)",
        "   law's state. */",
        f"typedef struct {{ {q}_real p[{P}_NUM_PARAMETERS]; {q}_state inner; }} {p}_state;",
        "",
        "/* y at rest against the surface; centre: the contact surface's centre of curvature in",
        "   the arm's plane (m, base frame). */",
        f"void {p}_reset({p}_state *s, const {q}_real y[4 * {Q}_NUM_JOINTS],",
        f"    const {q}_real centre[2]);",
        "",
        "/* r: per joint the spring-torque reference jet (the contact force it asks for is taken",
        f"   along the contact direction); u: motor torques; returns the flags of {q}_step. */",
        f"int {p}_step({p}_state *s, const {q}_real y[4 * {Q}_NUM_JOINTS],",
        f"    const {q}_real r[5 * {Q}_NUM_JOINTS], {q}_real u[{Q}_NUM_JOINTS]);",
        "",
        f"#endif /* {P}_H */",
        "",
    ]
    c, trig = _source_open(p, stamp, precision)
    body = print_function(init, f"{p}_init", t, ["y", "centre"], ["par"], **trig)
    body.append("")
    body += print_function(outer, f"{p}_outer", t, ["y", "r", "par"], ["ref"], **trig)
    c = _with_trig(p, c, body, precision)
    zero = t.lit(0.0)
    c += [
        "",
        f"void {p}_reset({p}_state *s, const {q}_real y[4 * {Q}_NUM_JOINTS],",
        f"    const {q}_real centre[2])",
        "{",
        f"    {p}_init(y, centre, s->p);",
        f"    {q}_reset(&s->inner, y);",
        "}",
        "",
        f"int {p}_step({p}_state *s, const {q}_real y[4 * {Q}_NUM_JOINTS],",
        f"    const {q}_real r[5 * {Q}_NUM_JOINTS], {q}_real u[{Q}_NUM_JOINTS])",
        "{",
        "    int i;",
        f"    {q}_real nf = {zero}, ref[5 * {Q}_NUM_JOINTS];",
        *_finite_sum(Q),
        f"    if (!(nf == {zero})) {{ /* the inner law holds and flags a non-finite input */",
        f"        return {q}_step(&s->inner, y, r, u);",
        "    }",
        f"    {p}_outer(y, r, s->p, ref);",
        f"    return {q}_step(&s->inner, y, ref, u);",
        "}",
        "",
    ]
    return "\n".join(h), "\n".join(c)
