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


class CompileError(SeadesignError, RuntimeError):
    """The generated code did not compile (exit code 1: a verification failure)."""


def build_library(
    name: str,
    joints: list[DiscreteJoint],
    precision: str,
    directory: Path,
    source: str | None = None,
) -> Path:
    """Compile the generated code (or ``source``, a given text of ``<name>.c``)."""
    if shutil.which("gcc") is None:
        raise CompileError("no C compiler (gcc) on this machine")
    h, c = render(name, joints, precision, "sil", "sil")
    if source is not None:
        c = source
    (directory / f"{name}.h").write_text(h)
    (directory / f"{name}.c").write_text(c)
    lib = directory / f"lib{name}_{precision}.so"
    res = subprocess.run(
        ["gcc", *HOST_CFLAGS, str(directory / f"{name}.c"), "-o", str(lib)],
        capture_output=True,
        text=True,
        check=False,
    )
    if res.returncode != 0:
        raise CompileError(f"generated code failed to compile:\n{res.stderr}")
    return lib


class CompiledController:
    """The generated C controller behind the ``Controller`` protocol."""

    def __init__(
        self, name: str, joints: list[DiscreteJoint], precision: str, source: str | None = None
    ) -> None:
        self.name = f"c_{precision}"
        self.n_joints = len(joints)
        self.sample_time = joints[0].sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-")
        lib = build_library(name, joints, precision, Path(self._tmp.name), source)
        self._lib = ctypes.CDLL(str(lib))
        self._dt = np.float32 if precision == "float32" else np.float64
        self._ct = ctypes.c_float if precision == "float32" else ctypes.c_double
        self._reset = getattr(self._lib, f"{name}_reset")
        self._step = getattr(self._lib, f"{name}_step")
        self._joint_flags = getattr(self._lib, f"{name}_joint_flags")
        self._state = ctypes.create_string_buffer(STATE_BYTES_PER_JOINT * self.n_joints)
        self._y = np.zeros(4 * self.n_joints, dtype=self._dt)
        self._r = np.zeros(5 * self.n_joints, dtype=self._dt)
        self._u = np.zeros(self.n_joints, dtype=self._dt)
        p = ctypes.POINTER(self._ct)
        self._py, self._pr, self._pu = (a.ctypes.data_as(p) for a in (self._y, self._r, self._u))
        self.flags = np.zeros(self.n_joints, dtype=np.int32)
        self.returned = 0  # what <name>_step returned (the OR of the joints' flags)

    def reset(self, y: Array) -> None:
        self._y[:] = y
        self._reset(self._state, self._py)

    def step(self, y: Array, r: Array) -> Array:
        self._y[:] = y
        self._r[:] = r
        self.returned = int(self._step(self._state, self._py, self._pr, self._pu))
        for i in range(self.n_joints):  # per joint, as the Python controllers report them
            self.flags[i] = self._joint_flags(self._state, i)
        return np.array(self._u, dtype=np.float64)  # a copy: the buffer is reused

    def estimates(self) -> Any:
        return None


class CompiledArmController:
    """The exported arm-level law (``codegen.arm``: ``<name>_arm.c``) compiled for the host,
    behind the ``Controller`` protocol (closed-loop SIL of ``robot.control.mode: collocated``)."""

    def __init__(self, name: str, spec: Any, precision: str, source: str | None = None) -> None:
        from seadesign.embedded.codegen.arm import render_arm

        if shutil.which("gcc") is None:
            raise CompileError("no C compiler (gcc) on this machine")
        self.name = f"c_arm_{precision}"
        self.n_joints = n = len(spec.joints)
        self.sample_time = spec.sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-arm-")
        d = Path(self._tmp.name)
        h, c = render_arm(name, spec, precision, "sil", "sil")
        (d / f"{name}_arm.h").write_text(h)
        (d / f"{name}_arm.c").write_text(c if source is None else source)
        lib = d / f"lib{name}_arm_{precision}.so"
        res = subprocess.run(
            ["gcc", *HOST_CFLAGS, str(d / f"{name}_arm.c"), "-o", str(lib), "-lm"],
            capture_output=True,
            text=True,
            check=False,
        )
        if res.returncode != 0:
            raise CompileError(f"generated arm code failed to compile:\n{res.stderr}")
        self._lib = ctypes.CDLL(str(lib))
        self._dt = np.float32 if precision == "float32" else np.float64
        ct = ctypes.c_float if precision == "float32" else ctypes.c_double
        self._reset = getattr(self._lib, f"{name}_arm_reset")
        self._step = getattr(self._lib, f"{name}_arm_step")
        self._joint_flags = getattr(self._lib, f"{name}_arm_joint_flags")
        ns = int(h.split(f"#define {name.upper()}_ARM_NUM_STATES ")[1].split()[0])
        self._state = ctypes.create_string_buffer(8 * ns + 4 * n + 64)
        self._y = np.zeros(4 * n, dtype=self._dt)
        self._r = np.zeros(5 * n, dtype=self._dt)
        self._u = np.zeros(n, dtype=self._dt)
        p = ctypes.POINTER(ct)
        self._py, self._pr, self._pu = (a.ctypes.data_as(p) for a in (self._y, self._r, self._u))
        self.flags = np.zeros(n, dtype=np.int32)
        self.returned = 0

    def reset(self, y: Array) -> None:
        self._y[:] = y
        self._reset(self._state, self._py)

    def step(self, y: Array, r: Array) -> Array:
        self._y[:] = y
        self._r[:] = r
        self.returned = int(self._step(self._state, self._py, self._pr, self._pu))
        for i in range(self.n_joints):
            self.flags[i] = self._joint_flags(self._state, i)
        return np.array(self._u, dtype=np.float64)

    def estimates(self) -> Any:
        return None


