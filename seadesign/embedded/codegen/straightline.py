"""A CasADi SX Function printed as one static C99 function of straight-line code.

CasADi's own code generator emits a library interface (sparsity queries, work-size functions,
``casadi_``-prefixed helpers, unused parameters) that does not compile under the exported C's
``-std=c99 -Wall -Wextra -Werror -pedantic`` and exports symbols outside the controller's
prefix. The algorithm of an SX Function is a list of instructions over a work vector
(``Function.instruction_id/input/output/constant``); each becomes one C statement here, with
the operation CasADi's virtual machine performs (``casadi/core/calculus.hpp``: ``sq(x) = x*x``,
``twice(x) = x+x``, ``if_else_zero(c, x) = c ? x : 0``, comparisons give 1 or 0). In double
precision, compiled without contraction (``-ffp-contract=off``), the C therefore computes the
same IEEE operations as the Function evaluated in Python: bit for bit (libm's ``sin``/``cos``
on the same host). In single precision every literal is a float and the math functions are
the ``f`` variants.
"""

from __future__ import annotations

import math
import re
from typing import Any

import casadi as ca

from seadesign.embedded.codegen.target import Target

#: CasADi operation -> C expression over the instruction's operands ``a`` and ``b`` (``{f}`` is
#: the precision's suffix of the math functions: "" or "f").
_BINARY = {
    ca.OP_ADD: "{a} + {b}",
    ca.OP_SUB: "{a} - {b}",
    ca.OP_MUL: "{a} * {b}",
    ca.OP_DIV: "{a} / {b}",
    ca.OP_FMIN: "fmin{f}({a}, {b})",
    ca.OP_FMAX: "fmax{f}({a}, {b})",
    ca.OP_LT: "({a} < {b}) ? {one} : {zero}",
    ca.OP_LE: "({a} <= {b}) ? {one} : {zero}",
    ca.OP_EQ: "({a} == {b}) ? {one} : {zero}",
    ca.OP_NE: "({a} != {b}) ? {one} : {zero}",
    ca.OP_AND: "({a} != {zero} && {b} != {zero}) ? {one} : {zero}",
    ca.OP_OR: "({a} != {zero} || {b} != {zero}) ? {one} : {zero}",
    ca.OP_IF_ELSE_ZERO: "({a} != {zero}) ? {b} : {zero}",
    ca.OP_ATAN2: "atan2{f}({a}, {b})",
}
_UNARY = {
    ca.OP_ASSIGN: "{a}",
    ca.OP_NEG: "-{a}",
    ca.OP_SQ: "{a} * {a}",
    ca.OP_TWICE: "{a} + {a}",
    ca.OP_INV: "{one} / {a}",
    ca.OP_SIN: "{sin}({a})",
    ca.OP_COS: "{cos}({a})",
    ca.OP_TAN: "tan{f}({a})",
    ca.OP_EXP: "exp{f}({a})",
    ca.OP_LOG: "log{f}({a})",
    ca.OP_SQRT: "sqrt{f}({a})",
    ca.OP_FABS: "fabs{f}({a})",
    ca.OP_TANH: "tanh{f}({a})",
    ca.OP_NOT: "({a} == {zero}) ? {one} : {zero}",
    ca.OP_SIGN: "({a} > {zero}) ? {one} : (({a} < {zero}) ? -{one} : {zero})",
    ca.OP_FLOOR: "floor{f}({a})",
}


def _trig_pairs(f: ca.Function) -> dict[int, tuple[int, int]]:
    """Instruction ``k`` -> ``(first, side)`` for each sine (side 0) and cosine (side 1) of one
    value (one work slot between two writes to it) whose partner is taken too, ``first`` the
    pair's earlier instruction."""
    version = [0] * f.sz_w()
    seen: dict[tuple[int, int], dict[int, int]] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op in (ca.OP_SIN, ca.OP_COS):
            slot = f.instruction_input(k)[0]
            seen.setdefault((slot, version[slot]), {})[int(op == ca.OP_COS)] = k
        if op != ca.OP_OUTPUT:
            version[f.instruction_output(k)[0]] += 1
    pairs: dict[int, tuple[int, int]] = {}
    for sides in seen.values():
        if len(sides) == 2:
            first = min(sides.values())
            for side, k in sides.items():
                pairs[k] = (first, side)
    return pairs


