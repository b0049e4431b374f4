"""The kernels of the generated C: one joint's step and reset printed from its program
(``codegen.program``), as straight-line code or, where a kernel is one of a kind, as loops over
its coefficient table (``seadesign.embedded.codegen.emit`` chooses and assembles the file).

Every sum is printed in the program's order (``codegen.sums``) and every literal as
``Target.lit`` prints it (``codegen.target``), so the C equals the interpreted program bit for
bit.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from seadesign.embedded.codegen.program import DEFLECTION, JointProgram, Terms, uses
from seadesign.embedded.codegen.row_runs import _operand, gathers, term_kind
from seadesign.embedded.codegen.sums import Reader
from seadesign.embedded.codegen.target import Target


@dataclass(frozen=True)
class Layout:
    """A joint program with its coefficients taken out: the sums' operands and how each
    coefficient prints (``_kind``), in program order, and the table of the other coefficients
    in the order the kernel reads them. Joints with equal shapes share one kernel."""

    shape: tuple[Any, ...]
    table: tuple[Any, ...]


def program_rows(prog: JointProgram) -> list[Terms]:
    """Every sum of the program, in the fixed order kernels and tables use."""
    return [
        *prog.zn,
        *prog.d,
        *prog.gn,
        prog.raw,
        *prog.reset_z,
        *prog.reset_g,
    ]


def layout(prog: JointProgram) -> Layout:
    shape: list[Any] = [prog.mode, prog.ng, prog.limit is not None]
    table: list[Any] = []
    for row in program_rows(prog):
        shape.append(tuple((a, term_kind(c)) for c, a in row))
        table += [c for c, _ in row if term_kind(c) == "c"]
    if prog.limit is not None:
        table.append(prog.limit)
    return Layout(tuple(shape), tuple(table))


def _deflections(rows: Sequence[Terms], indent: str, t: Target) -> list[str]:
    """Declarations of the deflection operands the rows use (``program.DEFLECTION``)."""
    return [
        f"{indent}{t.ctype} {name} = {_operand(a)} - {_operand(b)};"
        for name, (a, b) in DEFLECTION.items()
        if uses(tuple(rows), name)
    ]


def _state_locals(R: Reader, head: str, rows: Sequence[Terms], t: Target) -> list[str]:
    """The stored states (``z<k>`` or ``g<k>``) that ``rows`` read, copied into locals of those
    names before the rows write the new states over them (no copy of the new state after)."""
    names = [f"{head}{k}" for k in range(6) if uses(tuple(rows), f"{head}{k}")]
    R.scalars = set(names)
    return [f"        const {t.ctype} {a} = j->{head}[{a[1:]}];" for a in names]


def _check(t: Target, P: str, loops: bool) -> list[str]:
    """The finiteness check of a step's inputs: on a non-finite one the joint holds its output
    and state, and the step returns ``FLAG_NONFINITE``."""
    # x - x is +0 for a finite x and NaN for an infinite or NaN one, so the sum is +0 exactly
    # when every input is finite (math.isfinite in the program): 17 additions instead of nine
    # classify-compare-branch sequences, smaller and faster on the Cortex-M4F.
    # In a loop layout the sum is two loops (half the code, ~10 instructions more).
    finite = " + ".join(
        [f"(y[{k}] - y[{k}])" for k in range(4)] + [f"(r[{k}] - r[{k}])" for k in range(5)]
    )
    if loops:
        check = [
            f"    {{ {t.ctype} nf = r[0] - r[0];",  # two loops of 4: GCC keeps them
            "      for (k = 1; k < 5; ++k) { nf = nf + (r[k] - r[k]); }",
            "      for (k = 0; k < 4; ++k) { nf = nf + (y[k] - y[k]); }",
            f"      if (!(nf == {t.lit(0.0)})) {{",
            f"          *u = j->up; j->flags = {P}_FLAG_NONFINITE; /* hold */",
            "          return j->flags;",
            "      } }",
        ]
    else:
        check = [
            f"    if (!({finite} == {t.lit(0.0)})) {{",
            f"        *u = j->up; j->flags = {P}_FLAG_NONFINITE; /* hold */",
            "        return j->flags;",
            "    }",
        ]
    return check


def _observer(R: Reader, prog: JointProgram, t: Target) -> list[str]:
    """The observer stage of a step: the new observer state (not on the first step) and the
    disturbance estimates ``d`` (Eqs. (10)-(11)), the table's first reads."""
    lines = [
        "    if (!j->first) { /* the first step starts from the stored states */",
        *_deflections(prog.zn, "        ", t),
        *_state_locals(R, "z", prog.zn, t),
    ]
    lines += R.stage("j->z", prog.zn, "        ")  # Eq. (11), FOH
    lines.append("    }")
    R.scalars = set()
    lines += R.stage("d", prog.d, "    ")  # Eq. (10)
    return lines


