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
from seadesign.embedded.codegen.runs import (
    GATHER_LOOP_MIN,
    INDEXED,
    SEGMENT_MIN,
    _operand,
    gathers,
    k_index,
    paired,
    runs,
    segments,
    term_kind,
)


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
        ``runs`` groups (one row's code, the table read through ``q``); in a kernel of one
        joint (``literals``), two runs that ``paired`` matches share one loop, the second's
        coefficients equal to the first's read once (the observer's two channels: one Phi
        block; PIL -Os: -52 B and -13 instructions for bench_sea)."""
        lines: list[str] = []
        groups = runs(rows, self.operand) if self.loops else [(i, 1, []) for i in range(len(rows))]
        n = 0
        while n < len(groups):
            start, count, ops = groups[n]
            if count == 1:
                lines.append(f"{indent}{out}[{start}] = {self.sum(rows[start])};")
                n += 1
                continue
            second = groups[n + 1] if n + 1 < len(groups) else None
            # Only in a kernel of one joint: whether two runs pair depends on the coefficients'
            # values (the channels' Phi blocks are equal in float32, not always in float64),
            # and joints that share a kernel or an observer function must read alike.
            pair = self.literals and second is not None
            shared = paired(rows, groups[n], second, out) if pair and second else None
            a = [i for i, (c, _) in enumerate(rows[start]) if term_kind(c) == "c"]
            if shared is None or second is None:
                block = [
                    [c for c, _ in rows[start + k] if term_kind(c) == "c"] for k in range(count)
                ]
            else:
                own = [t for t in range(len(rows[second[0]])) if t not in shared]
                own = [t for t in own if term_kind(rows[second[0]][t][0]) == "c"]
                block = [
                    [rows[start + k][t][0] for t in a] + [rows[second[0] + k][t][0] for t in own]
                    for k in range(count)
                ]
            first = self.read([c for b in block for c in b])
            lines.append(f"{indent}for (k = 0; k < {count}; ++k) {{")
            lines.append(
                f"{indent}    const {self.t.ctype} *q = c + {first} + {len(block[0])} * k;"
            )
            body = self.sum(rows[start], ops, lambda i: f"q[{i}]")
            lines.append(f"{indent}    {out}[{k_index(start)}] = {body};")
            if shared is not None and second is not None:
                b_table = [t for t, (c, _) in enumerate(rows[second[0]]) if term_kind(c) == "c"]
                index = {t: (a.index(t) if t in shared else len(a) + own.index(t)) for t in b_table}
                reads = [f"q[{index[t]}]" for t in b_table]
                body = self.sum(rows[second[0]], second[2], reads.__getitem__)
                lines.append(f"{indent}    {out}[{k_index(second[0])}] = {body};")
                n += 1
            lines.append(f"{indent}}}")
            n += 1
        return lines

    def gathered(self, out: str, terms: Terms, indent: str) -> list[str]:
        """``out = <sum>`` as one loop over a local copy of its operands (``op``) and the
        coefficients in the table: ``out = c0 op0``, then ``out = out + ck opk`` left to right,
        the order of the expression. A +-1 term reads +-1 from the table: the product is then
        exact, so the sum has the same bits as ``out + a`` or ``out - a``. The copies of runs of
        one array are loops. Smaller than a literal per term where one joint has the kernel
        (about 4 B a term instead of 16, for about 5 instructions a term more)."""
        ops = [self.operand(a) for _, a in terms]
        lines = [f"{indent}{self.t.ctype} op[{len(terms)}];"]
        n = 0
        while n < len(terms):
            m = INDEXED.fullmatch(terms[n][1])
            end = n + 1
            while m and m[1] not in ("w", "wp") and end < len(terms):
                e = INDEXED.fullmatch(terms[end][1])
                if not (e and e[1] == m[1] and int(e[2]) == int(m[2]) + end - n):
                    break
                end += 1
            if end - n >= GATHER_LOOP_MIN:
                base = ops[n][: ops[n].rindex("[")]
                src = f"{base}[{k_index(int(m[2]))}]" if m else ""
                lines.append(
                    f"{indent}for (k = 0; k < {end - n}; ++k) {{ op[{k_index(n)}] = {src}; }}"
                )
            else:
                lines += [f"{indent}op[{i}] = {ops[i]};" for i in range(n, end)]
            n = end
        first = self.read(
            [
                c if term_kind(c) == "c" else type(c)(1.0 if term_kind(c) == "+" else -1.0)
                for c, _ in terms
            ]
        )
        lines.append(f"{indent}{out} = c[{first}] * op[0];")
        body = f"{out} = {out} + c[{first} + k] * op[k];"
        lines.append(f"{indent}for (k = 1; k < {len(terms)}; ++k) {{ {body} }}")
        return lines

    def statements(self, out: str, terms: Terms, indent: str) -> list[str]:
        """``out = <sum>`` as statements: each run of ``SEGMENT_MIN`` or more table terms over
        consecutive elements of one array (``Fr r``: ``r[0..4]``) a loop, still adding left to
        right (``out = out + c * a``, the order of the expression)."""
        if not self.loops or not terms:
            return [f"{indent}{out} = {self.sum(terms)};"]
        loops = {start: length for start, length in segments(terms)}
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
    if loops and literals and gathers(prog.raw):  # Eqs. (15)-(16)
        step += R.gathered("raw", prog.raw, "      ")
    else:
        step += R.statements("raw", prog.raw, "      ")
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
