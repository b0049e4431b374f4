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


def _finite_sum(P: str) -> list[str]:
    """``nf`` += ``x - x`` over the measurements and references: +0 exactly when all are
    finite (one comparison tests them all)."""
    return [
        f"    for (i = 0; i < 4 * {P}_NUM_JOINTS; ++i) {{ nf = nf + (y[i] - y[i]); }}",
        f"    for (i = 0; i < 5 * {P}_NUM_JOINTS; ++i) {{ nf = nf + (r[i] - r[i]); }}",
    ]


def _preview_lines(P: str, spec: Spec, width: int) -> tuple[list[str], list[str]]:
    """The header's preview constants and the state's delay line (none without a preview)."""
    if not spec.preview:
        return [], []
    constants = [
        "/* Samples of preview: r is the reference jet at t + PREVIEW samples; the state's",
        "   delay line holds what the law computed from it until t reaches it. */",
        f"#define {P}_PREVIEW {spec.preview}",
        f"#define {P}_SLOT_SIZE {width}",
    ]
    ring = [
        f"    {P.lower()}_real ring[{P}_PREVIEW][{P}_SLOT_SIZE];",
        "    int32_t head, loaded;",
    ]
    return constants, ring


def _arm_header(
    p: str, stamp: str, t: Target, spec: Spec, ns: int, lag: int, width: int
) -> list[str]:
    """``<name>_arm.h``: the constants, the real type, the law's state (``ns`` values, the last
    ``lag + 1`` torques among them; with a preview the delay line of ``width`` per sample) and
    the three functions."""
    P = p.upper()
    n = len(spec.joints)
    constants, ring = _preview_lines(P, spec, width)
    when = "t + PREVIEW samples" if spec.preview else "t"
    return [
        *header_open(P, stamp, "<stdint.h>"),
        f"#define {P}_NUM_JOINTS {n}",
        f"#define {P}_NUM_STATES {ns}",
        f"#define {P}_SAMPLE_TIME {t.lit(spec.sample_time)}",
        f"#define {P}_FLAG_SATURATED {FLAG_SATURATED}",
        f"#define {P}_FLAG_NONFINITE {FLAG_NONFINITE}",
        *constants,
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
        *ring,
        f"}} {p}_state;",
        "",
        "/* y: per joint qJ, qJ', qm, qm' (motor angle, motor velocity, link angle, link",
        "   velocity), at rest: the observers start with no disturbance estimated. */",
        f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS]);",
        "",
        f"/* r: per joint the link reference and its first four derivatives at {when}.",
        "   u: motor torques. Returns the OR of the joints' flags (saturated: clipped, or at the",
        "   limit by choice ahead of a predicted excess); a non-finite measurement or reference",
        "   holds the last torques and the state (FLAG_NONFINITE). */",
        f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],",
        f"    const {p}_real r[5 * {P}_NUM_JOINTS], {p}_real u[{P}_NUM_JOINTS]);",
        "",
        *(
            [
                "/* After a reset, a reference that moves within PREVIEW samples: its jets at the",
                "   first PREVIEW samples, one call each, before the first step (else the law",
                "   holds the reference at rest there). */",
                f"void {p}_preload({p}_state *s, const {p}_real r[5 * {P}_NUM_JOINTS]);",
                "",
            ]
            if spec.preview
            else []
        ),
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


def _arm_reset(p: str, t: Target, preview: bool) -> list[str]:
    """``<name>_arm_reset``: the law's reset and, with a preview, every slot of the delay line
    at the reference at rest where the links are (``<name>_arm_slot``)."""
    P = p.upper()
    ring = [
        f"    {p}_real rest[5 * {P}_NUM_JOINTS];",
        f"    for (i = 0; i < 5 * {P}_NUM_JOINTS; ++i) {{ rest[i] = {t.lit(0.0)}; }}",
        f"    for (i = 0; i < {P}_NUM_JOINTS; ++i) {{ rest[5 * i] = y[4 * i + 2]; }}",
        f"    {p}_slot(rest, s->ring[0]);",
        f"    for (k = 1; k < {P}_PREVIEW; ++k) {{",
        f"        for (i = 0; i < {P}_SLOT_SIZE; ++i) {{ s->ring[k][i] = s->ring[0][i]; }}",
        "    }",
        "    s->head = 0;",
        "    s->loaded = 0;",
    ]
    return [
        f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS])",
        "{",
        "    int i;" if not preview else "    int i, k;",
        *(ring if preview else []),
        f"    {p}_initial(y, s->s);",
        f"    for (i = 0; i < {P}_NUM_JOINTS; ++i) {{ s->flags[i] = 0; }}",
        "    s->first = 1;",
        "}",
        "",
    ]


def _arm_preload(p: str) -> list[str]:
    """``<name>_arm_preload``: the slot of one of the reference's first jets after a reset."""
    P = p.upper()
    return [
        f"void {p}_preload({p}_state *s, const {p}_real r[5 * {P}_NUM_JOINTS])",
        "{",
        f"    if (s->loaded < {P}_PREVIEW) {{",
        "        int k = s->head + s->loaded;",
        f"        {p}_slot(r, s->ring[k >= {P}_PREVIEW ? k - {P}_PREVIEW : k]);",
        "        s->loaded = s->loaded + 1;",
        "    }",
        "}",
        "",
    ]