def observer_key(prog: JointProgram) -> tuple[Any, ...]:
    """Kernels whose observer stages have this key print the same code for it (position and
    force joints alike: the observer does not depend on the mode)."""
    return tuple(tuple((a, term_kind(c)) for c, a in row) for row in (*prog.zn, *prog.d))


def observer_function(prog: JointProgram, fn: str, t: Target, p: str, loops: bool) -> list[str]:
    """``_observer`` as a static function of its own (``fn``), which kernels of different
    shapes with the same ``observer_key`` call: its code once instead of once per kernel."""
    real = f"{p}_real"
    body = [*_check(t, p.upper(), loops), *_observer(Reader(t, loops), prog, t)]
    uses_k = any(re.search(r"\bk\b", line) for line in body)
    return [
        f"static int {fn}(const {real} *c, {p}_joint_state *j, const {real} *y,",
        f"    const {real} *r, {real} *u, {real} *d)",
        "{",
        *(["    int k;"] if uses_k else []),
        *body,
        "    return 0;",
        "}",
    ]


class Kernel(NamedTuple):
    """One kernel's C: its two static functions and the table they read, in reading order."""

    step: list[str]
    reset: list[str]
    table: list[Any]


def _observer_call(R: Reader, prog: JointProgram, t: Target, loops: bool, fn: str) -> list[str]:
    """The step's call of the shared observer function ``fn`` (``observer_function``), whose
    table entries, read in the same order, come first in ``R``'s table."""
    _observer(R0 := Reader(t, loops), prog, t)
    R.k, R.table = R0.k, list(R0.table)
    return [
        f"    if ({fn}(c, j, y, r, u, d)) {{ /* held */",
        "        return j->flags;",
        "    }",
    ]


def _generator(R: Reader, prog: JointProgram, t: Target) -> list[str]:
    """The force generator's new state (not on the first step), from the stored one."""
    if not prog.ng:
        return []
    lines = ["    if (!j->first) {"]
    lines += _state_locals(R, "g", prog.gn, t)
    lines += R.stage("j->g", prog.gn, "        ")
    lines.append("    }")
    R.scalars = set()
    return lines


def _law(R: Reader, prog: JointProgram, t: Target, P: str, gather: bool) -> list[str]:
    """The torque ``raw`` of the law (Eqs. (15)-(16); ``gather``: a one-joint loop kernel,
    which may print it as ``Reader.gathered``), clipped to the limit, applied and flagged. The
    limit prints as ``@LIMIT@``: its table entry comes after all the sums' (``kernel``)."""
    lines = [f"    {{ {t.ctype} raw;"]
    if gather and gathers(prog.raw):  # Eqs. (15)-(16)
        lines += R.gathered("raw", prog.raw, "      ")
    else:
        lines += R.statements("raw", prog.raw, "      ")
    if prog.limit is not None:
        lim = "@LIMIT@"  # the table entry after all the sums' (reset's come later)
        lines.append(f"      {t.ctype} v = raw > {lim} ? {lim} : (raw < -{lim} ? -{lim} : raw);")
        lines.append(f"      j->flags = (v != raw) ? {P}_FLAG_SATURATED : 0;")
    else:
        lines.append(f"      {t.ctype} v = raw;")
        lines.append("      j->flags = 0;")
    lines.append("      *u = v; j->up = v; }")
    return lines


