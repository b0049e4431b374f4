"""What MuJoCo has no element for in the SEA arm, as passive forces evaluated inside its step:
the Stribeck excess of the joint friction and the Dahl hysteresis of the gearbox.

Per joint i, at every evaluation of the passive forces (RK4: each of a step's 4 stages, at the
stage's state):

    qfrc_passive[rotor i] -= tau_h(qJ - qJ0) + e_m(qJ'),     qfrc_passive[link i] -= e_l(qm'),
    e(v) = (Fs - Fc) exp(-(v / vs)^2) tanh(v / v_eps),
    tau_h(dq) = s + (tau_h0 - s) exp(-(sigma / tau_max) |dq|),    s = tau_max sign(dq),

with ``(tau_h0, qJ0)`` the Dahl state and the rotor angle at the start of the MuJoCo step.
``tau_h(dq)`` is the exact solution of ``tau_h' = sigma (qJ' - |qJ'| tau_h / tau_max)`` (rate
independent) over a monotone rotor increment dq; after every step ``tau_h0 <- tau_h(qJ - qJ0)``
and ``qJ0 <- qJ``. The Coulomb level Fc is the hinges' ``frictionloss`` (a constraint), so only
the excess is a force here.

Two evaluators of the same IEEE operations in the same order (the same trajectories):

* **native** (``native_plugin``): ``mujoco_friction.c``, a MuJoCo engine plugin (passive-force
  capability; its state ``[tau_h0, qJ0, on]`` is part of ``mjData.plugin_state``), compiled
  once with the wheel's own headers and cached like the compiled CasADi step
  (``compiled.cached_library``, ``seadesign.cache``; ``SEADESIGN_COMPILE=0`` or no ``cc``
  disables it). A period is then one ``mj_step(m, d, nstep)`` without Python in it.
* **Python** (``PythonPassive``): the law as ``mujoco.set_mjcb_passive`` callback. The callback
  is process-global, and a Python callback breaks ``MjSpec.compile`` (MuJoCo calls it with data
  the bindings do not know); so it is installed only around one ``mj_step`` call, under a
  process-wide lock, and the previous callback is restored. On planar3 it costs ~4 us per
  evaluation, 4 evaluations per RK4 step, against ~0.1 us native.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from seadesign.plants.parameters import ArmParameters, Friction, Hysteresis

__all__ = ["PassiveLaw", "PythonPassive", "attach", "native_plugin"]

SOURCE = Path(__file__).with_name("mujoco_friction.c")

#: The plugin instance's name in the model.
INSTANCE = "sea_friction"


def _excess(f: Friction) -> tuple[float, float, float]:
    """``(Fs - Fc, 1 / vs, 1 / v_eps)`` of one side's excess; zeros without one."""
    if not (f.active and f.static != f.coulomb):
        return (0.0, 0.0, 0.0)
    return (f.static - f.coulomb, 1.0 / f.stribeck_velocity, 1.0 / f.smoothing_velocity)


def _dahl(h: Hysteresis) -> tuple[float, float]:
    """``(tau_max, sigma / tau_max)``; zeros without hysteresis."""
    return (h.max_torque, h.stiffness_sigma / h.max_torque) if h.active else (0.0, 0.0)


@dataclass(frozen=True)
class PassiveLaw:
    """The law's parameters per joint, with the MuJoCo hinges it acts on."""

    motor_joints: tuple[str, ...]  # rotor hinges (qJ)
    link_joints: tuple[str, ...]  # link hinges (qm)
    motor: tuple[tuple[float, float, float], ...]  # (Fs - Fc, 1/vs, 1/v_eps), motor side
    link: tuple[tuple[float, float, float], ...]  # the same, link side
    hysteresis: tuple[tuple[float, float], ...]  # (tau_max, sigma / tau_max)

    @staticmethod
    def of(
        params: ArmParameters, motor_joints: Sequence[str], link_joints: Sequence[str]
    ) -> PassiveLaw:
        return PassiveLaw(
            tuple(motor_joints),
            tuple(link_joints),
            tuple(_excess(f) for f in params.motor_friction),
            tuple(_excess(f) for f in params.link_friction),
            tuple(_dahl(h) for h in params.hysteresis),
        )

    @property
    def active(self) -> bool:
        """Whether any joint has an excess or hysteresis (else MuJoCo's own step suffices)."""
        return any(f[0] != 0.0 for f in self.motor + self.link) or any(
            h[0] != 0.0 for h in self.hysteresis
        )

    def config(self) -> dict[str, str]:
        """The plugin's configuration (``repr`` round-trips every float through ``strtod``)."""

        def numbers(rows: Sequence[Sequence[float]]) -> str:
            return " ".join(repr(float(v)) for row in rows for v in row)

        return {
            "motor_joints": " ".join(self.motor_joints),
            "link_joints": " ".join(self.link_joints),
            "motor_friction": numbers(self.motor),
            "link_friction": numbers(self.link),
            "hysteresis": numbers(self.hysteresis),
        }


