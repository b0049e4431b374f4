"""The sums of a kernel printed as C (``codegen.kernels`` assembles them into the step and the
reset): each sum in the program's order, as one expression, as loops over the rows ``row_runs``
groups, or as statements adding left to right, while numbering the coefficient-table entries
they read.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from seadesign.embedded.codegen.program import Terms
from seadesign.embedded.codegen.row_runs import (
    GATHER_LOOP_MIN,
    INDEXED,
    SEGMENT_MIN,
    _operand,
    k_index,
    paired,
    runs,
    segments,
    term_kind,
)
from seadesign.embedded.codegen.target import Target


class Reader:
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
        ``row_runs`` groups (one row's code, the table read through ``q``); in a kernel of one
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
