"""What every check of ``seadesign verify`` is and shares: the result (``Check``), the session
that computes the designs, plants and Python closed loops once per run, and the helpers that
time a check and compare arrays."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from seadesign.spec.spec import Spec


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    value: float | None  # measured
    limit: float | None  # what it is held to
    detail: str
    seconds: float = 0.0


class Session:
    """What several checks of one verify run share, each computed once: the designs per set of
    joint modes, the plant of each scenario, the Python closed loop of each scenario and the
    compiled controller's closed-loop metrics (for the requirements)."""

    def __init__(self, spec: Spec, plant: str = "casadi") -> None:
        from seadesign.sim.runs import Designs

        self.spec = spec
        self.plant = plant  # the engine of the closed loops (``simulate.PLANTS``)
        self.designs = Designs(spec)
        self._setup: dict[str, tuple[Any, Any]] = {}
        self._python: dict[str, Any] = {}
        self._sampled: dict[int, Any] = {}
        self.c_metrics: dict[str, dict[str, Any]] = {}

    def setup(self, sc: Any, model: bool = False) -> tuple[Any, Any]:
        """(design, plant) of a scenario: the session's engine, or (``model``) the CasADi
        plant whatever the engine (for the checks that linearise it)."""
        from seadesign.sim.actual_plant import build_plant

        key = sc.name if not model or self.plant == "casadi" else f"{sc.name}/casadi"
        if key not in self._setup:
            d = self.designs.for_scenario(sc)
            engine = "casadi" if model else self.plant
            self._setup[key] = (d, build_plant(d.spec, sc, engine))
        return self._setup[key]

    def sampled(self, i: int, joint: Any) -> Any:
        """The sampled-loop certificate of joint ``i`` from its exported matrices (once)."""
        from seadesign.design.sampled_certificate import certify

        if i not in self._sampled:
            j = self.spec.joints[i]
            self._sampled[i] = certify(joint, j.nominal, j.implementation)
        return self._sampled[i]

    def python_run(self, sc: Any) -> Any:
        """The Python reference controller's closed loop of a scenario (its primary
        controller: ``spec.modes.primary_controller``)."""
        from seadesign.sim.registry import make_controller
        from seadesign.sim.simulate import simulate
        from seadesign.spec.modes import primary_controller

        if sc.name not in self._python:
            d, plant = self.setup(sc)
            ctrl = make_controller(primary_controller(self.spec, sc), d, sc)
            self._python[sc.name] = simulate(d.spec, sc, ctrl, plant)
        return self._python[sc.name]


def relative_error(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    return float(np.max(np.abs(a - b)) / scale)


def timed(name: str, fn: Any) -> Check:
    t0 = time.perf_counter()
    try:
        c: Check = fn()
    except Exception as err:
        c = Check(name, False, None, None, f"{type(err).__name__}: {err}")
    return Check(c.name, c.passed, c.value, c.limit, c.detail, time.perf_counter() - t0)