def dahl(h: float, h_max: float, rate: float, dq: float) -> float:
    """``tau_h`` after a rotor increment ``dq`` from ``h`` (the C plugin's ``dahl``)."""
    if dq > 0.0:
        return h_max + (h - h_max) * math.exp(-rate * dq)
    if dq < 0.0:
        return -h_max + (h + h_max) * math.exp(rate * dq)
    return h


def excess(f: tuple[float, float, float], v: float) -> float:
    """The Stribeck excess at velocity ``v`` (the C plugin's ``excess``)."""
    w = v * f[1]
    return f[0] * math.exp(-w * w) * math.tanh(v * f[2])


# ----------------------------------------------------------------------------------------------
# Native plugin


_LOAD_LOCK = threading.Lock()
_loaded: dict[str, str | None] = {}  # library key -> registered plugin name (None: unavailable)


def _mujoco_paths(mujoco: Any) -> tuple[Path, Path] | None:
    """The wheel's include directory and shared library, if both are there."""
    root = Path(mujoco.__file__).parent
    include = root / "include"
    libs = sorted(root.glob("libmujoco.so*")) + sorted(root.glob("libmujoco*.dylib"))
    if not (include / "mujoco" / "mujoco.h").exists() or not libs:
        return None
    return include, libs[0]


def native_plugin() -> str | None:
    """The registered name of the compiled ``mujoco_friction.c`` plugin, built (cached) and
    loaded once per process, or None if that is not possible (no compiler, compilation
    disabled, no headers in the MuJoCo wheel, or the library does not register)."""
    import mujoco

    from seadesign.cache import cache_dir
    from seadesign.plants.compiled import CFLAGS, cached_library, enabled

    if not enabled():
        return None
    paths = _mujoco_paths(mujoco)
    if paths is None:
        return None
    include, libmujoco = paths
    source = SOURCE.read_bytes()
    command = [*CFLAGS, f"-I{include}", str(libmujoco), mujoco.__version__]
    key = hashlib.sha256(source + " ".join(command).encode()).hexdigest()[:24]
    with _LOAD_LOCK:
        if key in _loaded:
            return _loaded[key]
        name = f"seadesign.sea_friction.{key[:16]}"  # a changed build never meets a stale one
        lib = cache_dir("mujoco") / f"sea_friction_{key}.so"
        flags = [*CFLAGS, f"-I{include}", f'-DSEA_PLUGIN_NAME="{name}"']
        libs = [str(libmujoco), f"-Wl,-rpath,{libmujoco.parent}", "-lm"]
        ok = cached_library(lib, SOURCE.name, source, flags, libs)
        if ok:
            mujoco.mj_loadPluginLibrary(str(lib))
            ok = _registered(mujoco, name)
        _loaded[key] = name if ok else None
        return _loaded[key]


def _registered(mujoco: Any, name: str) -> bool:
    """Whether ``name`` is a registered plugin: a model with one instance of no joints
    compiles."""
    spec = mujoco.MjSpec()
    attach(spec, name, PassiveLaw((), (), (), (), ()))
    try:
        spec.compile()
    except ValueError:
        return False
    return True


def attach(spec: Any, name: str, law: PassiveLaw) -> None:
    """Add an instance of the plugin ``name`` evaluating ``law`` to ``spec``."""
    spec.activate_plugin(name)
    instance = spec.add_plugin(name=INSTANCE, plugin_name=name, active=True)
    instance.config = law.config()


