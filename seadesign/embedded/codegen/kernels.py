"""The kernels of the generated C: one joint's step and reset printed from its program
(``codegen.program``), as straight-line code or, where a kernel is one of a kind, as loops over
its coefficient table (``seadesign.embedded.codegen.emit`` chooses and assembles the file).

Every sum is printed in the program's order and every literal as ``Target.lit`` prints it, so
the C equals the interpreted program bit for bit.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from seadesign.embedded.codegen.program import DEFLECTION, JointProgram, Terms, uses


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


def _operand(name: str) -> str:
    """C expression of a program operand inside a kernel (``j`` the joint's state, ``y``, ``r``
    its slices of the inputs). The new observer and generator states ``zn``, ``gn`` are
    written over the stored ones (``kernel``)."""
    arrays = (("zn", "j->z"), ("gn", "j->g"), ("xp", "j->xp"), ("rp", "j->rp"), ("dp", "j->dp"))
    for prefix, c in arrays:
        if name.startswith(prefix):
            return f"{c}[{name[len(prefix) :]}]"
    if name == "up":
        return "j->up"
    if name in DEFLECTION:
        return name
    head, k = name[0], name[1:]
    return {"z": f"j->z[{k}]", "g": f"j->g[{k}]", "d": f"d[{k}]", "y": f"y[{k}]", "r": f"r[{k}]"}[
        head
    ]


def term_kind(c: Any) -> str:
    """How a coefficient is printed: multiplying by +-1 is exact in IEEE arithmetic, so those
    print as the operand (or its negation) - no load, no multiply - and the interpreted program,
    which computes ``c * a``, gets the same bits. Every other coefficient is read from the
    joint's table."""
    return "+" if float(c) == 1.0 else ("-" if float(c) == -1.0 else "c")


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


class _Reader:
    """Prints sums while numbering the table entries they read (the table's order, ``table``).
    ``literals``: coefficients read outside loops print as literals instead (a kernel of one
    joint, where GCC folds reads of a constant table at constant offsets into literals anyway:
    in the table as well they would be stored twice)."""

    def __init__(self, t: Target, loops: bool = False, literals: bool = False) -> None:
        self.t, self.k, self.loops, self.literals = t, 0, loops, literals
        self.table: list[Any] = []
        self.scalars: set[str] = set()  # operands held in locals of their own name

    def operand(self, name: str) -> str:
        return name if name in self.scalars else _operand(name)

    def next(self, c: Any) -> str:
        if self.literals:
            return self.t.lit(float(c))
        self.table.append(c)
        self.k += 1
        return f"c[{self.k - 1}]"

    def read(self, coefficients: Sequence[Any]) -> int:
        """Appends the coefficients a loop reads to the table; their first index."""
        self.table += list(coefficients)
        self.k += len(coefficients)
        return self.k - len(coefficients)

    def sum(self, terms: Terms, ops: Sequence[str] | None = None, coef: Any = None) -> str:
        """``c1 * a1 + c2 * a2 + ...`` in the program's order (C's + associates left to right).
        ``ops``: the operands' C text (default ``_operand``); ``coef``: prints the i-th table
        read of this sum (default the next entry of the table)."""
        parts = []
        i = 0
        for n, (c, a) in enumerate(terms):
            kind = term_kind(c)
            op = self.operand(a) if ops is None else ops[n]
            if kind == "c":
                op = f"{self.next(c) if coef is None else coef(i)} * {op}"
                i += 1
            parts.append(f"-{op}" if kind == "-" else op)
        return " + ".join(parts) if parts else self.t.lit(0.0)

    def stage(self, out: str, rows: Sequence[Terms], indent: str) -> list[str]:
        """``out[i] = <sum of row i>`` for every row, a loop over each run of rows that
        ``_runs`` groups (one row's code, the table read through ``q``)."""
        lines: list[str] = []
        runs = _runs(rows, self.operand) if self.loops else [(i, 1, []) for i in range(len(rows))]
        for start, count, ops in runs:
            if count == 1:
                lines.append(f"{indent}{out}[{start}] = {self.sum(rows[start])};")
                continue
            m = sum(1 for c, _ in rows[start] if term_kind(c) == "c")
            first = self.read(
                [c for row in rows[start : start + count] for c, _ in row if term_kind(c) == "c"]
            )
            lines.append(f"{indent}for (k = 0; k < {count}; ++k) {{")
            lines.append(f"{indent}    const {self.t.ctype} *q = c + {first} + {m} * k;")
            body = self.sum(rows[start], ops, lambda i: f"q[{i}]")
            idx = f"{start} + k" if start else "k"
            lines.append(f"{indent}    {out}[{idx}] = {body};")
            lines.append(f"{indent}}}")
        return lines

    def statements(self, out: str, terms: Terms, indent: str) -> list[str]:
        """``out = <sum>`` as statements: each run of ``SEGMENT_MIN`` or more table terms over
        consecutive elements of one array (``Fr r``: ``r[0..4]``) a loop, still adding left to
        right (``out = out + c * a``, the order of the expression)."""
        if not self.loops or not terms:
            return [f"{indent}{out} = {self.sum(terms)};"]
        loops = {start: length for start, length in _segments(terms)}
        if 0 in loops:  # the sum starts with its first product, not with 0 + it
            loops[1] = loops.pop(0) - 1
            if loops[1] < SEGMENT_MIN:
                del loops[1]
        lines = [f"{indent}{out} = {self.sum(terms[:1])};"]
        n = 1
        while n < len(terms):
            if n not in loops:
                lines.append(f"{indent}{out} = {out} + {self.sum(terms[n : n + 1])};")
                n += 1
                continue
            length, name = loops[n], terms[n][1]
            text = _operand(name)
            i0 = int(name[len(name.rstrip("0123456789")) :])
            idx = f"{i0} + k" if i0 else "k"
            first = self.read([c for c, _ in terms[n : n + length]])
            lines.append(
                f"{indent}for (k = 0; k < {length}; ++k) {{ "
                f"{out} = {out} + c[{first} + k] * {text[: text.rindex('[')]}[{idx}]; }}"
            )
            n += length
        return lines