#: ``fmin``/``fmax`` against a nonzero constant ``c`` as a comparison: ``fmin(x, c)`` is ``x <
#: c ? x : c`` (C99 F.9.9.2: a NaN ``x`` gives ``c``, and so does the false comparison; a tie
#: ``x == c != 0`` has one bit pattern), the same bits as the C library's without its call and
#: classification (newlib's ``fminf`` calls ``__fpclassifyf`` twice: ~20 Cortex-M4F
#: instructions). Against a variable or a zero the library's is kept: which of ``+0`` and
#: ``-0`` a tie returns is the library's choice.
_SELECT = {ca.OP_FMIN: "<", ca.OP_FMAX: ">"}


def _last_reads(f: ca.Function, index: int) -> dict[int, int]:
    """Entry of input ``index`` -> the last instruction reading it."""
    last: dict[int, int] = {}
    for k in range(f.n_instructions()):
        if f.instruction_id(k) == ca.OP_INPUT:
            ins = f.instruction_input(k)
            if ins[0] == index:
                last[ins[1]] = k
    return last


class UnsupportedOperationError(ValueError):
    """The Function uses an operation this printer does not know (a bug to fix here, not an
    input error)."""


def print_function(
    f: ca.Function,
    name: str,
    t: Target,
    inputs: list[str],
    outputs: list[str],
    trig: tuple[str, str] | None = None,
    sincos: str | None = None,
    inplace: tuple[int, int] | None = None,
) -> list[str]:
    """``static void name(const real *<inputs>..., real *<outputs>...)``: the instructions of
    ``f`` (an SX Function) over a local work array. ``inputs``/``outputs``: the C parameter
    names of ``f``'s inputs and outputs, in order; ``trig``: the sine and cosine functions to
    call (default libm's, ``sin``/``cos`` or ``sinf``/``cosf``); ``sincos``: a function
    ``void sincos(real x, real *s, real *c)`` computing both to the bits of ``trig``'s, which
    then serves each angle whose sine and cosine are both taken (``_trig_pairs``);
    ``inplace``: ``(input, output)`` indices the caller passes one array for (the state updated
    in place, no copy): an output entry the Function writes before its last read of the same
    input entry is kept in a local until the end (``_last_reads``), and the output's structural
    zeros are written last."""
    if not f.is_a("SXFunction"):
        raise UnsupportedOperationError(f"{f.name()}: only SX Functions print as C here")
    real = t.ctype
    sfx = "f" if t.precision == "float32" else ""
    one, zero = t.lit(1.0), t.lit(0.0)
    params = [f"const {real} *{a}" for a in inputs] + [f"{real} *{r}" for r in outputs]
    lines = [f"static void {name}({', '.join(params)})", "{", f"    {real} w[{max(f.sz_w(), 1)}];"]
    rows = []  # output nonzero -> dense index; structural zeros are written as zeros first
    fills = []
    for i, out in enumerate(outputs):
        sp = f.sparsity_out(i)
        if not sp.is_column():
            raise UnsupportedOperationError(f"{f.name()}: output {i} is not a column vector")
        rows.append(sp.row())
        if sp.nnz() < sp.numel():
            if inplace is not None and inplace[1] == i:
                raise UnsupportedOperationError(f"{f.name()}: output {i} in place is not dense")
            fills.append(f"    {{ int i; for (i = 0; i < {sp.numel()}; ++i) {out}[i] = {zero}; }}")
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise UnsupportedOperationError(f"{f.name()}: input {i} is not dense")
    sin, cos = trig if trig is not None else (f"sin{sfx}", f"cos{sfx}")
    fmt: dict[str, Any] = {"f": sfx, "one": one, "zero": zero, "sin": sin, "cos": cos}
    printer = _Printer(f, t, inputs, outputs, rows, fmt, sincos, inplace)
    for k in range(f.n_instructions()):
        printer.statement(k)
    ops = range(f.n_instructions())
    read = {f.instruction_input(k)[0] for k in ops if f.instruction_id(k) == ca.OP_INPUT}
    # an input the Function does not read (the law's ``first`` without observers and lag)
    unused = [f"    (void){a}; /* not read */" for i, a in enumerate(inputs) if i not in read]
    return lines + unused + printer.hoisted + fills + printer.body + printer.deferred + ["}"]


