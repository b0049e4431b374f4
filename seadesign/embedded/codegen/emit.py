"""C99 source of the discrete controller, printed from the one Python definition.

This module chooses each kernel's layout by size (``uses_loops``) and assembles the header and
the source; the kernels themselves are printed by ``seadesign.embedded.codegen.kernels``.

The numbers are those of ``controller.DiscreteJoint`` (the matrices the Python reference steps
with); Python resolves everything - which coefficients are structurally zero, the order of every
sum, each literal's text - and this module only prints it. Per joint and sample the generated
code runs the stages of ``DiscreteJoint`` as straight-line code over the non-zero coefficients
only (the observer's two channels each see the spring deflection and one velocity, the torque
enters the matched channel only, the generator sees only its own inputs), so the work is the
arithmetic of the law and nothing else.

Layout (what keeps flash small on a microcontroller): the code of a joint is a *kernel*, a
static function that reads its coefficients from a ``static const`` table in the order it uses
them; joints whose programs have the same shape (mode, operands, which coefficients are +-1)
share one kernel and differ only in their table. A coefficient then costs one table word and
one load with an immediate offset, instead of a literal-pool word, a PC-relative load and a copy
of the code per joint. ``<name>_step`` calls each joint's kernel in spec order. A kernel that
too few joints share to fit the flash budget straight (``uses_loops``) is printed as loops over
its table instead - one loop body per run of rows of one shape, a loop per long run of one
array in a single sum - with every sum still added in the program's order.

No dynamic memory, no recursion, no library beyond ``<stdint.h>``; every symbol and macro
carries the spec's name.

Literals: float64 as the shortest repr that round-trips (``repr``), float32 as the float32
value's shortest round-trip text (9 significant digits at most) with an ``f`` suffix, so the
same design always prints the same bytes.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from seadesign.design.controller import FLAG_NONFINITE, FLAG_SATURATED, DiscreteJoint
from seadesign.embedded.codegen.kernels import (
    kernel,
    layout,
    observer_function,
    observer_key,
    program_rows,
)
from seadesign.embedded.codegen.program import JointProgram, joint_program
from seadesign.embedded.codegen.row_runs import term_kind
from seadesign.embedded.codegen.target import Target, file_stamp, header_open

#: The flags the exported code must compile under without a warning (and what SIL builds use):
#: C99, all warnings as errors, no multiply-add contraction (results match the interpreted
#: program and the Cortex-M4F build bit for bit only without it).
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off")


#: Flash per joint the exported controller is laid out for (README: 1 KiB per joint on the
#: Cortex-M4F, float32).
FLASH_BUDGET_PER_JOINT = 1024
#: Size model of a straight-line kernel on the Cortex-M4F (GCC -Os, Thumb-2, the PIL build),
#: fitted to the PIL builds (one joint: bench_sea 1148 B, a force joint alone 1300 B; planar3:
#: 681 B/joint, three joints): a table term costs 9 B of code (coefficient load and a
#: multiply-accumulate) and its 4 B table word, a +-1 term 4 B of code; the rest of the step
#: and reset kernels (finiteness check, state copies, prologues, the first-step branch) about
#: 200 B; a kernel that several joints share is not inlined, and each joint's call and
#: pointer-relative code cost ~110 B.
STRAIGHT_BYTES_PER_TERM = 9
STRAIGHT_BYTES_PER_UNIT_TERM = 4
KERNEL_BYTES = 200
SHARED_CALL_BYTES = 110
TABLE_BYTES_PER_COEFFICIENT = 4


#: Kernels that call one shared observer function instead of each printing the stage: two
#: (bench_force: a position and a force joint, each one-of-a-kind). The stage is ~300 B of
#: code in a loop layout; the call and the table reads replacing a one-joint kernel's
#: literals cost ~20 B and ~10 instructions per joint.
OBSERVER_SHARED_MIN = 2


def straight_bytes_per_joint(prog: JointProgram, users: int) -> float:
    """Estimated flash per joint of ``prog``'s kernel as straight-line code shared by
    ``users`` joints: the code divided among them, plus each joint's own table."""
    terms = [c for row in program_rows(prog) for c, _ in row]
    n_table = sum(1 for c in terms if term_kind(c) == "c")
    code = (
        KERNEL_BYTES
        + STRAIGHT_BYTES_PER_TERM * n_table
        + STRAIGHT_BYTES_PER_UNIT_TERM * (len(terms) - n_table)
    )
    calls = SHARED_CALL_BYTES if users > 1 else 0
    return code / users + calls + TABLE_BYTES_PER_COEFFICIENT * (n_table + (prog.limit is not None))


