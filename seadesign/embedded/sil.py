"""Software-in-the-loop: the exported C controller compiled for the host and run in the loop.

``CompiledController`` loads the generated ``<name>.c`` (built with the host C compiler into a
shared library) through ctypes and implements the same ``Controller`` protocol as the Python
reference, so ``simulate`` runs it against the plants unchanged (closed-loop SIL).
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from seadesign.design.controller import DiscreteJoint
from seadesign.embedded.codegen.emit import STRICT_CFLAGS, render
from seadesign.errors import SeadesignError

Array = NDArray[np.float64]

#: Flags the shared library is built with: the strict set of the exported code, plus -fPIC.
HOST_CFLAGS = (*STRICT_CFLAGS, "-shared", "-fPIC")
#: Bytes reserved for the C state struct (its size is 8 * (6+3+4+5+6+1) + 8 per joint).
STATE_BYTES_PER_JOINT = 256


@dataclass(frozen=True)
class NativeStep:
    """A compiled controller's step as a compiled loop calls it (``CompiledController.native``):
    function and state addresses, the real type and the argument buffers ``y``, ``r``, ``u``."""

    step: int
    flags: int
    state: int
    flags_state: int
    float32: bool
    y: NDArray[Any]
    r: NDArray[Any]
    u: NDArray[Any]


class CompileError(SeadesignError, RuntimeError):
    """The generated code did not compile (exit code 1: a verification failure)."""


def compile_library(directory: Path, files: dict[str, str], sources: list[str], lib: str) -> Path:
    """Write ``files`` (name -> text) to ``directory`` and build the ``sources`` among them
    into the shared library ``lib`` with the strict flags."""
    if shutil.which("gcc") is None:
        raise CompileError("no C compiler (gcc) on this machine")
    for fname, text in files.items():
        (directory / fname).write_text(text)
    out = directory / lib
    res = subprocess.run(
        ["gcc", *HOST_CFLAGS, *(str(directory / f) for f in sources), "-o", str(out), "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    if res.returncode != 0:
        raise CompileError(f"generated code failed to compile:\n{res.stderr}")
    return out


def build_controller_library(
    name: str,
    joints: list[DiscreteJoint],
    precision: str,
    directory: Path,
    source: str | None = None,
) -> Path:
    """Compile the generated code (or ``source``, a given text of ``<name>.c``)."""
    h, c = render(name, joints, precision, "sil", "sil")
    files = {f"{name}.h": h, f"{name}.c": c if source is None else source}
    return compile_library(directory, files, [f"{name}.c"], f"lib{name}_{precision}.so")


class CompiledController:
    """The generated C controller behind the ``Controller`` protocol."""

    def __init__(
        self, name: str, joints: list[DiscreteJoint], precision: str, source: str | None = None
    ) -> None:
        self.name = f"c_{precision}"
        self.sample_time = joints[0].sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-")
        lib = build_controller_library(name, joints, precision, Path(self._tmp.name), source)
        self._load(lib, name, name, precision, len(joints), STATE_BYTES_PER_JOINT * len(joints))

    def _load(
        self, lib: Path, api: str, flags_api: str, precision: str, n: int, state_bytes: int
    ) -> None:
        """The library's ``<api>_reset/_step`` and ``<flags_api>_joint_flags``, a state buffer
        of ``state_bytes`` and the argument buffers of ``n`` joints."""
        self.n_joints = n
        self._lib = ctypes.CDLL(str(lib))
        self._dt = np.float32 if precision == "float32" else np.float64
        self._ct = ctypes.c_float if precision == "float32" else ctypes.c_double
        self._reset = getattr(self._lib, f"{api}_reset")
        self._step = getattr(self._lib, f"{api}_step")
        self._joint_flags = getattr(self._lib, f"{flags_api}_joint_flags")
        self._state = ctypes.create_string_buffer(state_bytes)
        self._y = np.zeros(4 * n, dtype=self._dt)
        self._r = np.zeros(5 * n, dtype=self._dt)
        self._u = np.zeros(n, dtype=self._dt)
        p = ctypes.POINTER(self._ct)
        self._py, self._pr, self._pu = (a.ctypes.data_as(p) for a in (self._y, self._r, self._u))
        self.flags = np.zeros(n, dtype=np.int32)
        self.returned = 0  # what <name>_step returned (the OR of the joints' flags)

    def _flags_state(self) -> Any:
        """The state ``<flags_api>_joint_flags`` reads."""
        return self._state

    def native(self) -> NativeStep:
        """The step for a compiled caller (``sim.native_loop``): the addresses of
        ``<api>_step``, ``<flags_api>_joint_flags`` and the states they take, and the argument
        buffers (this controller's, so that they read as after ``step``)."""
        flags_state = ctypes.addressof(self._state) + self._flags_offset()
        return NativeStep(
            step=int(ctypes.cast(self._step, ctypes.c_void_p).value or 0),
            flags=int(ctypes.cast(self._joint_flags, ctypes.c_void_p).value or 0),
            state=ctypes.addressof(self._state),
            flags_state=flags_state,
            float32=self._dt is np.float32,
            y=self._y,
            r=self._r,
            u=self._u,
        )

    def _flags_offset(self) -> int:
        """Bytes from the state to what ``<flags_api>_joint_flags`` reads."""
        return 0

    def reset(self, y: Array) -> None:
        self._y[:] = y
        self._reset(self._state, self._py)

    def step(self, y: Array, r: Array) -> Array:
        self._y[:] = y
        self._r[:] = r
        self.returned = int(self._step(self._state, self._py, self._pr, self._pu))
        state = self._flags_state()
        for i in range(self.n_joints):  # per joint, as the Python controllers report them
            self.flags[i] = self._joint_flags(state, i)
        return np.array(self._u, dtype=np.float64)  # a copy: the buffer is reused

    def estimates(self) -> Any:
        return None


def _defined(header: str, macro: str) -> int:
    """The integer a generated header ``#define``s as ``macro``."""
    return int(header.split(f"#define {macro} ")[1].split(maxsplit=1)[0])


class CompiledArmController(CompiledController):
    """The exported arm-level law (``codegen.arm``: ``<name>_arm.c``) compiled for the host,
    behind the ``Controller`` protocol (closed-loop SIL of ``robot.control.mode: collocated``)."""

    def __init__(self, name: str, spec: Any, precision: str, source: str | None = None) -> None:
        from seadesign.embedded.codegen.arm import render_arm

        self.name = f"c_arm_{precision}"
        self.sample_time = spec.sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-arm-")
        arm = f"{name}_arm"
        h, c = render_arm(name, spec, precision, "sil", "sil")
        files = {f"{arm}.h": h, f"{arm}.c": c if source is None else source}
        lib = compile_library(Path(self._tmp.name), files, [f"{arm}.c"], f"lib{arm}_{precision}.so")
        n = len(spec.joints)
        ns = _defined(h, f"{arm.upper()}_NUM_STATES")
        #: Samples of preview: ``step``'s ``r`` is then the jet at t + preview (the C's state
        #: holds the delay line, ``design.arm.reference_delay``).
        self.preview = spec.preview
        ring = _defined(h, f"{arm.upper()}_SLOT_SIZE") * self.preview if self.preview else 0
        self._load(lib, arm, arm, precision, n, 8 * (ns + ring) + 4 * n + 64)
        self._preload = getattr(self._lib, f"{arm}_preload") if self.preview else None

    def preload(self, r: Array) -> None:
        """``<name>_arm_preload``: the next of the reference's first jets after a reset."""
        if self._preload is not None:
            self._r[:] = r
            self._preload(self._state, self._pr)


class CompiledArmForceController(CompiledController):
    """The contact-force law's C (``codegen.arm.render_arm_force``) around the per-joint C of
    ``joints`` (designed in force mode, ``<name>_force``), one host library, behind the
    ``Controller`` protocol; ``centre`` goes to its reset."""

    def __init__(
        self,
        name: str,
        spec: Any,
        joints: list[DiscreteJoint],
        centre: tuple[float, float],
        precision: str,
    ) -> None:
        from seadesign.embedded.codegen.arm import render_arm_force

        self.name = f"c_arm_force_{precision}"
        self.sample_time = joints[0].sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-force-")
        inner, wrapper = f"{name}_force", f"{name}_arm_force"  # as codegen exports them
        h, c = render(inner, joints, precision, "sil", "sil")
        hf, cf = render_arm_force(name, spec, precision, ("sil", "sil"), inner)
        files = {f"{inner}.h": h, f"{inner}.c": c, f"{wrapper}.h": hf, f"{wrapper}.c": cf}
        sources = [f"{inner}.c", f"{wrapper}.c"]
        lib = compile_library(Path(self._tmp.name), files, sources, f"lib{wrapper}_{precision}.so")
        n = len(joints)
        npar = _defined(hf, f"{wrapper.upper()}_NUM_PARAMETERS")
        self._load(lib, wrapper, inner, precision, n, 8 * npar + STATE_BYTES_PER_JOINT * n)
        # The wrapper's state starts with its parameters, then the inner law's state.
        self._inner_offset = npar * ctypes.sizeof(self._ct)
        self._centre = np.array(centre, dtype=self._dt)
        self._pc = self._centre.ctypes.data_as(ctypes.POINTER(self._ct))

    def _flags_state(self) -> Any:
        return ctypes.byref(self._state, self._inner_offset)

    def _flags_offset(self) -> int:
        return int(self._inner_offset)

    def reset(self, y: Array) -> None:
        self._y[:] = y
        self._reset(self._state, self._py, self._pc)
