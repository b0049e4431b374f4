"""Benchmark the sweep: samples per second of ``seadesign sweep`` on the bench scenario
``regulation`` of specs/bench_scenarios.yaml (4 s, compiled C in the loop), whole commands
(imports, design, compile and pool start-up included):

* ``--workers 1`` (in the command's process), ``ONE_SAMPLES`` samples;
* the default local pool (two processes on this machine), ``SAMPLES`` samples;
* a Dask ``LocalCluster`` of two single-threaded worker processes started here, the command
  sent to it with ``--scheduler``, ``SAMPLES`` samples.

Target: ``SAMPLES`` = 200 samples in under 2 minutes. Results go to build/bench/sweep.json.
Options: ``--samples N`` to change ``SAMPLES``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results import write_results

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "bench_scenarios.yaml"
SCENARIO = "regulation"
SAMPLES = 200
ONE_SAMPLES = 50
TARGET_SECONDS = 120.0


def sweep(samples: int, *extra: str) -> float:
    """Wall time of one ``seadesign sweep`` command (a fresh stream: no resume)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "seadesign.cli.main", "sweep", str(SPEC), "-n", str(samples)]
        cmd += ["--scenario", SCENARIO, "--json", str(Path(tmp) / "s.jsonl"), *extra]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main() -> None:
    samples = int(sys.argv[sys.argv.index("--samples") + 1]) if "--samples" in sys.argv else SAMPLES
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
    write_results("sweep", out, show=False)


if __name__ == "__main__":
    main()
