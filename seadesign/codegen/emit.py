"""C99 source of the discrete controller, printed from the one Python definition.

The numbers are those of ``controller.DiscreteJoint`` (the matrices the Python reference steps
with); Python resolves everything - which coefficients are structurally zero, the order of every
sum, each literal's text - and this module only prints it. Per joint and sample the generated
``<name>_step`` runs the stages of ``DiscreteJoint`` as straight-line code over the non-zero
coefficients only (the observer's two channels each see three of the four measurements, the
torque enters the matched channel only, the generator sees only its own inputs), so the work is
the arithmetic of the law and nothing else. No dynamic memory, no recursion, no library beyond
``<math.h>`` (``isfinite``) and ``<stdint.h>``; every symbol and macro carries the spec's name.

Literals: float64 as the shortest repr that round-trips (``repr``), float32 as the float32
value's shortest round-trip text (9 significant digits at most) with an ``f`` suffix, so the
same design always prints the same bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from seadesign.codegen.program import JointProgram, Terms, joint_program
from seadesign.controller import FLAG_NONFINITE, FLAG_SATURATED, DiscreteJoint


@dataclass(frozen=True)
class Target:
    precision: str  # "float32" | "float64"

    @property
    def ctype(self) -> str:
        return "float" if self.precision == "float32" else "double"

    def lit(self, x: float) -> str:
        if self.precision == "float32":
            v = np.float32(x)
            text = (
                np.format_float_positional(v, unique=True, trim="-")
                if abs(v) >= 1e-4 and abs(v) < 1e7
                else np.format_float_scientific(v, unique=True, trim="-")
            )
            if "." not in text and "e" not in text:
                text += ".0"
            return f"{text}f"
        text = repr(float(x))
        if "." not in text and "e" not in text and "inf" not in text:
            text += ".0"
        return text


#: The flags the exported code must compile under without a warning (and what SIL builds use):
#: C99, all warnings as errors, no multiply-add contraction (results match the interpreted
#: program and the Cortex-M4F build bit for bit only without it).
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off")


def _operand(name: str, i: int) -> str:
    """C expression of a program operand of joint ``i``."""
    J = f"s->j[{i}]"
    for prefix, c in (
        ("zn", "zn"),
        ("gn", "gn"),
        ("xp", f"{J}.xp"),
        ("rp", f"{J}.rp"),
        ("dp", f"{J}.dp"),
    ):
        if name.startswith(prefix):
            return f"{c}[{name[len(prefix) :]}]"
    if name == "up":
        return f"{J}.up"
    head, k = name[0], name[1:]
    return {
        "z": f"{J}.z[{k}]",
        "g": f"{J}.g[{k}]",
        "d": f"d[{k}]",
        "y": f"y[{4 * i + int(k)}]",
        "r": f"r[{5 * i + int(k)}]",
    }[head]


def _sum(terms: Terms, i: int, t: Target) -> str:
    """``c1 * a1 + c2 * a2 + ...`` in the program's order (C's + associates left to right)."""
    parts = []
    for c, a in terms:
        # Multiplying by +-1 is exact in IEEE arithmetic: print the operand (or its negation)
        # and save the literal and the multiply; the interpreted program computes c * a and
        # gets the same bits.
        if float(c) == 1.0:
            parts.append(_operand(a, i))
        elif float(c) == -1.0:
            parts.append(f"-{_operand(a, i)}")
        else:
            parts.append(f"{t.lit(float(c))} * {_operand(a, i)}")
    return " + ".join(parts) if parts else t.lit(0.0)


def joint_step(prog: JointProgram, i: int, t: Target, p: str) -> list[str]:
    """Statements of one joint's step (inside ``<p>_step``; ``s->j[i]`` is its state)."""
    J = f"s->j[{i}]"
    ng = prog.ng
    finite = " && ".join(
        [f"isfinite(y[{4 * i + k}])" for k in range(4)]
        + [f"isfinite(r[{5 * i + k}])" for k in range(5)]
    )
    lines = [f"/* joint {i}: {prog.name} ({prog.mode}) */"]
    lines.append(f"if (!({finite})) {{")
    lines.append(f"    u[{i}] = {J}.up; {J}.flags = {p.upper()}_FLAG_NONFINITE; /* hold */")
    lines.append("} else {")
    lines.append(f"    {t.ctype} zn[6], d[6];" + (f" {t.ctype} gn[{ng}];" if ng else ""))
    lines.append(f"    if ({J}.first) {{")
    lines.append("        for (k = 0; k < 6; ++k) { zn[k] = " + J + ".z[k]; }")
    lines.append("    } else {")
    lines += [f"        zn[{k}] = {_sum(prog.zn[k], i, t)};" for k in range(6)]
    lines.append("    }")
    lines += [f"    d[{k}] = {_sum(prog.d[k], i, t)};" for k in range(6)]  # Eq. (10)
    if ng:
        lines.append(f"    if ({J}.first) {{")
        lines.append(f"        for (k = 0; k < {ng}; ++k) {{ gn[k] = {J}.g[k]; }}")
        lines.append("    } else {")
        lines += [f"        gn[{k}] = {_sum(prog.gn[k], i, t)};" for k in range(ng)]
        lines.append("    }")
    lines.append(f"    {{ {t.ctype} raw = {_sum(prog.raw, i, t)};")
    if prog.limit is not None:
        lim = t.lit(float(prog.limit))
        lines.append(f"      {t.ctype} v = raw > {lim} ? {lim} : (raw < -{lim} ? -{lim} : raw);")
        lines.append(f"      {J}.flags = (v != raw) ? {p.upper()}_FLAG_SATURATED : 0;")
    else:
        lines.append(f"      {t.ctype} v = raw;")
        lines.append(f"      {J}.flags = 0;")
    lines.append(f"      u[{i}] = v; {J}.up = v; }}")
    lines.append("    for (k = 0; k < 6; ++k) { " + J + ".z[k] = zn[k]; }")
    if ng:
        lines.append(f"    for (k = 0; k < {ng}; ++k) {{ {J}.g[k] = gn[k]; }}")
        lines.append(f"    for (k = 0; k < 5; ++k) {{ {J}.rp[k] = r[{5 * i} + k]; }}")
        lines.append(f"    for (k = 0; k < 6; ++k) {{ {J}.dp[k] = d[k]; }}")
    lines.append(f"    for (k = 0; k < 4; ++k) {{ {J}.xp[k] = y[{4 * i} + k]; }}")
    lines.append(f"    {J}.first = 0;")
    lines.append("}")
    lines.append(f"flags |= {J}.flags;")
    return lines


