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


def chain_spec(tmp: Path, n: int) -> Path:
    """The spec file of the n-joint chain (in its own folder: the URDF's name is fixed), all
    arm-level gains left to synth."""
    from tests.test_arm_c_spatial import spatial_spec

    folder = tmp / f"chain{n}"
    folder.mkdir(parents=True, exist_ok=True)
    data = spatial_spec(folder, n).data
    data["robot"]["control"] = {"mode": "collocated", "min_damping": MIN_DAMPING}
    data["implementation"] = {"encoder_bits": ENCODER_BITS}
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