_INDEXED = re.compile(r"([a-z]+)(\d+)")

#: Shortest loop a loop layout prints: a loop over ``SEGMENT_MIN`` or more terms of one sum
#: (consecutive elements of one array), over a run of rows with at least ``RUN_MIN_TERMS`` table
#: terms each. Straight-line code costs 12 B per term (coefficient load, multiply, add: three
#: 32-bit FP instructions), a loop about 20 B more once and 3 instructions per term more, and
#: GCC -O2 unrolls shorter loops completely anyway (three iterations of a small body, measured)
#: - then it also folds the coefficients into literal pools, storing them twice.
SEGMENT_MIN = 4
RUN_MIN_TERMS = 2


def _segments(terms: Terms) -> list[tuple[int, int]]:
    """``(start, length)`` of the runs ``statements`` loops over: table terms whose operands are
    ``a{i}, a{i+1}, ...`` of one array, at least ``SEGMENT_MIN`` long."""
    out: list[tuple[int, int]] = []
    n = 0
    while n < len(terms):
        m = _INDEXED.fullmatch(terms[n][1])
        end = n + 1
        if m and term_kind(terms[n][0]) == "c" and m[1] not in ("w", "wp"):
            while end < len(terms):
                e = _INDEXED.fullmatch(terms[end][1])
                if not (e and e[1] == m[1] and int(e[2]) == int(m[2]) + end - n):
                    break
                if term_kind(terms[end][0]) != "c":
                    break
                end += 1
        if end - n >= SEGMENT_MIN:
            out.append((n, end - n))
        n = end
    return out


def _runs(rows: Sequence[Terms], operand: Any = _operand) -> list[tuple[int, int, list[str]]]:
    """Consecutive rows that one loop body can compute: the same length and coefficient kinds,
    and at each term either the same operand in every row or an array operand whose index steps
    by one per row (``d[k] = zn[k] + c * y1``). ``(start, count, operand texts with k)``."""
    out: list[tuple[int, int, list[str]]] = []
    i = 0
    while i < len(rows):
        n = i + 1
        ops: list[str] = []
        while n < len(rows):
            o = _loop_operands(rows[i : n + 1], operand)
            if o is None:
                break
            ops, n = o, n + 1
        if sum(1 for c, _ in rows[i] if term_kind(c) == "c") < RUN_MIN_TERMS:
            out += [(k, 1, []) for k in range(i, n)]
        else:
            out.append((i, n - i, ops))
        i = n
    return out


