"""Benchmark the sweep: samples per second of ``seadesign sweep`` on the bench scenario
``regulation`` of specs/bench_scenarios.yaml (4 s, compiled C in the loop), whole commands
(imports, design, compile and pool start-up included):

* ``--workers 1`` (in the command's process), ``ONE_SAMPLES`` samples;
* the default local pool (two processes on this machine), ``SAMPLES`` samples;
* a Dask ``LocalCluster`` of two single-threaded worker processes started here, the command
  sent to it with ``--scheduler``, ``SAMPLES`` samples.

Target: ``SAMPLES`` = 200 samples in under 2 minutes.

Then the arm: specs/planar3.yaml's two position scenarios (10 s each, 20,001 samples of the
compiled arm-level law on the compiled plant), what ``verify --sweep`` runs there:

* CPU seconds per run in one process (``task.run_sample``, after a first sample that compiles
  the controllers; this process and its compiler children, so not inflated by other load),
  split into the plant's build, the closed loop, the result (demand, geometry) and the rest;
* the whole command on two local workers, ``PLANAR_SAMPLES`` samples: wall and CPU seconds;
* the estimated wall time of ``PLANAR_TARGET`` samples on two workers: the command's wall plus
  the missing samples' CPU shared by two cores. Target: under ``PLANAR_TARGET_SECONDS``.

Results go to build/bench/sweep.json. Options: ``--samples N`` to change ``SAMPLES``,
``--planar3-only`` to run only the arm's part, ``--planar3-samples N`` for ``PLANAR_SAMPLES``.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

from results import write_results

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "bench_scenarios.yaml"
SCENARIO = "regulation"
SAMPLES = 200
ONE_SAMPLES = 50
TARGET_SECONDS = 120.0
PLANAR = ROOT / "specs" / "planar3.yaml"
PLANAR_SCENARIOS = ("regulation", "tracking")
PLANAR_SAMPLES = 20
#: Samples timed in one process (after the first).
PLANAR_IN_PROCESS = 4
PLANAR_TARGET = 200
PLANAR_TARGET_SECONDS = 300.0


def cpu() -> float:
    """CPU seconds of this process and its waited-for children (user + system)."""
    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def sweep(
    samples: int, *extra: str, spec: Path = SPEC, scenarios: tuple[str, ...] = (SCENARIO,)
) -> float:
    """Wall time of one ``seadesign sweep`` command (a fresh stream: no resume)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "seadesign.cli.main", "sweep", str(spec), "-n", str(samples)]
        for sc in scenarios:
            cmd += ["--scenario", sc]
        cmd += ["--json", str(Path(tmp) / "s.jsonl"), *extra]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def _option(name: str, default: int) -> int:
    return int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else default


def planar3_in_process() -> dict[str, Any]:
    """CPU seconds per run of the arm's two scenarios in this process, and where they go."""
    from seadesign.spec.spec import load_spec
    from seadesign.verification.sweep import task

    warnings.simplefilter("ignore")
    spec = load_spec(PLANAR)
    job = task.prepare(spec, [s for s in spec.scenarios if s.name in PLANAR_SCENARIOS], 7)
    task.run_sample(0, job)  # compiles the controllers (and, on a fresh cache, the templates)
    c0 = cpu()
    for k in range(1, 1 + PLANAR_IN_PROCESS):
        task.run_sample(k, job)
    runs = PLANAR_IN_PROCESS * len(PLANAR_SCENARIOS)
    per_run = (cpu() - c0) / runs
    prof = cProfile.Profile()
    prof.enable()
    task.run_sample(1 + PLANAR_IN_PROCESS, job)
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt  # type: ignore[attr-defined]
    cum = {f"{Path(k[0]).name}:{k[2]}": v[3] for k, v in st.stats.items()}  # type: ignore[attr-defined]
    parts = {
        "plant build": cum.get("actual_plant.py:build_plant", 0.0),
        "closed loop (C)": cum.get("native_loop.py:run_all", 0.0),
        "closed loop (Python)": cum.get("simulate.py:period", 0.0)
        + cum.get("sensors.py:measure", 0.0),
        "result (demand, geometry)": cum.get("simulate.py:_result", 0.0),
    }
    out: dict[str, Any] = {"cpu_per_run": per_run, "runs": runs}
    out["profile_share"] = {k: v / total for k, v in parts.items()}
    top = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:8]  # type: ignore[attr-defined]
    out["profile_top_self"] = [f"{Path(k[0]).name}:{k[2]} {v[2] / total:.0%}" for k, v in top]
    return out


