"""Benchmark the MuJoCo plant against the CasADi plant, per controller period and per closed
loop (planar3, its arm-level controller). Per period both integrate the same ``substeps``;
MuJoCo's step is a Python loop over its substeps when Stribeck or Dahl torques are applied
(planar3's actual arm has both). Results go to build/bench/mujoco.json. Skipped (with a line
saying so) when mujoco is not installed."""

from __future__ import annotations

import statistics
import time
import warnings
from pathlib import Path

import numpy as np
from results import write_results

from seadesign.sim.plants.mujoco_plant import available
from seadesign.sim.runs import Designs, make_controller, primary_controller
from seadesign.sim.simulate import build_plant, simulate
from seadesign.spec.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PERIODS = 4000


def per_period(arm: object, q0: np.ndarray) -> float:
    """Seconds per ``step`` (one controller period), median of 3 runs of PERIODS."""
    x0 = arm.rest_state(q0)  # type: ignore[attr-defined]
    u = arm.holding_torque(q0)  # type: ignore[attr-defined]
    times = []
    for _ in range(3):
        x = x0.copy()
        t0 = time.perf_counter()
        for k in range(PERIODS):
            x = arm.step(x, u + np.sin(0.01 * k))  # type: ignore[attr-defined]
        times.append((time.perf_counter() - t0) / PERIODS)
    return statistics.median(times)


def main() -> None:
    if not available():
        print("bench_mujoco: skipped (mujoco is not installed: pip install 'seadesign[mujoco]')")
        return
    warnings.simplefilter("ignore")
    spec = load_spec(ROOT / "specs" / "planar3.yaml")
    designs = Designs(spec)
    out: dict[str, float] = {}
    for name in ("regulation", "force_soft"):
        sc = next(s for s in spec.scenarios if s.name == name)
        d = designs.for_scenario(sc)
        q0 = np.array(sc.initial if sc.initial is not None else [0.0] * 3)
        for engine in ("casadi", "mujoco"):
            plant = build_plant(d.spec, sc, engine)
            arm = plant.arms[0]
            s = per_period(arm, q0)
            out[f"period_us[{name}/{engine}]"] = s * 1e6
            out[f"substep_us[{name}/{engine}]"] = s * 1e6 / arm.substeps
            ctrl = make_controller(primary_controller(spec, sc), d, sc)
            res = simulate(d.spec, sc, ctrl, plant)
            out[f"real_time_factor[{name}/{engine}]"] = res.info["real_time_factor"]
        out[f"mujoco_over_casadi[{name}]"] = (
            out[f"period_us[{name}/mujoco]"] / out[f"period_us[{name}/casadi]"]
        )
    # The bare engine: mj_step alone on the contact model (no Python per substep).
    import mujoco

    sc = next(s for s in spec.scenarios if s.name == "force_soft")
    arm = build_plant(designs.for_scenario(sc).spec, sc, "mujoco").arms[0]
    arm.step(arm.rest_state(np.array(sc.initial)), arm.holding_torque(np.array(sc.initial)))
    m, dd = arm.model, arm.data
    t0 = time.perf_counter()
    for _ in range(PERIODS):
        mujoco.mj_step(m, dd)
    out["mj_step_us[force_soft, rk4]"] = (time.perf_counter() - t0) / PERIODS * 1e6
    write_results("mujoco", out)


if __name__ == "__main__":
    main()
