"""Host cost of one generated ``<name>_step`` (planar3, three joints), float32 and float64,
timed in C over 1e6 calls (-O2), and the wall time of ``seadesign verify specs/planar3.yaml``.
Results go to build/bench/c.json."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from results import write_results

ROOT = Path(__file__).resolve().parents[1]

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "planar3.h"
int main(void) {
    planar3_state s; planar3_real y[12] = {0}, r[15] = {0}, u[3];
    long k, n = 1000000; struct timespec a, b; volatile planar3_real sink = 0;
    planar3_reset(&s, y);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
        y[2] = (planar3_real)(1e-6 * (k & 1023)); r[0] = y[2];
        planar3_step(&s, y, r, u); sink += u[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n);
    return (int)(sink != sink);
}
"""


def main() -> None:
    warnings.simplefilter("ignore")
    from seadesign.design.document import document, dumps
    from seadesign.design.pipeline import design
    from seadesign.spec.spec import load_spec

    doc = json.loads(dumps(document(design(load_spec(ROOT / "specs" / "planar3.yaml")))))
    from seadesign.embedded.codegen.emit import render
    from seadesign.embedded.codegen.load import discrete_joints

    joints = discrete_joints(doc)
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for prec in ("float32", "float64"):
            d = Path(tmp, prec)
            d.mkdir()
            h, c = render("planar3", joints, prec, "bench", "bench")
            (d / "planar3.h").write_text(h)
            (d / "planar3.c").write_text(c)
            (d / "main.c").write_text(HARNESS)
            exe = d / "b"
            subprocess.run(
                [
                    "gcc",
                    "-std=c99",
                    "-O2",
                    "-ffp-contract=off",
                    "-I",
                    str(d),
                    str(d / "main.c"),
                    str(d / "planar3.c"),
                    "-lm",
                    "-o",
                    str(exe),
                ],
                check=True,
            )
            runs = [
                float(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)
                for _ in range(3)
            ]
            out[f"step_ns_{prec}"] = min(runs)
            out[f"step_ns_per_joint_{prec}"] = min(runs) / 3
    # Closed-loop SIL real-time factor: the compiled controller in the loop with the arm plant.
    from seadesign.design.pipeline import discretise
    from seadesign.embedded.sil import CompiledController
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.sim.simulate import simulate

    spec = load_spec(ROOT / "specs" / "planar3.yaml")
    sc = spec.scenarios[0]
    d = Designs(spec).for_scenario(sc)
    plant = build_plant(d.spec, sc)
    cj = [discretise(jd, spec.sample_time, jd.spec.torque_limit) for jd in d.joints]
    res = simulate(d.spec, sc, CompiledController("planar3", cj, "float64"), plant)
    out["closed_loop_sil_real_time_factor"] = res.info["real_time_factor"]
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "seadesign.cli.main",
            "verify",
            str(ROOT / "specs" / "planar3.yaml"),
        ],
        capture_output=True,
        check=False,
    )
    out["verify_planar3_s"] = time.perf_counter() - t0
    write_results("c", out, width=32)


if __name__ == "__main__":
    main()
