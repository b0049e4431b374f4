"""One sample of a sweep: its spec (``sim.sweep_samples``), each selected scenario closed around the
compiled C controller (closed-loop SIL, as ``loop_checks.check_closed_loop`` builds it), the
metrics. This module is what a process pool or a Dask worker imports.

The designs are made once, where the sweep starts (``prepare``), and travel in the ``Job``:
every worker then compiles the same matrices, whatever its BLAS or solver would have done.
Each worker process compiles each scenario's controller once (``_controller``, cached by the
job's key) and resets it per run; a reset C state makes a run independent of what ran before
it in that process, so results do not depend on how samples are spread over workers.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass
from typing import Any

from seadesign.design.controller import DiscreteJoint
from seadesign.design.pipeline import discretise
from seadesign.results import Controller
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.metrics import metrics
from seadesign.sim.runs import Designs
from seadesign.sim.simulate import simulate
from seadesign.sim.sweep_samples import drawn_parameters, sample_seeds, sample_spec
from seadesign.spec.modes import ARM_COLLOCATED, ARM_CONTACT, primary_controller
from seadesign.spec.scenarios import Scenario
from seadesign.spec.spec import Spec

#: Precisions of the compiled controller in the loop: float64 as closed_loop[...] checks it
#: (the default), float32 as the firmware runs it.
PRECISIONS = ("float64", "float32")


@dataclass(frozen=True)
class ScenarioJob:
    """What runs one scenario: its spec (the scenario's joint modes), the compiled law's kind
    (``joints``: the paper's law per joint; ``arm``: the arm-level position law; ``arm_force``:
    the contact-force law around the per-joint force laws), the spec that law is exported from
    and the per-joint discrete laws."""

    scenario: Scenario
    spec: Spec
    kind: str
    controller_spec: Spec
    joints: tuple[DiscreteJoint, ...]


@dataclass(frozen=True)
class Job:
    """A sweep's fixed part: the spec, the campaign seed and the scenarios to run."""

    key: str
    spec: Spec
    seed: int
    scenarios: tuple[ScenarioJob, ...]
    precision: str = "float64"


#: How a scenario's controller is compiled, by its primary controller's name.
_KINDS = {ARM_COLLOCATED: "arm", ARM_CONTACT: "arm_force"}


def prepare(spec: Spec, scenarios: list[Scenario], seed: int, precision: str = "float64") -> Job:
    """The designs of the selected scenarios (once), as a picklable job."""
    from seadesign.design.arm.gains import designed_spec

    spec = designed_spec(spec)  # the workers get the arm-level gains, not their design
    designs = Designs(spec)
    jobs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sc in scenarios:
            d = designs.for_scenario(sc)
            kind = _KINDS.get(primary_controller(spec, sc), "joints")
            cj: tuple[DiscreteJoint, ...] = ()
            if kind != "arm":
                T = spec.sample_time
                cj = tuple(discretise(jd, T, jd.spec.torque_limit) for jd in d.joints)
            jobs.append(ScenarioJob(sc, d.spec, kind, spec if kind == "arm" else d.spec, cj))
    key = hashlib.sha256(
        f"{spec.sha256}:{seed}:{','.join(s.name for s in scenarios)}:{precision}".encode()
    ).hexdigest()[:16]
    return Job(key, spec, seed, tuple(jobs), precision)


#: Compiled controllers of this process, by (job key, scenario).
_COMPILED: dict[tuple[str, str], Controller] = {}


def _controller(job: Job, sj: ScenarioJob) -> Controller:
    from seadesign.embedded.sil import (
        CompiledArmController,
        CompiledArmForceController,
        CompiledController,
    )

    key = (job.key, sj.scenario.name)
    if key not in _COMPILED:
        name = job.spec.name
        ctrl: Controller
        if sj.kind == "arm_force":
            ball = sj.scenario.ball
            assert ball is not None
            ctrl = CompiledArmForceController(
                name, sj.controller_spec, list(sj.joints), (ball.x, ball.y), job.precision
            )
        elif sj.kind == "arm":
            ctrl = CompiledArmController(name, sj.controller_spec, job.precision)
        else:
            ctrl = CompiledController(name, list(sj.joints), job.precision)
        _COMPILED[key] = ctrl
    return _COMPILED[key]


def _finite(value: Any) -> Any:
    """JSON has no NaN/inf: a diverged run's metrics become null (and fail every limit)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_sample(k: int, job: Job) -> dict[str, Any]:
    """Sample ``k``: its seeds, drawn parameters and, per scenario, the compiled controller's
    closed-loop metrics (per joint; the contact force's where the scenario has one)."""
    plant_seed, noise_seed = sample_seeds(job.seed, k)
    out: dict[str, Any] = {
        "k": k,
        "seeds": {"plant": plant_seed, "noise": noise_seed},
        "parameters": drawn_parameters(sample_spec(job.spec, job.seed, k)),
        "scenarios": {},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sj in job.scenarios:
            spec = sample_spec(sj.spec, job.seed, k)
            res = simulate(spec, sj.scenario, _controller(job, sj), build_plant(spec, sj.scenario))
            m = metrics(res)
            run: dict[str, Any] = {"joints": m["joints"]}
            if "contact_force" in m:
                run["contact_force"] = m["contact_force"]
            if "plant_nonfinite_at" in res.info:
                run["plant_nonfinite_at"] = res.info["plant_nonfinite_at"]
            out["scenarios"][sj.scenario.name] = _finite(run)
    return out
