"""Running a spec's scenarios: designs per mode, controllers, closed loops, metrics.

A scenario may control every joint in force or in position mode whatever the joint's default
(the paper runs position and force experiments on one robot), so designs are made per set of
modes and cached. The same designs feed the paper's law, the arm-level laws and the baselines
(``sim.registry``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, cast

from seadesign.design.pipeline import Design, design
from seadesign.results import SimulationResult
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.metrics import metrics
from seadesign.sim.registry import make_controller
from seadesign.sim.simulate import simulate
from seadesign.spec.modes import (
    ARM_LAWS,
    CONTROLLERS,
    PAPER_LAW,
    primary_controller,
    scenario_modes,
    spec_for_modes,
)
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Mode, Spec


def scenario_controllers(spec: Spec, sc: Scenario, baselines: bool) -> tuple[str, ...]:
    """The primary controller, then (``baselines``) the paper's law where it is not the primary
    and the PID and conventional-DOb baselines: all on the same plant."""
    first = primary_controller(spec, sc)
    if not baselines:
        return (first,)
    return (first, *(c for c in CONTROLLERS if c != first and c not in ARM_LAWS))


@dataclass(frozen=True)
class Run:
    scenario: Scenario
    result: SimulationResult
    metrics: dict[str, Any]
    coupling: Any = None  # sampled_scan.SampledScan of this controller on the arm (arm scenarios)


class _OnDemand:
    """A ``Design`` whose per-joint laws are designed when first asked for: the arm-level law
    of a scenario needs only the scenario's spec, and designing the paper's law in another
    mode for it (LMIs per joint) took 2 s of synth on planar3."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self._design: Design | None = None

    @property
    def design(self) -> Design:
        if self._design is None:
            self._design = design(self.spec)
        return self._design

    @property
    def joints(self) -> Any:
        return self.design.joints

    @property
    def timings(self) -> dict[str, float]:
        return self.design.timings


class Designs:
    """Designs of a spec per tuple of joint modes (each made once, when its joints are first
    needed)."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self._cache: dict[tuple[Mode, ...], Design] = {}

    def seed(self, d: Design) -> None:
        """Use ``d`` (already designed, for the spec's own modes) instead of designing again."""
        self._cache[tuple(j.mode for j in self.spec.joints)] = d

    def for_modes(self, modes: tuple[Mode, ...]) -> Design:
        if modes not in self._cache:
            self._cache[modes] = cast(Design, _OnDemand(spec_for_modes(self.spec, modes)))
        return self._cache[modes]

    def for_scenario(self, sc: Scenario) -> Design:
        return self.for_modes(scenario_modes(self.spec, sc))


def run_scenarios(
    spec: Spec,
    scenarios: Iterable[Scenario],
    controllers: Iterable[str] | None = None,
    progress: Callable[[str, float], None] | None = None,
    baselines: bool = False,
    plant: str = "casadi",
) -> list[Run]:
    """Simulate every scenario with every controller (the plant is built once per scenario);
    ``controllers`` None: each scenario's ``scenario_controllers``. The primary controller's
    run, and the paper's law's where it runs beside an arm-level law, carry the coupled check
    of the arm (``sampled_scan.sampled_scan``). ``plant``: the engine that integrates the arm
    (``plants.engines.PLANTS``); the coupled check linearises the CasADi model either way."""
    designs = Designs(spec)
    runs = []
    for sc in scenarios:
        d = designs.for_scenario(sc)
        built = build_plant(d.spec, sc, plant)
        primary = primary_controller(spec, sc)
        names = scenario_controllers(spec, sc, baselines) if controllers is None else controllers
        checks: dict[str, Any] = {}  # the coupled check of the primary and of the paper's law
        if len(built.arms) == 1 and len(d.joints) > 1:
            from seadesign.design.arm.postures import scenario_postures
            from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan

            postures = scenario_postures(d.spec, sc, payload_range=True)
            for name in dict.fromkeys((primary, PAPER_LAW)):
                if name == primary or name in names:
                    ctrl = linear_controller(d.spec, d, name, sc)
                    model = built if plant == "casadi" else build_plant(d.spec, sc)
                    checks[name] = sampled_scan(d.spec, ctrl, model.arms[0], postures)
        for name in names:
            ctrl = make_controller(name, d, sc)
            label = f"{sc.name}/{name}"

            def report(f: float, label: str = label) -> None:
                if progress is not None:
                    progress(label, f)

            res = simulate(d.spec, sc, ctrl, built, report)
            runs.append(Run(sc, res, metrics(res), checks.get(name)))
    return runs


def _finite(value: Any) -> Any:
    """JSON has no NaN/inf: a diverged run's metrics become null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metrics_document(runs: list[Run]) -> dict[str, Any]:
    """``{"scenarios": {S: {"controllers": {C: {"joints": {J: {...}}, ...}}}}}``; non-finite
    numbers (a diverged run) are null."""
    out: dict[str, Any] = {"scenarios": {}}
    for r in runs:
        sc = out["scenarios"].setdefault(
            r.scenario.name,
            {"duration": r.scenario.duration, "settle": r.scenario.settle, "controllers": {}},
        )
        coupled = None
        if r.coupling is not None:
            c = r.coupling
            coupled = {
                "stable": c.stable,
                "loops": c.n_loops,
                "worst_time": c.time,
                "worst_posture": list(c.worst.posture),
                "worst_delay": c.worst.delay,
                "slowest_modes": [[z.real, z.imag] for z in c.worst.eigenvalues],
                "least_damping": c.least_damped.damping,
                "least_damped_posture": list(c.least_damped.posture),
            }
            # The scenario's own: its primary controller's (the first run that has one).
            sc.setdefault("coupled_linear_check", {"controller": r.result.controller, **coupled})
        sc["controllers"][r.result.controller] = {
            "joints": r.metrics["joints"],
            **(
                {"contact_force": r.metrics["contact_force"]}
                if "contact_force" in r.metrics
                else {}
            ),
            "wall_time": r.result.wall_time,
            "real_time_factor": r.result.info["real_time_factor"],
            "plant_steps_per_sample": r.result.plant_steps_per_sample,
            **(
                {"plant_nonfinite_at": r.result.info["plant_nonfinite_at"]}
                if "plant_nonfinite_at" in r.result.info
                else {}
            ),
            **({"coupled_linear_check": coupled} if coupled is not None else {}),
        }
    return dict(_finite(out))