def _arm_step(p: str, t: Target, u_start: int, limits: list[float], preview: bool) -> list[str]:
    """``<name>_arm_step``: the finiteness check, then the law (with a preview, on the delay
    line's oldest slot, which it then overwrites with the newest), its state stored and each
    joint's saturation flagged; the last torques at ``s[u_start:]``."""
    P = p.upper()
    zero, one = t.lit(0.0), t.lit(1.0)
    law = (
        [
            f"    {p}_law(s->s, y, r, s->ring[s->head], &first, u, s->s, raw, ahead);",
            f"    for (i = 0; i < {P}_SLOT_SIZE; ++i) {{ s->ring[s->head][i] = ahead[i]; }}",
            f"    s->head = (s->head + 1 == {P}_PREVIEW) ? 0 : s->head + 1;",
        ]
        if preview
        else [f"    {p}_law(s->s, y, r, &first, u, s->s, raw); /* the state updated in place */"]
    )
    return [
        f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],",
        f"    const {p}_real r[5 * {P}_NUM_JOINTS], {p}_real u[{P}_NUM_JOINTS])",
        "{",
        "    int i, flags = 0;",
        f"    {p}_real nf = {zero}, first, raw[{P}_NUM_JOINTS];",
        *([f"    {p}_real ahead[{P}_SLOT_SIZE];"] if preview else []),
        "    /* x - x is +0 for a finite x and NaN otherwise: one sum tests every input. */",
        *_finite_sum(P),
        f"    if (!(nf == {zero})) {{",
        f"        for (i = 0; i < {P}_NUM_JOINTS; ++i) {{",
        f"            u[i] = s->s[{u_start} + i]; /* hold the last torques */",
        f"            s->flags[i] = {P}_FLAG_NONFINITE;",
        "        }",
        f"        return {P}_FLAG_NONFINITE;",
        "    }",
        f"    first = s->first ? {one} : {zero};",
        *law,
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


def exported_law(colloc: Any, n: int) -> tuple[ca.Function, list[str], list[str]]:
    """The law as C prints it, with its parameter names: ``(s, y, r, first) -> (u, s_next,
    raw)``, with a preview ``(s, y, r, slot, first) -> (u, s_next, raw, ahead)`` (the jet at
    ``t + H`` and the delay line's slot apart, so that the slot is read where it lies)."""
    law = colloc.step
    s, y, first = ca.SX.sym("s", law.size1_in(0)), ca.SX.sym("y", 4 * n), ca.SX.sym("f")
    r = ca.SX.sym("r", 5 * n)
    if colloc.slot is None:
        u, s_next, raw, _, _ = law(s, y, r, first)
        f = ca.Function("step", [s, y, r, first], [u, s_next, raw], {"cse": True})
        return f, ["s", "y", "r", "first"], ["u", "s_next", "raw"]
    slot = ca.SX.sym("slot", law.size1_in(2) - 5 * n)
    u, s_next, raw, _, ahead = law(s, y, ca.vertcat(r, slot), first)
    f = ca.Function("step", [s, y, r, slot, first], [u, s_next, raw, ahead], {"cse": True})
    return f, ["s", "y", "r", "slot", "first"], ["u", "s_next", "raw", "ahead"]


def render_arm(
    name: str, spec: Spec, precision: str, design_sha: str, spec_sha: str
) -> tuple[str, str]:
    """``(<name>_arm.h, <name>_arm.c)`` as text."""
    from seadesign.design.arm.gains import collocated_gains
    from seadesign.design.arm.law import collocated_law

    colloc = collocated_law(spec, collocated_gains(spec))
    law, slices, reset = colloc.step, colloc.slices, colloc.reset
    t = Target(precision)
    p = f"{name}_arm"
    n, ns = len(spec.joints), law.size1_in(0)
    step, ins, outs = exported_law(colloc, n)
    lag = (slices["u"].stop - slices["u"].start) // n - 1
    stamp = file_stamp(design_sha, spec_sha, precision)
    h = _arm_header(p, stamp, t, spec, ns, lag, law.size1_out(4))
    c, trig = _source_open(p, stamp, precision)
    body = print_function(step, f"{p}_law", t, ins, outs, **trig, inplace=(0, 1))
    body.append("")
    body += print_function(reset, f"{p}_initial", t, ["y"], ["s"], **trig)
    body.append("")
    if colloc.slot is not None:
        body += print_function(colloc.slot, f"{p}_slot", t, ["r"], ["slot"], **trig)
        body.append("")
    preview = colloc.slot is not None
    body += _arm_reset(p, t, preview)
    if preview:
        body += _arm_preload(p)
    limits = [j.torque_limit for j in spec.joints]
    body += _arm_step(p, t, slices["u"].start, limits, preview)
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