def uses_loops(prog: JointProgram, users: int) -> bool:
    """Straight-line code is the fastest (no loop overhead, operands in registers); a kernel
    becomes loops - each run of rows of one shape one loop body, long single sums per array
    (``sums.Reader.stage``, ``sums.Reader.statements``) - only where it would not fit the flash
    budget per joint straight, which is where too few joints share it (one joint: ~1.4 KiB)."""
    return straight_bytes_per_joint(prog, users) > FLASH_BUDGET_PER_JOINT


def _header(joints: Sequence[DiscreteJoint], t: Target, p: str, stamp: str) -> list[str]:
    """``<name>.h``: the constants, the real type, the joints' state and the three functions."""
    P = p.upper()
    n = len(joints)
    ng = max([j.n_generator for j in joints] + [1])
    return [
        *header_open(P, stamp, "<stdint.h>"),
        f"#define {P}_NUM_JOINTS {n}",
        f"#define {P}_SAMPLE_TIME {t.lit(joints[0].sample_time)}",
        f"#define {P}_FLAG_SATURATED {FLAG_SATURATED}",
        f"#define {P}_FLAG_NONFINITE {FLAG_NONFINITE}",
        "",
        f"typedef {t.ctype} {p}_real;",
        "",
        "/* One joint's controller state: observer z (matched, mismatched channels), force",
        "   generator g, last measurement, applied torque, and the generator inputs its rows",
        "   read (rp, dp; the entries no row reads stay zero). */",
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
        "/* The flags of one joint (0-based, spec order) at the last step: which joint saturated",
        "   or held. 0 for a joint index out of range. */",
        f"int {p}_joint_flags(const {p}_state *s, int joint);",
        "",
        f"#endif /* {P}_H */",
        "",
    ]


def _shared_observers(
    progs: Sequence[JointProgram],
    users_of: Sequence[Sequence[int]],
    loops_of: Sequence[bool],
    t: Target,
    p: str,
) -> tuple[list[str | None], list[str]]:
    """Per kernel the shared observer function its step calls (None: its own stage), and
    those functions' C."""
    lines: list[str] = []
    # Loop-layout kernels (the ones too few joints share) with the same observer stage call
    # one function for it (OBSERVER_SHARED_MIN of them or more: a call costs less than a copy).
    keys = [
        observer_key(progs[u[0]]) if lp else None for u, lp in zip(users_of, loops_of, strict=True)
    ]
    shared_obs: dict[Any, str] = {}
    for key in dict.fromkeys(k for k in keys if k is not None):
        callers = [i for i, k in enumerate(keys) if k == key]
        if len(callers) < OBSERVER_SHARED_MIN:
            continue
        # Named <name>_obs<i>_step: PIL counts it with the step and the kernels.
        shared_obs[key] = f"{p}_obs{len(shared_obs)}_step"
        who = ", ".join(str(i) for i in callers)
        lines += [f"/* {shared_obs[key]}: the observer stage of kernels {who}. */"]
        prog0 = progs[users_of[callers[0]][0]]
        lines += [*observer_function(prog0, shared_obs[key], t, p, True), ""]
    return [shared_obs.get(k) for k in keys], lines


@dataclass(frozen=True)
class Kernels:
    """The joints' kernels as C and what each joint passes to its kernel."""

    kernel_of: list[int]  # per joint, its kernel's index
    tables: list[list[Any]]  # per joint, the coefficients its kernel reads, in reading order
    code: list[str]  # the shared observer functions and the kernels


