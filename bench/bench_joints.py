"""Synth and verify time against the joint count: a synthetic spatial chain of n = 1..7 joints
(``tests/test_arm_c_spatial.spatial_urdf``: axes alternating z/y, 4-1 kg links of 0.4-0.1 m)
with an SEA per joint and ``robot.control: {mode: collocated, min_damping: MIN_DAMPING}``, so
that synth designs the arm-level gains (``design/arm/gains.py``) and checks the energy
certificate at polynomial cost.

Each command runs as a whole process (wall time, as a user meets it) once per n; its exit code
is recorded with it (1: the design family holds no gains for that chain, which synth says with
its diagnosis). ``--verify`` also times ``seadesign verify`` (minutes per n). Results go to
build/bench/joints.json.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.results import write_results  # noqa: E402

#: The requirement the bench's chains are designed for (a light one: the chains are generic).
MIN_DAMPING = 0.02
JOINTS = range(1, 8)


#: The chains' encoders: 20 bits (at 16 the per-joint laws' noise torque saturates the distal
#: drives, which verify's running[...] reports: a property of the per-joint region, not of n).
ENCODER_BITS = 20


#: The step: 0.2 rad at every joint over ``TRANSITION`` s. The test chains' 0.2 s transition
#: asks n = 7's second joint for 428 N m of its 175 N m for 0.11 s; saturated that long, the
#: arm-level law diverges (3 rad off; verify's moving[step] says so). Over 0.5 s no joint
#: saturates and every error stays below 1 mrad, which ``MAX_ERROR`` requires with margin.
TRANSITION = 0.5
DURATION = 0.8
MAX_ERROR = 0.005


def chain_spec(tmp: Path, n: int) -> Path:
    """The spec file of the n-joint chain (in its own folder: the URDF's name is fixed), all
    arm-level gains left to synth, the step slow enough for the torque limits and its errors
    required."""
    from tests.test_arm_c_spatial import spatial_spec

    folder = tmp / f"chain{n}"
    folder.mkdir(parents=True, exist_ok=True)
    data = spatial_spec(folder, n).data
    data["robot"]["control"] = {"mode": "collocated", "min_damping": MIN_DAMPING}
    data["implementation"] = {"encoder_bits": ENCODER_BITS}
    sc = data["scenarios"][0]
    sc["duration"] = DURATION
    for r in sc["references"]:
        r["transition"] = TRANSITION
    sc["requirements"] = [
        {"joint": j["name"], "max_error": MAX_ERROR, "max_saturation_time": 0.0}
        for j in data["joints"]
    ]
    path = folder / f"chain{n}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def timed(args: list[str]) -> tuple[float, int]:
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "seadesign.cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    return time.perf_counter() - t0, res.returncode


def main() -> None:
    verify = "--verify" in sys.argv
    out: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in JOINTS:
            spec = chain_spec(Path(tmp), n)
            s, code = timed(["synth", str(spec), "-o", str(Path(tmp) / f"d{n}"), "--no-report"])
            out[f"synth_n{n}_s"], out[f"synth_n{n}_exit"] = s, code
            if verify:
                v, vcode = timed(["verify", str(spec)])
                out[f"verify_n{n}_s"], out[f"verify_n{n}_exit"] = v, vcode
            print(f"n = {n}: synth {s:6.1f} s (exit {code})", flush=True)
    write_results("joints", out)


if __name__ == "__main__":
    main()
