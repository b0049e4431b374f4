"""Build the exported controller for an emulated Cortex-M4F and run it under QEMU.

Cross-compiled with ``-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os
-ffp-contract=off`` (without the last flag GCC fuses multiply-adds on the M4 and the results
stop matching an x86 float32 build; the VFPv4 ``vmla`` GCC still emits rounds the product
before the add, the bits of a multiply and an add), linked with newlib's semihosting (rdimon)
and a minimal start-up, and run on QEMU's ``mps2-an386`` board. ``-Os``, the usual firmware
build, is smaller and executes fewer instructions than ``-O2`` for every bundled spec (PIL,
per joint: bench_sea 852 B / 256 instructions against 968 B / 303; planar3 681 / 232 against
767 / 284): the kernels are loops over tables, which ``-O2`` unrolls and peels. The harness
reads the measurement and reference sequence from a host file through semihosting, steps the
controller, and writes the torques and flags back; the caller compares them with the host
float32 build bit for bit.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

CROSS_FLAGS = (
    "-mcpu=cortex-m4",
    "-mthumb",
    "-mfpu=fpv4-sp-d16",
    "-mfloat-abi=hard",
    "-Os",
    "-std=c99",
    "-ffp-contract=off",
)
QEMU = (
    "qemu-system-arm",
    "-M",
    "mps2-an386",
    "-cpu",
    "cortex-m4",
    "-nographic",
    "-monitor",
    "none",
    "-serial",
    "none",
    "-semihosting-config",
    "enable=on,target=native",
)

HARNESS = r"""
#include <stdio.h>
#include "@N@.h"
#define NJ @P@_NUM_JOINTS
@N@_state pil_state; /* the controller state, where firmware keeps it: its size is measured */
int main(void) {
    @N@_state *s = &pil_state;
    @N@_real y[4 * NJ], r[5 * NJ], u[NJ];
    int steps = 0, k, flags;
    FILE *in = fopen("in.bin", "rb");
    FILE *out = fopen("out.bin", "wb");
    if (!in || !out) { return 3; }
    if (fread(&steps, sizeof steps, 1, in) != 1) { return 4; }
    for (k = 0; k < steps; ++k) {
        if (fread(y, sizeof y, 1, in) != 1 || fread(r, sizeof r, 1, in) != 1) { return 5; }
        if (k == 0) { @N@_reset(s, y); }
        flags = @N@_step(s, y, r, u);
        fwrite(u, sizeof u, 1, out);
        fwrite(&flags, sizeof flags, 1, out);
    }
    fclose(out);
    fclose(in);
    return 0;
}
"""


@dataclass(frozen=True)
class PilResult:
    u: NDArray[np.float32]
    flags: NDArray[np.int32]
    text_bytes: int  # flash used by the controller object (.text + .rodata + .data)
    ram_bytes: int  # static data of the controller object (.data + .bss)
    state_bytes: int  # sizeof(<name>_state), the RAM the caller provides (nm -S on the ELF)
    stack_bytes: int  # deepest call chain of <name>_step / <name>_reset (-fstack-usage)
    instructions_per_step: float | None = None  # exact, counted by a QEMU plugin


def available() -> bool:
    return all(
        shutil.which(t) for t in ("arm-none-eabi-gcc", "arm-none-eabi-size", "qemu-system-arm")
    )


def _support(name: str) -> Path:
    with resources.as_file(resources.files("seadesign.embedded.pil") / name) as p:
        return Path(p)


def _build(name: str, header: str, source: str, workdir: Path) -> Path:
    """Write the controller and the harness to ``workdir``, cross-compile the controller's
    object (``-fstack-usage``: its frames) and link it with the harness; the ELF."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / f"{name}.h").write_text(header)
    (workdir / f"{name}.c").write_text(source)
    (workdir / "main.c").write_text(HARNESS.replace("@N@", name).replace("@P@", name.upper()))
    elf = workdir / "pil.elf"
    subprocess.run(
        [
            "arm-none-eabi-gcc",
            *CROSS_FLAGS,
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-fstack-usage",
            "-c",
            str(workdir / f"{name}.c"),
            "-o",
            str(workdir / f"{name}.o"),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    subprocess.run(
        [
            "arm-none-eabi-gcc",
            *CROSS_FLAGS,
            "--specs=nano.specs",
            "--specs=rdimon.specs",
            "-nostartfiles",
            "-T",
            str(_support("mps2_an386.ld")),
            str(_support("startup.c")),
            "-I",
            str(workdir),
            str(workdir / "main.c"),
            str(workdir / f"{name}.o"),
            "-lm",
            "-o",
            str(elf),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return elf


def _write_inputs(path: Path, Y: np.ndarray, R: np.ndarray) -> None:
    """The harness's input file: the number of steps, then per step y and r in float32."""
    with path.open("wb") as fh:
        fh.write(np.int32(Y.shape[0]).tobytes())
        for k in range(Y.shape[0]):
            fh.write(Y[k].astype(np.float32).tobytes())
            fh.write(R[k].astype(np.float32).tobytes())


def _read_outputs(path: Path, steps: int, n: int) -> tuple[NDArray[np.float32], NDArray[np.int32]]:
    """The harness's output file: per step the ``n`` torques and the flags."""
    raw = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    rec = raw.reshape(steps, 4 * n + 4)
    u = rec[:, : 4 * n].copy().view(np.float32)
    flags = rec[:, 4 * n :].copy().view(np.int32)[:, 0]
    return u, flags


def _memory(obj: Path) -> tuple[int, int]:
    """``(flash, ram)`` of the controller object: .text + .rodata + .data and .data + .bss
    (``arm-none-eabi-size -A``)."""
    size = subprocess.run(
        ["arm-none-eabi-size", "-A", str(obj)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    sections = {}
    for line in size.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    text = sum(v for k, v in sections.items() if k.startswith((".text", ".rodata", ".data")))
    ram = sum(v for k, v in sections.items() if k.startswith((".data", ".bss")))
    return text, ram


def _instructions_per_step(output: str) -> float | None:
    """Instructions per call of the step, from the counting plugin's ``insns=... calls=...``
    line in QEMU's output (None without one, or without a call)."""
    per_step = None
    for line in output.splitlines():
        if line.startswith("insns="):
            fields = dict(f.split("=") for f in line.split())
            if int(fields["calls"]) > 0:
                per_step = int(fields["insns"]) / int(fields["calls"])
    return per_step


def run_pil(
    name: str,
    header: str,
    source: str,
    Y: np.ndarray,
    R: np.ndarray,
    workdir: Path,
    timeout: float = 600.0,
) -> PilResult:
    """Cross-compile ``source`` (float32 code of spec ``name``) and run the sequence on QEMU."""
    elf = _build(name, header, source, workdir)
    n = Y.shape[1] // 4
    _write_inputs(workdir / "in.bin", Y, R)
    plugin = _build_counter(workdir)
    symbols = _symbols(elf)
    extra = _counter_options(name, plugin, symbols, elf) if plugin is not None else []
    res = subprocess.run(
        [*QEMU, *extra, "-kernel", str(elf)],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    if res.returncode != 0:
        raise RuntimeError(f"QEMU run failed ({res.returncode}): {res.stderr[-500:]}")
    u, flags = _read_outputs(workdir / "out.bin", Y.shape[0], n)
    text, ram = _memory(workdir / f"{name}.o")
    stack = _stack_depth(name, workdir / f"{name}.su")
    if "pil_state" not in symbols:
        raise RuntimeError(f"pil_state not found in {elf.name}")
    state = symbols["pil_state"][1]
    per_step = _instructions_per_step(res.stdout + res.stderr)
    return PilResult(
        u=u,
        flags=flags,
        text_bytes=text,
        ram_bytes=ram,
        stack_bytes=stack,
        state_bytes=state,
        instructions_per_step=per_step,
    )


#: Address ranges the counting plugin accepts (``MAX_RANGES`` in count_plugin.c).
MAX_COUNTED_RANGES = 32

#: A direct call or tail call to a function's start in ``objdump -d`` output: ``bl <addr>
#: <name>`` or ``b.w <addr> <name>`` (a branch to ``<name+0x..>`` stays inside a function).
_CALL = re.compile(r"^\s*([0-9a-f]+):.*\s(bl|blx|b|b\.w|b\.n)\s+[0-9a-f]+ <([\w.]+)>$")
_FUNCTION = re.compile(r"^[0-9a-f]+ <([\w.]+)>:$")


class _CallGraph(NamedTuple):
    calls: dict[str, set[str]]  # function -> the functions it calls or tail-calls
    returns: dict[str, list[int]]  # function -> the return addresses of its calls (bl)


def _call_graph(elf: Path) -> _CallGraph:
    """The static call graph of ``objdump -d`` (the generated code and the harness call no
    function through a pointer)."""
    dis = subprocess.run(
        ["arm-none-eabi-objdump", "-d", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    calls: dict[str, set[str]] = {}
    returns: dict[str, list[int]] = {}
    current = None
    for line in dis.splitlines():
        m = _FUNCTION.match(line)
        if m:
            current = m.group(1)
            calls.setdefault(current, set())
            continue
        c = _CALL.match(line)
        if c and current is not None and c.group(3) != current:
            calls[current].add(c.group(3))
            if c.group(2) == "bl":  # a 32-bit instruction: it returns 4 bytes on
                returns.setdefault(c.group(3), []).append(int(c.group(1), 16) + 4)
    return _CallGraph(calls, returns)


def _reachable(graph: _CallGraph, entry: str, avoid: str = "") -> set[str]:
    """The functions ``entry`` reaches through calls, not through ``avoid``."""
    seen, todo = {entry}, [entry]
    while todo:
        for callee in graph.calls.get(todo.pop(), set()) - seen - {avoid}:
            seen.add(callee)
            todo.append(callee)
    return seen


def _counter_options(
    name: str, plugin: Path, symbols: dict[str, tuple[int, int, str]], elf: Path
) -> list[str]:
    """QEMU's options loading the counting ``plugin`` over the functions a step runs (none if
    the ELF has no ``<name>_step``): ``<name>_step`` and every function it reaches (its
    kernels, the arm-level law's straight-line code, sine and cosine, and the C library
    functions they call: ``sqrtf``, ``fminf``/``fmaxf`` with their ``__fpclassifyf``). Those
    the harness reaches too (``memcpy`` under ``fread``) count only inside the step (between
    its entry and the return addresses of its calls)."""
    step = f"{name}_step"
    if step not in symbols:
        return []
    graph = _call_graph(elf)
    counted = _reachable(graph, step)
    harness = _reachable(graph, "Reset_Handler", avoid=step)
    args = []
    for sym, (addr, length, kind) in symbols.items():
        if kind in "tTW" and sym in counted:
            lo = addr & ~1  # Thumb: clear the interworking bit
            args.append(f"{'shared' if sym in harness else 'range'}={lo:#x}:{lo + length:#x}")
            if sym == step:
                args.append(f"entry={lo:#x}")
    args += [f"exit={a:#x}" for a in graph.returns.get(step, [])]
    ranges = sum(a.startswith(("range=", "shared=")) for a in args)
    if ranges > MAX_COUNTED_RANGES:
        raise RuntimeError(
            f"{ranges} functions to count, the plugin takes {MAX_COUNTED_RANGES} (MAX_RANGES)"
        )
    return ["-plugin", ",".join([str(plugin), *args]), "-d", "plugin"]


def _symbols(elf: Path) -> dict[str, tuple[int, int, str]]:
    """``name -> (address, size, nm type letter)`` of the ELF's sized symbols (``nm -S``)."""
    nm = subprocess.run(
        ["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    out = {}
    for line in nm.splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = (int(parts[0], 16), int(parts[1], 16), parts[2])
    return out


def _stack_depth(name: str, su: Path) -> int:
    """Stack of the deepest call chain: an entry point's frame plus the largest frame of the
    kernels it calls (``<name>_step`` -> ``<name>_k<i>_step``, the same for reset) plus, for
    the step, the largest shared observer stage a kernel calls (``<name>_obs<i>_step``, which
    calls nothing). Frames from GCC's ``-fstack-usage`` file (static sizes: the generated code
    has no variable-length arrays)."""
    if not su.exists():
        return 0
    frames: dict[str, int] = {}
    for line in su.read_text().splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[-2].isdigit():
            frames[parts[0].rsplit(":", 1)[-1]] = int(parts[-2])
    depth = 0
    for entry in ("step", "reset"):
        kernel = re.compile(rf"{re.escape(name)}_k\d+_{entry}(\.\w+)*")
        callee = max([v for f, v in frames.items() if kernel.fullmatch(f)], default=0)
        shared = re.compile(
            rf"{re.escape(name)}(_obs\d+_{entry}|_{'law' if entry == 'step' else 'initial'})"
            r"(\.\w+)*"
        )
        callee += max([v for f, v in frames.items() if shared.fullmatch(f)], default=0)
        # The straight-line law calls its sine, cosine or both (sincos), which call their
        # reduction and polynomial (codegen.straightline.TRIG32): the deepest chain below it.
        trig = [
            rf"{re.escape(name)}_(sin|cos|sincos)(\.\w+)*",
            rf"{re.escape(name)}_(poly|reduce)(\.\w+)*",
        ]
        for pattern in trig:
            callee += max([v for f, v in frames.items() if re.fullmatch(pattern, f)], default=0)
        depth = max(depth, frames.get(f"{name}_{entry}", 0) + callee)
    return depth


def _build_counter(workdir: Path) -> Path | None:
    """The instruction-counting plugin for the host's QEMU (None if it cannot be built)."""
    if shutil.which("gcc") is None:
        return None
    lib = workdir / "libcount.so"
    r = subprocess.run(
        ["gcc", "-shared", "-fPIC", "-O2", str(_support("count_plugin.c")), "-o", str(lib)],
        capture_output=True,
        text=True,
        check=False,
    )
    return lib if r.returncode == 0 else None
