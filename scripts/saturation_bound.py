"""The smallest max link error any torque history within a joint's limit reaches over a window
of a position scenario, free from the window's start or only from ``H`` seconds before the
reference first asks more than the limit (``seadesign.sim.torque_bound``, an LP), for the
spec's actual plant or a sweep's sample ``K`` (``seadesign sweep``; ``simulate --sample K``).

    python scripts/saturation_bound.py specs/planar3.yaml --scenario regulation --joint wrist \\
        --window 6.9 7.8 --sample 5 --seed 7 --preview 0 0.01 0.02 0.04
"""

import argparse
import math
import warnings

from seadesign.sim.sweep_samples import sample_spec
from seadesign.sim.torque_bound import torque_bound
from seadesign.spec.spec import load_spec

warnings.simplefilter("ignore")
parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("spec")
parser.add_argument("--scenario", required=True)
parser.add_argument("--joint", required=True)
parser.add_argument("--window", nargs=2, type=float, required=True, metavar=("T0", "T1"))
parser.add_argument("--sample", type=int, default=None)
parser.add_argument("--seed", type=int, default=None)
parser.add_argument(
    "--preview",
    nargs="+",
    type=float,
    default=[math.inf],
    metavar="H",
    help="seconds before the first excess from which the torque is free (default: all)",
)
args = parser.parse_args()

spec = load_spec(args.spec)
if args.sample is not None:
    seed = args.seed if args.seed is not None else int(spec.data["actual"].get("seed", 0))
    spec = sample_spec(spec, seed, args.sample)
b = torque_bound(spec, args.scenario, args.joint, tuple(args.window), args.preview)
head = (
    f"{args.spec} {args.scenario} {args.joint}"
    + (f" sample {args.sample}" if args.sample is not None else "")
    + f": exact tracking needs {b.peak_demand:.4g} N m"
)
if b.over_limit is not None:
    head += f", above {b.limit:g} N m over {b.over_limit[0]:.3f}-{b.over_limit[1]:.3f} s"
print(head)
for H, e in b.max_error.items():
    seen = "free throughout" if not math.isfinite(H) else f"{1e3 * H:g} ms of lead"
    print(
        f"  {seen}: the smallest max error any torque history within {b.limit:g} N m reaches "
        f"over {b.window[0]:g}-{b.window[1]:g} s: {1e3 * e:.3g} mrad"
    )