def planar3() -> dict[str, Any]:
    """The arm's part of the module docstring."""
    out = planar3_in_process()
    n = _option("--planar3-samples", PLANAR_SAMPLES)
    c0 = cpu()
    wall = sweep(n, "--workers", "2", spec=PLANAR, scenarios=PLANAR_SCENARIOS)
    out.update(samples=n, wall=wall, cpu=cpu() - c0)
    per_sample = out["cpu_per_run"] * len(PLANAR_SCENARIOS)
    out["estimated_wall_target"] = wall + (PLANAR_TARGET - n) * per_sample / 2
    print(f"sweep of {PLANAR.name} {' + '.join(PLANAR_SCENARIOS)} (10 s each, compiled C law)")
    print(f"  one process: {out['cpu_per_run']:.3f} CPU s per run ({out['runs']} runs)")
    for name, share in out["profile_share"].items():
        print(f"    {name:<28} {share:5.0%} of a profiled sample")
    print("    top (self time): " + ", ".join(out["profile_top_self"][:5]))
    print(f"  2 workers: {n} samples x 2 in {wall:.1f} s wall, {out['cpu']:.1f} CPU s")
    est = out["estimated_wall_target"]
    ok = "meets" if est < PLANAR_TARGET_SECONDS else "MISSES"
    print(
        f"  estimated {PLANAR_TARGET} samples x 2 on 2 workers: {est:.0f} s "
        f"(target < {PLANAR_TARGET_SECONDS:.0f} s: {ok})"
    )
    return out


def main() -> None:
    samples = _option("--samples", SAMPLES)
    if "--planar3-only" in sys.argv:
        write_results("sweep", {"planar3": planar3()}, show=False)
        return
    out: dict[str, dict[str, float]] = {}
    wall = sweep(ONE_SAMPLES, "--workers", "1")
    out["one process"] = {"samples": ONE_SAMPLES, "wall": wall, "per_s": ONE_SAMPLES / wall}
    wall = sweep(samples)
    out["local pool (default)"] = {"samples": samples, "wall": wall, "per_s": samples / wall}
    try:
        from distributed import LocalCluster
    except ImportError:
        print("dask: not installed (pip install 'seadesign[dask]'), skipped")
    else:
        env = {"PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
        os.environ.update(env)  # the cluster's worker processes inherit it
        with LocalCluster(
            n_workers=2, threads_per_worker=1, dashboard_address=None, processes=True
        ) as cluster:
            wall = sweep(samples, "--scheduler", cluster.scheduler_address)
        out["dask, 2 workers"] = {"samples": samples, "wall": wall, "per_s": samples / wall}
    print(f"sweep of {SPEC.name} {SCENARIO} (4 s scenario, compiled C in the loop)")
    for name, r in out.items():
        print(
            f"  {name:<22} {r['samples']:4.0f} samples  {r['wall']:6.1f} s  "
            f"{r['per_s']:5.2f} samples/s"
        )
    local = out["local pool (default)"]["wall"]
    ok = "meets" if local < TARGET_SECONDS else "MISSES"
    print(f"  target: {samples} samples < {TARGET_SECONDS:.0f} s locally: {ok} ({local:.1f} s)")
    results: dict[str, Any] = dict(out)
    results["planar3"] = planar3()
    write_results("sweep", results, show=False)


if __name__ == "__main__":
    main()