def _kernels(progs: Sequence[JointProgram], t: Target, p: str) -> Kernels:
    """Joints of one shape share a kernel (first-use order); each kernel's layout is chosen by
    size (``uses_loops``), and a one-joint loop kernel's table is the one it prints."""
    n = len(progs)
    layouts = [layout(q) for q in progs]
    shapes = list(dict.fromkeys(lay.shape for lay in layouts))  # first-use order
    kernel_of = [shapes.index(lay.shape) for lay in layouts]
    tables = [list(lay.table) for lay in layouts]
    users_of = [[i for i in range(n) if kernel_of[i] == s_i] for s_i in range(len(shapes))]
    loops_of = [uses_loops(progs[u[0]], len(u)) for u in users_of]
    observer_of, kernels = _shared_observers(progs, users_of, loops_of, t, p)
    for s_i in range(len(shapes)):
        users = users_of[s_i]
        first = progs[users[0]]
        loops = loops_of[s_i]
        single = len(users) == 1
        k = kernel(
            first,
            f"{p}_k{s_i}",
            t,
            p,
            loops,
            literals=loops and single,
            observer=observer_of[s_i],
        )
        if loops and single:
            tables[users[0]] = k.table
        else:
            assert k.table == tables[users[0]], "kernel and table disagree on the reading order"
        names = ", ".join(progs[i].name for i in users)
        layout_name = "loops" if loops else "straight-line"
        kernels += [f"/* Kernel {s_i} ({first.mode}, {layout_name}): {names}. */"]
        kernels += [*k.reset, "", *k.step, ""]
    return Kernels(kernel_of, tables, kernels)


def _tables(
    progs: Sequence[JointProgram], tables: Sequence[Sequence[Any]], t: Target, p: str
) -> list[str]:
    """Each joint's coefficient table, ``static const``."""
    c = ["/* Per joint, the coefficients its kernel reads, in reading order. */"]
    for i, (q, table) in enumerate(zip(progs, tables, strict=True)):
        entries = ", ".join(t.lit(float(v)) for v in table) or t.lit(0.0)
        c.append(f"static const {p}_real {p}_c{i}[{max(len(table), 1)}] = {{ /* {q.name} */")
        c += [f"    {line}" for line in textwrap.wrap(entries, 92)]
        c.append("};")
    c.append("")
    return c


def _entry_points(p: str, kernel_of: Sequence[int]) -> list[str]:
    """``<name>_reset`` and ``<name>_step``, which call each joint's kernel in spec order, and
    ``<name>_joint_flags``."""
    P, n = p.upper(), len(kernel_of)
    c = [f"void {p}_reset({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS])"]
    c.append("{")
    c += [f"    {p}_k{kernel_of[i]}_reset({p}_c{i}, &s->j[{i}], y + {4 * i});" for i in range(n)]
    c.append("}")
    c.append("")
    c.append(f"int {p}_step({p}_state *s, const {p}_real y[4 * {P}_NUM_JOINTS],")
    c.append(f"    const {p}_real r[5 * {P}_NUM_JOINTS], {p}_real u[{P}_NUM_JOINTS])")
    c.append("{")
    c.append("    int flags = 0;")
    c += [
        f"    flags |= {p}_k{kernel_of[i]}_step({p}_c{i}, &s->j[{i}], y + {4 * i}, r + {5 * i}, "
        f"u + {i});"
        for i in range(n)
    ]
    c.append("    return flags;")
    c.append("}")
    c.append("")
    c.append(f"int {p}_joint_flags(const {p}_state *s, int joint)")
    c.append("{")
    c.append(f"    return (joint >= 0 && joint < {P}_NUM_JOINTS) ? (int)s->j[joint].flags : 0;")
    c.append("}")
    c.append("")
    return c


def render(
    name: str, joints: Sequence[DiscreteJoint], precision: str, design_sha: str, spec_sha: str
) -> tuple[str, str]:
    """``(<name>.h, <name>.c)`` as text."""
    t = Target(precision)
    p = name
    stamp = file_stamp(design_sha, spec_sha, precision)
    h = _header(joints, t, p, stamp)
    progs = [joint_program(j, precision) for j in joints]
    ks = _kernels(progs, t, p)
    c = [stamp, f'#include "{p}.h"', ""]
    c += _tables(progs, ks.tables, t, p)
    c += ks.code
    c += _entry_points(p, ks.kernel_of)
    return "\n".join(h), "\n".join(c)