def _step_close(prog: JointProgram) -> list[str]:
    """The end of a step: the inputs the next step reads kept, the first-step mark cleared."""
    # The generator's inputs of this step, for the next: only the entries its rows read (a
    # force generator reads one or two of the eleven); the others keep reset's zeros. The
    # outputs are the same (nothing reads them), and the copy costs 2 instructions per entry.
    lines = [f"    j->rp[{c}] = r[{c}];" for c in range(5) if uses(prog.gn, f"rp{c}")]
    lines += [f"    j->dp[{c}] = d[{c}];" for c in range(6) if uses(prog.gn, f"dp{c}")]
    lines.append("    for (k = 0; k < 4; ++k) { j->xp[k] = y[k]; }")
    lines.append("    j->first = 0;")
    lines.append("    return j->flags;")
    lines.append("}")
    return lines


def _step(
    R: Reader,
    prog: JointProgram,
    fn: str,
    t: Target,
    p: str,
    literals: bool,
    observer: str | None,
) -> list[str]:
    """``<fn>_step``: the finiteness check and the observer stage (or the call of the shared
    ``observer``), the generator, the law and the end of the step; the table reads in that
    order (``R.loops``: loops, ``literals``: see ``Reader``)."""
    real, P, loops = f"{p}_real", p.upper(), R.loops
    step = [
        f"static int {fn}_step(const {real} *c, {p}_joint_state *j, const {real} *y,",
        f"    const {real} *r, {real} *u)",
        "{",
        "    int k;",
        f"    {t.ctype} d[6];",
        "    (void)c; /* no table: coefficients all +-1, or printed as literals */",
    ]
    if observer is None:
        step += _check(t, P, loops)
        step += _observer(R, prog, t)
    else:  # the shared function reads the table's first entries, in the same order
        step += _observer_call(R, prog, t, loops, observer)
    step += _generator(R, prog, t)
    step += _law(R, prog, t, P, loops and literals)
    step += _step_close(prog)
    return step


def _reset(R: Reader, prog: JointProgram, fn: str, t: Target, p: str) -> list[str]:
    """``<fn>_reset``: the observer and generator states from the measurement (their table
    reads after the step's), the kept inputs and torque zero, the first-step mark set."""
    real = f"{p}_real"
    zero = t.lit(0.0)
    # The measurements the reset sums read, in locals: stores to the state could alias y.
    R.scalars = {f"y{k}" for k in range(4) if uses((*prog.reset_z, *prog.reset_g), f"y{k}")}
    reset = [
        f"static void {fn}_reset(const {real} *c, {p}_joint_state *j, const {real} *y)",
        "{",
        "    int k;",
        *[f"    const {t.ctype} {a} = y[{a[1:]}];" for a in sorted(R.scalars)],
        *_deflections(prog.reset_z, "    ", t),
        "    (void)c;",
    ]
    reset += R.stage("j->z", prog.reset_z, "    ")
    reset += R.stage("j->g", prog.reset_g, "    ")
    reset += [
        "    for (k = 0; k < 4; ++k) { j->xp[k] = y[k]; }",
        f"    for (k = 0; k < 5; ++k) {{ j->rp[k] = {zero}; }}",
        f"    for (k = 0; k < 6; ++k) {{ j->dp[k] = {zero}; }}",
        f"    j->up = {zero};",
        "    j->flags = 0;",
        "    j->first = 1;",
        "}",
    ]
    return reset


def kernel(
    prog: JointProgram,
    fn: str,
    t: Target,
    p: str,
    loops: bool = False,
    literals: bool = False,
    observer: str | None = None,
) -> Kernel:
    """The two static functions of one kernel, straight-line code over the program's non-zero
    coefficients (read from the joint's table ``c``, or in loops: ``loops``; ``literals``: see
    ``Reader``), and the table they read, in reading order: the step's sums, the reset's, the
    limit. ``observer``: the name of an ``observer_function`` the step calls for its observer
    stage (whose table entries, read by that function, come first)."""
    R = Reader(t, loops, literals)
    step = _step(R, prog, fn, t, p, literals, observer)
    reset = _reset(R, prog, fn, t, p)
    if prog.limit is not None:
        step = [line.replace("@LIMIT@", f"c[{R.k}]") for line in step]
        R.read([prog.limit])
    return Kernel(step, reset, R.table)