class _Printer:
    """The statements of ``print_function``, one instruction at a time: ``hoisted`` (the sine
    and cosine of an input angle, called first, where no value is live across the call),
    ``body``, ``deferred`` (in-place outputs written last)."""

    def __init__(
        self,
        f: ca.Function,
        t: Target,
        inputs: list[str],
        outputs: list[str],
        rows: list[Any],
        fmt: dict[str, Any],
        sincos: str | None,
        inplace: tuple[int, int] | None,
    ) -> None:
        self.f, self.t, self.inputs, self.outputs, self.rows, self.fmt = (
            f,
            t,
            inputs,
            outputs,
            rows,
            fmt,
        )
        self.sincos, self.inplace = sincos, inplace
        self.pairs = _trig_pairs(f) if sincos is not None else {}
        self.late = _last_reads(f, inplace[0]) if inplace is not None else {}
        self.consts: dict[int, float] = {}  # work slot -> the constant it holds
        self.source: dict[int, str] = {}  # work slot -> the input entry it holds
        self.hoisted: list[str] = []
        self.body: list[str] = []
        self.deferred: list[str] = []

    def statement(self, k: int) -> None:
        """Instruction ``k`` as C."""
        f, op = self.f, self.f.instruction_id(k)
        ins, outs = f.instruction_input(k), f.instruction_output(k)
        held = {i: self.consts.get(i) for i in ins} if op in _SELECT else {}
        angle = self.source.get(ins[0]) if k in self.pairs else None
        if op != ca.OP_OUTPUT:
            self.consts.pop(outs[0], None)
            self.source.pop(outs[0], None)
        w, real = self.body.append, self.t.ctype
        if k in self.pairs:  # sin and cos of one angle: both at the first, kept in sc<first>[]
            first, side = self.pairs[k]
            if k == first:
                call = f"    {real} sc{first}[2]; {self.sincos}(@, &sc{first}[0], &sc{first}[1]);"
                if angle is not None:  # an input: before everything else
                    self.hoisted.append(call.replace("@", angle))
                else:
                    w(call.replace("@", f"w[{ins[0]}]"))
            w(f"    w[{outs[0]}] = sc{first}[{side}];")
        elif op == ca.OP_CONST:
            value = float(f.instruction_constant(k))
            if not math.isfinite(value):  # C99 has no literal for it; nothing here needs one
                raise UnsupportedOperationError(f"{f.name()}: non-finite constant {value}")
            w(f"    w[{outs[0]}] = {self.t.lit(value)};")
            self.consts[outs[0]] = value
        elif op in _SELECT and any(held.values()):  # against a nonzero constant
            x, c = (ins[0], ins[1]) if held[ins[1]] else (ins[1], ins[0])
            w(f"    w[{outs[0]}] = (w[{x}] {_SELECT[op]} w[{c}]) ? w[{x}] : w[{c}];")
        elif op == ca.OP_INPUT:
            self.source[outs[0]] = f"{self.inputs[ins[0]]}[{ins[1]}]"
            w(f"    w[{outs[0]}] = {self.source[outs[0]]};")
        elif op == ca.OP_OUTPUT:
            self._output(k, ins[0], outs)
        elif op in _BINARY:
            a, b = f"w[{ins[0]}]", f"w[{ins[1]}]"
            w(f"    w[{outs[0]}] = {_BINARY[op].format(a=a, b=b, **self.fmt)};")
        elif op in _UNARY:
            w(f"    w[{outs[0]}] = {_UNARY[op].format(a=f'w[{ins[0]}]', **self.fmt)};")
        else:
            raise UnsupportedOperationError(f"{f.name()}: CasADi operation {op} has no C form here")

    def _output(self, k: int, slot: int, outs: list[int]) -> None:
        """``output[row] = w[slot]``, kept in a local to the end when it is an in-place output
        whose input entry is read after instruction ``k``."""
        row = int(self.rows[outs[0]][outs[1]])
        target = f"{self.outputs[outs[0]]}[{row}]"
        if self.inplace is not None and self.inplace[1] == outs[0] and self.late.get(row, -1) > k:
            self.body.append(f"    {self.t.ctype} d{row} = w[{slot}]; /* {target}, read later */")
            self.deferred.append(f"    {target} = d{row};")
        else:
            self.body.append(f"    {target} = w[{slot}];")


