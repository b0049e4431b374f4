"""What any torque history could do for one joint under its torque limit: the smallest max link
error over a window of a position scenario, by a linear program (cvxpy + Clarabel), for the
spec's actual plant or a sweep's sample ``K`` (``seadesign sweep``; ``simulate --sample K``).

The joint alone, every other joint exactly on its reference: its link sees ``m(t) = M_jj(q_r)``
and the link torque the reference needs, ``tau_r = (M q_r'' + C q_r' + g)_j`` of the actual arm
with the scenario's payloads attached (the error's effect on ``M``, ``C`` and ``g`` is left
out: second order in millimetre errors). With ``e = q - r``:

    m e''    = k (th - q) - tau_r,
    J th''   = u - k (th - q) - bJ th' - Fc sign(th_r'),    |u| <= limit,

``Fc`` the motor's Coulomb friction opposing the planned motion, semi-implicit Euler at the
sample time, starting on the reference. Minimise ``max |e|`` over the window. A value well below
what a law reaches means that law, not physics, sets the error (engineering notes).

    python scripts/saturation_bound.py specs/planar3.yaml --scenario regulation --joint wrist \\
        --window 6.9 7.8 --sample 5 --seed 7
"""

import argparse
import warnings

import cvxpy as cp  # noqa: TID251 (an analysis script, outside the package)
import numpy as np

from seadesign.sim.samples import sample_spec
from seadesign.sim.simulate import build_plant
from seadesign.spec.references import sample
from seadesign.spec.spec import load_spec

warnings.simplefilter("ignore")
parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("spec")
parser.add_argument("--scenario", required=True)
parser.add_argument("--joint", required=True)
parser.add_argument("--window", nargs=2, type=float, required=True, metavar=("T0", "T1"))
parser.add_argument("--sample", type=int, default=None)
parser.add_argument("--seed", type=int, default=None)
args = parser.parse_args()

spec = load_spec(args.spec)
if args.sample is not None:
    seed = args.seed if args.seed is not None else int(spec.data["actual"].get("seed", 0))
    spec = sample_spec(spec, seed, args.sample)
sc = next(s for s in spec.scenarios if s.name == args.scenario)
j = [jt.name for jt in spec.joints].index(args.joint)
arm = build_plant(spec, sc).arms[0]
T = spec.sample_time
t = np.arange(args.window[0], args.window[1], T)
Q = np.stack([sample(r, t, 0.0) for r in sc.references], axis=1)
w = np.array([p.mass if p.time <= t[0] else 0.0 for p in sc.payloads])
act = arm.params.actuators[j]
inertia, damping, k = act.motor_inertia, act.motor_damping, act.stiffness
fc = arm.params.motor_friction[j].coulomb if arm.params.motor_friction else 0.0
limit = spec.joints[j].torque_limit
tau_r, m = np.zeros(t.size), np.zeros(t.size)
for i in range(t.size):
    q, dq, ddq = Q[i, :, 0], Q[i, :, 1], Q[i, :, 2]
    M = arm.mass_matrix(q, w)
    tau_r[i] = (M @ ddq + arm.coriolis(q, dq, w) + arm.gravity_torque(q, w))[j]
    m[i] = M[j, j]
r, dr = Q[:, j, 0], Q[:, j, 1]
sign = np.sign(np.gradient(r + tau_r / k, T))
n = t.size
e, de, th, dth = (cp.Variable(n) for _ in range(4))
u, worst = cp.Variable(n - 1), cp.Variable()
spring = k * (th[:-1] - r[:-1] - e[:-1])
cons = [
    e[0] == 0,
    de[0] == 0,
    th[0] == r[0] + tau_r[0] / k,
    dth[0] == dr[0] + (tau_r[1] - tau_r[0]) / (k * T),
    cp.abs(e) <= worst,
    de[1:] == de[:-1] + T * cp.multiply(1.0 / m[:-1], spring - tau_r[:-1]),
    e[1:] == e[:-1] + T * de[1:],
    dth[1:] == dth[:-1] + T / inertia * (u - spring - damping * dth[:-1] - fc * sign[:-1]),
    th[1:] == th[:-1] + T * dth[1:],
]
if np.isfinite(limit):
    cons.append(cp.abs(u) <= limit)
problem = cp.Problem(cp.Minimize(worst), cons)
problem.solve(solver=cp.CLARABEL)
print(
    f"{args.spec} {args.scenario} {args.joint}"
    + (f" sample {args.sample}" if args.sample is not None else "")
    + f": {problem.status}; the smallest max error any torque history within "
    f"{limit:g} N m reaches over {args.window[0]:g}-{args.window[1]:g} s: "
    f"{1e3 * float(worst.value):.3g} mrad (needed torque peak {np.abs(u.value).max():.4g} N m)"
)
