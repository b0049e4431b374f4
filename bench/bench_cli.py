"""Benchmark the command line as a user meets it: whole processes, wall time, with a breakdown.

* ``seadesign --help`` (target <= 0.3 s: heavy imports stay inside the commands);
* ``seadesign synth specs/planar3.yaml`` with the report (target <= 2 s for three joints) and
  with ``--no-report``, with the breakdown the command reports under ``--timings`` (load,
  design per joint, outputs);
* cold import cost of the heavy libraries, each in a fresh interpreter.

The command is run as ``python -m seadesign.cli.main`` from this checkout (the ``seadesign``
console script would run whichever checkout the environment has installed). Medians of 5 runs;
results are printed and written to build/bench/cli.json. The machine's other load shows up
directly in wall times: compare runs made under the same conditions.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = 5
TARGETS = {"help_s": 0.3, "synth_planar3_s": 2.0}


def seadesign() -> list[str]:
    return [sys.executable, "-m", "seadesign.cli.main"]


def wall(cmd: list[str], runs: int = RUNS) -> tuple[float, list[str]]:
    times, errs = [], []
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for _ in range(runs):
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if res.returncode != 0:
            sys.exit(f"bench: {' '.join(cmd)} failed:\n{res.stderr}")
        errs.append(res.stderr)
    return statistics.median(times), errs


def import_cost(module: str) -> float:
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    vals = []
    for _ in range(3):
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        vals.append(float(out.stdout.strip()))
    return statistics.median(vals)


def main() -> None:
    exe = seadesign()
    results: dict[str, object] = {}
    help_s, _ = wall([*exe, "--help"])
    results["help_s"] = help_s
    with tempfile.TemporaryDirectory() as tmp:
        synth_s, errs = wall([*exe, "synth", "specs/planar3.yaml", "-o", tmp, "--timings"])
        synth_no_report_s, _ = wall([*exe, "synth", "specs/planar3.yaml", "-o", tmp, "--no-report"])
    results["synth_planar3_s"] = synth_s
    results["synth_planar3_no_report_s"] = synth_no_report_s
    breakdown = [line for e in errs for line in e.splitlines() if line.startswith("timing:")]
    results["synth_breakdown_last_run"] = breakdown[-1] if breakdown else ""
    lmi = [float(x) for line in breakdown for x in re.findall(r"lmi ([0-9.]+)", line)]
    results["lmi_per_joint_median_s"] = statistics.median(lmi) if lmi else None
    results["import_s"] = {m: import_cost(m) for m in ("numpy", "casadi", "cvxpy", "control")}
    measured = {"help_s": help_s, "synth_planar3_s": synth_s}
    met = {k: measured[k] <= v for k, v in TARGETS.items()}
    results["targets_s"] = TARGETS
    results["targets_met"] = met
    out = ROOT / "build" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    (out / "cli.json").write_text(json.dumps(results, indent=2) + "\n")

    def verdict(key: str) -> str:
        return f"(target <= {TARGETS[key]:g} s: {'met' if met[key] else 'MISSED'})"

    print(f"seadesign --help                        {help_s:6.3f} s  {verdict('help_s')}")
    print(f"seadesign synth specs/planar3.yaml      {synth_s:6.3f} s  {verdict('synth_planar3_s')}")
    print(f"  ... --no-report                       {synth_no_report_s:6.3f} s")
    print(f"  LMI per joint (median)                {results['lmi_per_joint_median_s']:6.3f} s")
    print(f"  {results['synth_breakdown_last_run']}")
    for m, v in results["import_s"].items():  # type: ignore[attr-defined]
        print(f"  import {m:<10}                     {v:6.3f} s (fresh interpreter)")
    print(f"wrote {out / 'cli.json'}")


if __name__ == "__main__":
    main()
