"""Benchmark the closed-loop simulation: the paper's 10 s position scenario for three joints.

Reports wall time, real-time factor, cost per controller step and per plant step (planar3
``regulation``, proposed controller), and the same closed loop written the obvious way: the arm
integrated by ``scipy.integrate.solve_ivp`` (RK45) between controller samples, for the first
second only (it is slow), compared per simulated second. Results go to build/bench/sim.json.
"""

from __future__ import annotations

import statistics
import time
import warnings
from pathlib import Path

import numpy as np
from results import write_results
from scipy.integrate import solve_ivp

from seadesign.sim.actual_plant import build_plant
from seadesign.sim.runs import Designs, make_controller
from seadesign.sim.simulate import simulate
from seadesign.spec.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PLAIN_SECONDS = 1.0


def main() -> None:
    warnings.simplefilter("ignore")
    spec = load_spec(ROOT / "specs" / "planar3.yaml")
    sc = next(s for s in spec.scenarios if s.name == "regulation")
    d = Designs(spec).for_scenario(sc)
    plant = build_plant(d.spec, sc)
    walls = []
    for _ in range(3):
        res = simulate(d.spec, sc, make_controller("proposed", d), plant)
        walls.append(res.wall_time)
    wall = statistics.median(walls)
    n = res.t.size
    arm = plant.arms[0]
    # Cost split: time the plant step and the controller step alone on logged data.
    x = arm.rest_state(np.zeros(3))
    u = np.zeros(3)
    t0 = time.perf_counter()
    for _ in range(n):
        x = arm.step(x, u)
    plant_s = (time.perf_counter() - t0) / n
    ctrl = make_controller("proposed", d)
    ctrl.reset(res.y[0])
    R = np.zeros(15)
    t0 = time.perf_counter()
    for k in range(n):
        ctrl.step(res.y[k], R)
    ctrl_s = (time.perf_counter() - t0) / n
    # The obvious way: solve_ivp between samples, for PLAIN_SECONDS.
    steps = round(PLAIN_SECONDS / spec.sample_time)
    ctrl = make_controller("proposed", d)
    perm = np.concatenate([[j, 3 + j, 6 + j, 9 + j] for j in range(3)])
    xs = arm.rest_state(np.zeros(3))
    ctrl.reset(xs[perm])
    refs = np.zeros((steps, 15))
    for i, ref in enumerate(sc.references):
        from seadesign.spec.references import sample

        refs[:, 5 * i : 5 * i + 5] = sample(ref, np.arange(steps) * spec.sample_time, 0.0)
    t0 = time.perf_counter()
    for k in range(steps):
        uk = ctrl.step(xs[perm], refs[k])
        sol = solve_ivp(
            lambda _t, z, uk=uk: arm.derivative(z, uk),
            (0.0, spec.sample_time),
            xs,
            rtol=1e-8,
            atol=1e-10,
        )
        xs = sol.y[:, -1]
    plain_per_s = (time.perf_counter() - t0) / PLAIN_SECONDS
    ours_per_s = wall / sc.duration
    out = {
        "scenario": "planar3/regulation (10 s, 3 joints, friction, hysteresis, payloads, sensors)",
        "wall_time_s": wall,
        "real_time_factor": sc.duration / wall,
        "controller_steps": n,
        "plant_substeps_per_sample": arm.substeps,
        "controller_step_us": ctrl_s * 1e6,
        "plant_step_us": plant_s * 1e6,
        "plant_substep_us": plant_s / arm.substeps * 1e6,
        "plain_solve_ivp_wall_per_simulated_s": plain_per_s,
        "speedup_vs_plain": plain_per_s / ours_per_s,
    }
    # Every scenario with the controller it is run and checked with (the arm-level laws).
    from seadesign.spec.modes import primary_controller

    designs = Designs(spec)
    for other in spec.scenarios:
        ds = designs.for_scenario(other)
        name = primary_controller(spec, other)
        run = simulate(
            ds.spec, other, make_controller(name, ds, other), build_plant(ds.spec, other)
        )
        out[f"real_time_factor[{other.name}/{name}]"] = other.duration / run.wall_time
    write_results("sim", out)


if __name__ == "__main__":
    main()