#: Single-precision sine and cosine from basic IEEE operations only, so that every target
#: computes them to the same bits (libm's ``sinf``/``cosf`` differ between glibc and newlib in
#: the last bit: the arm law's float32 torques then differed by up to 1.5e-3 N m between the
#: host and the Cortex-M4F). The algorithm and coefficients of Cephes' ``sinf``/``cosf``
#: (S. L. Moshier, *Methods and Programs for Mathematical Functions*, 1989): reduction by
#: pi/4 in three parts (Cody-Waite), octant by truncation, minimax polynomials on [-pi/4,
#: pi/4]; ~1e-7 absolute for |x| < 8192 (the arm's angles are a few rad).
TRIG32 = """
static float @P@_poly(float x, int j)
{
    float z = x * x;
    if (j == 1 || j == 2) {
        return ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z
            + 4.166664568298827e-2f) * z * z - 0.5f * z + 1.0f;
    }
    return ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * x + x;
}

/* x reduced to [-pi/4, pi/4]; *j its octant (0-3) after folding; returns the sign flip. */
static float @P@_reduce(float x, int *j)
{
    float y = (float)(int)(x * 1.27323954473516f); /* 4 / pi */
    int k = (int)y;
    if (k & 1) { k += 1; y += 1.0f; }
    *j = k & 7;
    return ((x - y * 0.78515625f) - y * 2.4187564849853515625e-4f) - y * 3.77489497744594108e-8f;
}

static float @P@_sin(float x)
{
    float s = 1.0f, r;
    int j;
    if (x < 0.0f) { x = -x; s = -1.0f; }
    r = @P@_reduce(x, &j);
    if (j > 3) { s = -s; j -= 4; }
    return s * @P@_poly(r, j);
}

static float @P@_cos(float x)
{
    float s = 1.0f, r;
    int j;
    if (x < 0.0f) { x = -x; }
    r = @P@_reduce(x, &j);
    if (j > 3) { s = -s; j -= 4; }
    if (j > 1) { s = -s; }
    return s * @P@_poly(r, (j == 1 || j == 2) ? 0 : 1);
}

/* sin x and cos x with one reduction and both polynomials inline: the operations of @P@_sin
   and @P@_cos (z = r r, then each polynomial as @P@_poly evaluates it), the same bits, without
   the two calls and their octant tests. */
static void @P@_sincos(float x, float *sn, float *cs)
{
    float s = 1.0f, c = 1.0f, r, z, ps, pc;
    int j;
    if (x < 0.0f) { x = -x; s = -1.0f; }
    r = @P@_reduce(x, &j);
    if (j > 3) { s = -s; c = -c; j -= 4; }
    if (j > 1) { c = -c; }
    z = r * r;
    ps = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
    pc = ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z
        + 4.166664568298827e-2f) * z * z - 0.5f * z + 1.0f;
    if (j == 1 || j == 2) { *sn = s * pc; *cs = c * ps; } else { *sn = s * ps; *cs = c * pc; }
}
"""


def trig32_source(p: str, body: list[str]) -> list[str]:
    """The functions of ``TRIG32`` (prefix ``p``) that the printed ``body`` calls and those
    they call in turn (the reduction, the polynomial), in ``TRIG32``'s order: a static function
    left uncalled would not compile under ``-Werror`` (``-Wunused-function``)."""
    parts = TRIG32.replace("@P@", p).strip("\n").split("\n\n")
    names = [_name(q, p) for q in parts]

    def calls(text: str) -> set[int]:
        return {i for i, n in enumerate(names) if re.search(rf"\b{p}_{n}\(", text)}

    needed = calls("\n".join(body))
    todo = list(needed)
    while todo:
        q = parts[todo.pop()]
        inner = q[q.index("{") :]  # the function's body: what it calls, not its own name
        for i in calls(inner) - needed:
            needed.add(i)
            todo.append(i)
    return [line for i, q in enumerate(parts) if i in needed for line in (*q.split("\n"), "")]


def _name(part: str, p: str) -> str:
    """The name, after ``p_``, of the function a part of ``TRIG32`` defines."""
    m = re.search(rf"static \w+ {p}_(\w+)\(", part)
    assert m is not None
    return m.group(1)