def _loop_operands(rows: Sequence[Terms], operand: Any = _operand) -> list[str] | None:
    first = rows[0]
    if any(len(r) != len(first) for r in rows):
        return None
    ops = []
    for t, (c0, a0) in enumerate(first):
        if any(term_kind(r[t][0]) != term_kind(c0) for r in rows):
            return None
        names = [r[t][1] for r in rows]
        if all(a == a0 for a in names):
            ops.append(operand(a0))
            continue
        if operand(a0) == a0:  # a local: no array to index
            return None
        m = [_INDEXED.fullmatch(a) for a in names]
        if not all(m) or len({x[1] for x in m if x}) != 1:
            return None
        idx = [int(x[2]) for x in m if x]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            return None
        text = _operand(a0)
        base = text[: text.rindex("[")]
        ops.append(f"{base}[{idx[0]} + k]" if idx[0] else f"{base}[k]")
    return ops


def _deflections(rows: Sequence[Terms], indent: str, t: Target) -> list[str]:
    """Declarations of the deflection operands the rows use (``program.DEFLECTION``)."""
    return [
        f"{indent}{t.ctype} {name} = {_operand(a)} - {_operand(b)};"
        for name, (a, b) in DEFLECTION.items()
        if uses(tuple(rows), name)
    ]


def _state_locals(R: _Reader, head: str, rows: Sequence[Terms], t: Target) -> list[str]:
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


def _observer(R: _Reader, prog: JointProgram, t: Target) -> list[str]:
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
    body = [*_check(t, p.upper(), loops), *_observer(_Reader(t, loops), prog, t)]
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


def kernel(
    prog: JointProgram,
    fn: str,
    t: Target,
    p: str,
    loops: bool = False,
    literals: bool = False,
    observer: str | None = None,
) -> tuple[list[str], list[str], list[Any]]:
    """``(step, reset, table)``: the two static functions of one kernel, straight-line code
    over the program's non-zero coefficients (read from the joint's table ``c``, or in loops:
    ``loops``; ``literals``: see ``_Reader``), and the table they read, in reading order.
    ``observer``: the name of an ``observer_function`` the step calls for its observer stage
    (whose table entries, read by that function, come first)."""
    R = _Reader(t, loops, literals)
    real, ng, P = f"{p}_real", prog.ng, p.upper()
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
        _observer(R0 := _Reader(t, loops), prog, t)
        R.k, R.table = R0.k, list(R0.table)
        step.append(f"    if ({observer}(c, j, y, r, u, d)) {{ /* held */")
        step.append("        return j->flags;")
        step.append("    }")
    if ng:
        step.append("    if (!j->first) {")
        step += _state_locals(R, "g", prog.gn, t)
        step += R.stage("j->g", prog.gn, "        ")
        step.append("    }")
        R.scalars = set()
    step.append(f"    {{ {t.ctype} raw;")
    step += R.statements("raw", prog.raw, "      ")  # Eqs. (15)-(16)
    if prog.limit is not None:
        lim = "@LIMIT@"  # the table entry after all the sums' (reset's come later)
        step.append(f"      {t.ctype} v = raw > {lim} ? {lim} : (raw < -{lim} ? -{lim} : raw);")
        step.append(f"      j->flags = (v != raw) ? {P}_FLAG_SATURATED : 0;")
    else:
        step.append(f"      {t.ctype} v = raw;")
        step.append("      j->flags = 0;")
    step.append("      *u = v; j->up = v; }")
    # The generator's inputs of this step, for the next: only the entries its rows read (a
    # force generator reads one or two of the eleven); the others keep reset's zeros. The
    # outputs are the same (nothing reads them), and the copy costs 2 instructions per entry.
    step += [f"    j->rp[{c}] = r[{c}];" for c in range(5) if uses(prog.gn, f"rp{c}")]
    step += [f"    j->dp[{c}] = d[{c}];" for c in range(6) if uses(prog.gn, f"dp{c}")]
    step.append("    for (k = 0; k < 4; ++k) { j->xp[k] = y[k]; }")
    step.append("    j->first = 0;")
    step.append("    return j->flags;")
    step.append("}")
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
    if prog.limit is not None:
        step = [line.replace("@LIMIT@", f"c[{R.k}]") for line in step]
        R.read([prog.limit])
    return step, reset, R.table