class CompiledArmForceController(CompiledController):
    """The contact-force law's C (``codegen.arm.render_arm_force``) around the per-joint C of
    ``joints`` (designed in force mode), one host library, behind the ``Controller`` protocol."""

    def __init__(
        self,
        name: str,
        spec: Any,
        joints: list[DiscreteJoint],
        centre: tuple[float, float],
        precision: str,
    ) -> None:
        from seadesign.embedded.codegen.arm import render_arm_force

        if shutil.which("gcc") is None:
            raise CompileError("no C compiler (gcc) on this machine")
        self.name = f"c_arm_force_{precision}"
        self.n_joints = n = len(joints)
        self.sample_time = joints[0].sample_time
        self._tmp = tempfile.TemporaryDirectory(prefix="seadesign-sil-force-")
        d = Path(self._tmp.name)
        inner = f"{name}_force"  # the force-mode joints, as codegen exports them
        h, c = render(inner, joints, precision, "sil", "sil")
        hf, cf = render_arm_force(name, spec, precision, ("sil", "sil"), inner)
        for fname, text in ((f"{inner}.h", h), (f"{inner}.c", c), (f"{name}_arm_force.h", hf)):
            (d / fname).write_text(text)
        (d / f"{name}_arm_force.c").write_text(cf)
        lib = d / f"lib{name}_arm_force_{precision}.so"
        sources = [str(d / f"{inner}.c"), str(d / f"{name}_arm_force.c")]
        res = subprocess.run(
            ["gcc", *HOST_CFLAGS, *sources, "-o", str(lib), "-lm"],
            capture_output=True,
            text=True,
            check=False,
        )
        if res.returncode != 0:
            raise CompileError(f"generated force code failed to compile:\n{res.stderr}")
        self._lib = ctypes.CDLL(str(lib))
        self._dt = np.float32 if precision == "float32" else np.float64
        self._ct = ctypes.c_float if precision == "float32" else ctypes.c_double
        self._reset = getattr(self._lib, f"{name}_arm_force_reset")
        self._step = getattr(self._lib, f"{name}_arm_force_step")
        self._joint_flags = getattr(self._lib, f"{inner}_joint_flags")  # of the inner state,
        # which the force state starts with after its parameters: read through an offset
        npar = int(hf.split(f"#define {name.upper()}_ARM_FORCE_NUM_PARAMETERS ")[1].split()[0])
        self._state = ctypes.create_string_buffer(8 * npar + STATE_BYTES_PER_JOINT * n)
        self._inner_offset = npar * ctypes.sizeof(self._ct)
        self._y = np.zeros(4 * n, dtype=self._dt)
        self._r = np.zeros(5 * n, dtype=self._dt)
        self._u = np.zeros(n, dtype=self._dt)
        pt = ctypes.POINTER(self._ct)
        self._py, self._pr, self._pu = (a.ctypes.data_as(pt) for a in (self._y, self._r, self._u))
        self.flags = np.zeros(n, dtype=np.int32)
        self.returned = 0
        self._centre = np.array(centre, dtype=self._dt)
        self._pc = self._centre.ctypes.data_as(pt)

    def reset(self, y: Array) -> None:
        self._y[:] = y
        self._reset(self._state, self._py, self._pc)

    def step(self, y: Array, r: Array) -> Array:
        self._y[:] = y
        self._r[:] = r
        self.returned = int(self._step(self._state, self._py, self._pr, self._pu))
        inner = ctypes.byref(self._state, self._inner_offset)
        for i in range(self.n_joints):
            self.flags[i] = self._joint_flags(inner, i)
        return np.array(self._u, dtype=np.float64)