def joint_reset(prog: JointProgram, i: int, t: Target) -> list[str]:
    J = f"s->j[{i}]"
    out = [f"/* joint {i}: {prog.name} */"]
    out += [f"{J}.z[{k}] = {_sum(prog.reset_z[k], i, t)};" for k in range(6)]
    out += [f"{J}.g[{k}] = {_sum(prog.reset_g[k], i, t)};" for k in range(prog.ng)]
    out.append(f"for (k = 0; k < 4; ++k) {{ {J}.xp[k] = y[{4 * i} + k]; }}")
    out.append(f"for (k = 0; k < 5; ++k) {{ {J}.rp[k] = {t.lit(0.0)}; }}")
    out.append(f"for (k = 0; k < 6; ++k) {{ {J}.dp[k] = {t.lit(0.0)}; }}")
    out += [f"{J}.up = {t.lit(0.0)};", f"{J}.flags = 0;", f"{J}.first = 1;"]
    return out


def _indent(lines: list[str], n: int = 4) -> list[str]:
    return [(" " * n + line) if line else line for line in lines]


def render(
    name: str, joints: Sequence[DiscreteJoint], precision: str, design_sha: str, spec_sha: str
) -> tuple[str, str]:
    """``(<name>.h, <name>.c)`` as text."""
    t = Target(precision)
    P, p = name.upper(), name
    n = len(joints)
    ng = max([j.n_generator for j in joints] + [1])
    stamp = (
        f"/* Generated by seadesign from design {design_sha} (spec {spec_sha}), "
        f"{precision}. Do not edit. */"
    )
    h = [
        stamp,
        f"#ifndef {P}_H",
        f"#define {P}_H",
        "",
        "#include <stdint.h>",
        "",
        f"#define {P}_NUM_JOINTS {n}",
        f"#define {P}_SAMPLE_TIME {t.lit(joints[0].sample_time)}",
        f"#define {P}_FLAG_SATURATED {FLAG_SATURATED}",
        f"#define {P}_FLAG_NONFINITE {FLAG_NONFINITE}",
        "",
        f"typedef {t.ctype} {p}_real;",
        "",
        "/* One joint's controller state: observer z (matched, mismatched channels), force",
        "   generator g, last measurement, applied torque and generator inputs. */",
        "typedef struct {",
        f"    {p}_real z[6];",
        f"    {p}_real g[{ng}];",
        f"    {p}_real xp[4];",
        f"    {p}_real rp[5];",
        f"    {p}_real dp[6];",
        f"    {p}_real up;",
        "    int32_t flags;",
        "    int32_t first;",
        f"}} {p}_joint_state;",
        "",
        f"typedef struct {{ {p}_joint_state j[{P}_NUM_JOINTS]; }} {p}_state;",
        "",
        "/* y: per joint qJ, qJ', qm, qm' (motor angle, motor velocity, link angle, link",
        "   velocity). Starts the observers from the static estimate (no jump at rest). */",
        f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS]);",
        "",
        "/* r: per joint 5 values - position joints: q_ref and its first four derivatives;",
        "   force joints: tau_ref, tau_ref', tau_ref'', 0, 0. u: per joint motor torque.",
        "   Returns 0 or the OR of the joints' flags; a joint with a non-finite measurement",
        "   or reference holds its last output and keeps its state (FLAG_NONFINITE). */",
        f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],",
        f"    const {p}_real r[5 * {P}_NUM_JOINTS], {p}_real u[{P}_NUM_JOINTS]);",
        "",
        f"#endif /* {P}_H */",
        "",
    ]
    c = [stamp, f'#include "{p}.h"', "", "#include <math.h>", ""]
    c.append(f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS])")
    c.append("{")
    c.append("    int k;")
    progs = [joint_program(j, precision) for j in joints]
    for i, prog in enumerate(progs):
        c += _indent(joint_reset(prog, i, t))
    c.append("}")
    c.append("")
    c.append(f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],")
    c.append(f"    const {p}_real r[5 * {P}_NUM_JOINTS], {p}_real u[{P}_NUM_JOINTS])")
    c.append("{")
    c.append("    int k;")
    c.append("    int flags = 0;")
    for i, prog in enumerate(progs):
        c += _indent(joint_step(prog, i, t, p))
    c.append("    return flags;")
    c.append("}")
    c.append("")
    return "\n".join(h), "\n".join(c)
