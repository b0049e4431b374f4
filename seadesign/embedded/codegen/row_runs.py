"""Which terms and rows of a joint program a loop layout groups (``codegen.sums`` prints
them): the C text of an operand, how a coefficient prints, runs of rows one loop body computes,
pairs of runs that share a loop, segments of one sum over
consecutive elements of an array, and sums printed over a gathered copy of their operands.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from seadesign.embedded.codegen.program import DEFLECTION, Terms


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


INDEXED = re.compile(r"([a-z]+)(\d+)")

#: A sum ``sums.Reader.gathered`` prints: at least this many terms (a shorter one costs less
#: as literals than the copy and the loop). Its copies of a run of one array's elements are a
#: loop from ``GATHER_LOOP_MIN`` elements on.
GATHER_MIN = 8
GATHER_LOOP_MIN = 3


def gathers(terms: Terms) -> bool:
    """Whether a one-joint loop kernel prints ``terms`` as ``sums.Reader.gathered``: a long
    sum that ``statements`` would print all as literals (no run it loops over). Where part of the
    sum is a loop already, the copies cost more than they save (PIL, -Os: bench_sea's law,
    whose reference terms are a loop, +20 B and +80 instructions gathered; a force joint's,
    all literals, -24 B and +68 instructions)."""
    return len(terms) >= GATHER_MIN and not segments(terms[1:])


#: Shortest loop a loop layout prints: a loop over ``SEGMENT_MIN`` or more terms of one sum
#: (consecutive elements of one array), over a run of rows with at least ``RUN_MIN_TERMS`` table
#: terms each. A literal term costs 16 B (operand and coefficient loads, a multiply-accumulate,
#: the pool word), a loop about 20 B once and 3 instructions per term more. Measured on the PIL
#: build (-Os; bench_sea / a force joint alone): 852 B / 1016 B with (4, 2); (3, 2) +24 / +48 B,
#: (4, 1) +40 / +52 B, (3, 1) +64 / +108 B. (Under -O2 GCC also unrolled the shorter loops and
#: folded their coefficients into literal pools, storing them twice.)
SEGMENT_MIN = 4
RUN_MIN_TERMS = 2


def segments(terms: Terms) -> list[tuple[int, int]]:
    """``(start, length)`` of the runs ``statements`` loops over: table terms whose operands are
    ``a{i}, a{i+1}, ...`` of one array, at least ``SEGMENT_MIN`` long."""
    out: list[tuple[int, int]] = []
    n = 0
    while n < len(terms):
        m = INDEXED.fullmatch(terms[n][1])
        end = n + 1
        if m and term_kind(terms[n][0]) == "c" and m[1] not in ("w", "wp"):
            while end < len(terms):
                e = INDEXED.fullmatch(terms[end][1])
                if not (e and e[1] == m[1] and int(e[2]) == int(m[2]) + end - n):
                    break
                if term_kind(terms[end][0]) != "c":
                    break
                end += 1
        if end - n >= SEGMENT_MIN:
            out.append((n, end - n))
        n = end
    return out


def runs(rows: Sequence[Terms], operand: Any = _operand) -> list[tuple[int, int, list[str]]]:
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


def k_index(start: int) -> str:
    return f"{start} + k" if start else "k"


def paired(
    rows: Sequence[Terms],
    run: tuple[int, int, list[str]],
    other: tuple[int, int, list[str]],
    out: str,
) -> list[int] | None:
    """The term positions at which the rows of run ``other`` have the same coefficients as
    those of ``run`` (table terms, row for row), if the two runs can share one loop: the same
    number of rows, ``other`` right after ``run``, at least one shared coefficient, and neither
    reading ``out`` (the loop writes both runs' rows in turn, not all of the first first).
    ``None`` if they cannot."""
    (s1, n1, ops1), (s2, n2, ops2) = run, other
    if n1 != n2 or n2 < 2 or s2 != s1 + n1:
        return None
    if any(out in op for op in (*ops1, *ops2)):
        return None
    shared = [
        t
        for t, (c, _) in enumerate(rows[s1])
        if term_kind(c) == "c"
        and t < len(rows[s2])
        and term_kind(rows[s2][t][0]) == "c"
        and all(rows[s1 + k][t][0] == rows[s2 + k][t][0] for k in range(n1))
    ]
    return shared or None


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
        m = [INDEXED.fullmatch(a) for a in names]
        if not all(m) or len({x[1] for x in m if x}) != 1:
            return None
        idx = [int(x[2]) for x in m if x]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            return None
        text = _operand(a0)
        base = text[: text.rindex("[")]
        ops.append(f"{base}[{idx[0]} + k]" if idx[0] else f"{base}[k]")
    return ops
