"""Benchmark the MuJoCo plant against the CasADi plant, per controller period and per closed
loop (planar3, its arm-level controller). The MuJoCo plant's Stribeck and Dahl torques are
passive forces of a compiled MuJoCo plugin (one ``mj_step`` call per period) at its own substep
suggestion; for comparison also at the CasADi plant's substeps, and with the Python callback
that stands in without a C compiler. Per-period times are CPU seconds of this process (median
of 3 runs: the machine may be shared), real-time factors the simulation's wall clock. Results
go to build/bench/mujoco.json. Skipped (with a line saying so) when mujoco is not installed."""

from __future__ import annotations

import os
import statistics
import time
import warnings
from pathlib import Path

import numpy as np
from results import write_results

from seadesign.plants.mujoco_plant import available
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.runs import Designs, make_controller
from seadesign.sim.simulate import simulate
from seadesign.spec.modes import primary_controller
from seadesign.spec.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PERIODS = 4000


def per_period(arm: object, q0: np.ndarray) -> float:
    """CPU seconds per ``step`` (one controller period), median of 3 runs of PERIODS."""
    x0 = arm.rest_state(q0)  # type: ignore[attr-defined]
    u = arm.holding_torque(q0)  # type: ignore[attr-defined]
    times = []
    for _ in range(3):
        x = x0.copy()
        t0 = time.process_time()
        for k in range(PERIODS):
            x = arm.step(x, u + np.sin(0.01 * k))  # type: ignore[attr-defined]
        times.append((time.process_time() - t0) / PERIODS)
    return statistics.median(times)


def python_passive(arm: object) -> object:
    """The same MuJoCo arm with the Python callback instead of the compiled plugin."""
    from seadesign.plants.mujoco_plant import MujocoArm

    before = os.environ.get("SEADESIGN_COMPILE")
    os.environ["SEADESIGN_COMPILE"] = "0"
    try:
        return MujocoArm(arm.params, arm.dt, arm.substeps)  # type: ignore[attr-defined]
    finally:
        if before is None:
            del os.environ["SEADESIGN_COMPILE"]
        else:
            os.environ["SEADESIGN_COMPILE"] = before


def main() -> None:
    if not available():
        print("bench_mujoco: skipped (mujoco is not installed: pip install 'seadesign[mujoco]')")
        return
    from seadesign.plants.mujoco_plant import MujocoArm

    warnings.simplefilter("ignore")
    spec = load_spec(ROOT / "specs" / "planar3.yaml")
    designs = Designs(spec)
    out: dict[str, float | str] = {}
    for name in ("regulation", "force_soft"):
        sc = next(s for s in spec.scenarios if s.name == name)
        d = designs.for_scenario(sc)
        q0 = np.array(sc.initial if sc.initial is not None else [0.0] * 3)
        arms = {}
        for engine in ("casadi", "mujoco"):
            plant = build_plant(d.spec, sc, engine)
            arm = arms[engine] = plant.arms[0]
            s = per_period(arm, q0)
            out[f"period_us[{name}/{engine}]"] = s * 1e6
            out[f"substeps[{name}/{engine}]"] = arm.substeps
            out[f"substep_us[{name}/{engine}]"] = s * 1e6 / arm.substeps
            ctrl = make_controller(primary_controller(spec, sc), d, sc)
            res = simulate(d.spec, sc, ctrl, plant)
            out[f"real_time_factor[{name}/{engine}]"] = res.info["real_time_factor"]
        mj, casadi = arms["mujoco"], arms["casadi"]
        out[f"passive[{name}/mujoco]"] = mj.passive
        out[f"mujoco_over_casadi[{name}]"] = (
            out[f"period_us[{name}/mujoco]"] / out[f"period_us[{name}/casadi]"]  # type: ignore[operator]
        )
        same = MujocoArm(mj.params, mj.dt, casadi.substeps)
        out[f"period_us[{name}/mujoco, casadi substeps]"] = per_period(same, q0) * 1e6
        out[f"period_us[{name}/mujoco, python callback]"] = per_period(python_passive(mj), q0) * 1e6
    # The bare engine: mj_step alone (RK4, the plugin's forces included) on the contact model.
    import mujoco

    sc = next(s for s in spec.scenarios if s.name == "force_soft")
    arm = build_plant(designs.for_scenario(sc).spec, sc, "mujoco").arms[0]
    arm.step(arm.rest_state(np.array(sc.initial)), arm.holding_torque(np.array(sc.initial)))
    m, dd = arm.model, arm.data
    t0 = time.process_time()
    mujoco.mj_step(m, dd, PERIODS)
    out["mj_step_us[force_soft, rk4]"] = (time.process_time() - t0) / PERIODS * 1e6
    write_results("mujoco", out, width=48)


if __name__ == "__main__":
    main()