# ----------------------------------------------------------------------------------------------
# Python evaluator


_CALLBACK_LOCK = threading.Lock()


class PythonPassive:
    """``law`` on the data ``d`` of model ``m`` through a passive-force callback, for when the
    plugin cannot be built: the same operations as ``mujoco_friction.c``, with its state
    ``tau_h0``, ``qJ0`` held here."""

    def __init__(self, law: PassiveLaw, m: Any, d: Any) -> None:
        import mujoco

        def hinge(name: str) -> int:
            return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name))

        self._mujoco = mujoco
        self._data = d
        self._qpos, self._qvel, self._passive = d.qpos, d.qvel, d.qfrc_passive
        motor = [hinge(j) for j in law.motor_joints]
        link = [hinge(j) for j in law.link_joints]
        # Per joint: (qpos of the rotor, dof of the rotor, dof of the link, the law's numbers).
        self._joints = tuple(
            (int(m.jnt_qposadr[jm]), int(m.jnt_dofadr[jm]), int(m.jnt_dofadr[jl]), fm, fl, h)
            for jm, jl, fm, fl, h in zip(
                motor, link, law.motor, law.link, law.hysteresis, strict=True
            )
        )
        n = len(self._joints)
        self.tau_h = [0.0] * n  # tau_h0
        self._q0 = [0.0] * n  # qJ0
        self._calls = 0
        # Evaluations of the passive forces per MuJoCo step (RK4: its stages; others: one).
        self._stages = 4 if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1

    def set(self, tau_h: ArrayLike) -> None:
        """Start from the Dahl state ``tau_h`` at the data's present rotor angles."""
        q = self._qpos.tolist()
        self.tau_h = [float(v) for v in np.asarray(tau_h, dtype=np.float64).reshape(-1)]
        self._q0 = [q[j[0]] for j in self._joints]

    def step(self, m: Any, nstep: int) -> None:
        """``nstep`` MuJoCo steps of the data with the law (one ``mj_step`` call)."""
        mujoco = self._mujoco
        resets = self._resets()
        with _CALLBACK_LOCK:
            previous = mujoco.get_mjcb_passive()
            self._calls = 0
            mujoco.set_mjcb_passive(self._evaluate)
            try:
                mujoco.mj_step(m, self._data, nstep)
            finally:
                mujoco.set_mjcb_passive(previous)
        # The count of evaluations tells the steps apart; an automatic reset (a non-finite
        # state) adds one, any other difference is an engine this evaluator does not know.
        if self._calls != nstep * self._stages and self._resets() == resets:
            raise RuntimeError(
                f"MuJoCo evaluated the passive forces {self._calls} times in {nstep} steps, "
                f"expected {self._stages} per step"
            )
        self._advance(self._qpos.tolist())

    def _resets(self) -> int:
        """How often MuJoCo has reset the data for a non-finite position, velocity or
        acceleration (its warning counters)."""
        w, bits = self._data.warning, self._mujoco.mjtWarning
        return sum(
            int(w[b].number)
            for b in (bits.mjWARN_BADQPOS, bits.mjWARN_BADQVEL, bits.mjWARN_BADQACC)
        )

    def _advance(self, q: list[float]) -> None:
        th, q0 = self.tau_h, self._q0
        for i, (iq, _, _, _, _, h) in enumerate(self._joints):
            if h[0] != 0.0:
                th[i] = dahl(th[i], h[0], h[1], q[iq] - q0[i])
            q0[i] = q[iq]

    def _evaluate(self, m: Any, d: Any) -> None:
        if d is not self._data:
            return
        q = self._qpos.tolist()
        if self._calls % self._stages == 0 and self._calls > 0:
            self._advance(q)  # a new step: the previous one ended at this state
        self._calls += 1
        v = self._qvel.tolist()
        passive = self._passive
        th, q0 = self.tau_h, self._q0
        for i, (iq, dm, dl, fm, fl, h) in enumerate(self._joints):
            tau = 0.0
            if h[0] != 0.0:
                tau = dahl(th[i], h[0], h[1], q[iq] - q0[i])
            if fm[0] != 0.0:
                tau += excess(fm, v[dm])
            passive[dm] -= tau
            if fl[0] != 0.0:
                passive[dl] -= excess(fl, v[dl])
