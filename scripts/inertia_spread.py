"""How well a nominal link inertia can fit an arm: the spread (max / min eigenvalue) of
``Mn^-1 M(q, w)`` over the postures of a spec's position scenarios and payload states, for the
best diagonal ``Mn``, the best constant full ``Mn`` (both by LMI bisection: find ``Mn`` with
``Mn <= M_k <= beta Mn`` for every sample, smallest ``beta``), and ``Mn = M(q)`` of the robot with
half the payloads. Compare with ``coupling.link_inertia_tolerance`` (docs/engineering-notes.md).

    python scripts/inertia_spread.py specs/planar3.yaml
"""

import sys
import warnings

import cvxpy as cp  # noqa: TID251 (an analysis script, outside the package)
import numpy as np

from seadesign.design.arm.postures import scenario_postures
from seadesign.sim.actual_plant import build_plant
from seadesign.spec.spec import load_spec

warnings.simplefilter("ignore")
spec = load_spec(sys.argv[1])
Ms, Mq0 = [], []
for sc in [s for s in spec.scenarios if (s.mode or "position") == "position"]:
    arm = build_plant(spec, sc).arms[0]
    half = 0.5 * np.array([p.mass for p in sc.payloads])
    full = 2.0 * half
    for p in scenario_postures(spec, sc, 81):
        for w in (np.zeros_like(half), p.payload, full):
            Ms.append(arm.mass_matrix(p.q, w))
            Mq0.append(arm.mass_matrix(p.q, half))
print(len(Ms), "samples")


def best(diag):
    lo, hi = 1.0, 1e4
    sol = None
    for _ in range(40):
        b = np.sqrt(lo * hi)
        X = cp.Variable((3, 3), symmetric=True) if not diag else None
        if diag:
            v = cp.Variable(3)
            X = cp.diag(v)
        cons = [X >> 1e-6 * np.eye(3)]
        for M in Ms:
            cons += [M - X >> 0, b * X - M >> 0]
        pr = cp.Problem(cp.Minimize(0), cons)
        pr.solve(solver=cp.CLARABEL)
        if pr.status == "optimal":
            hi, sol = b, np.array(X.value)
        else:
            lo = b
        if hi / lo < 1.01:
            break
    return hi, sol


for diag in (True, False):
    b, X = best(diag)
    ev = [np.linalg.eigvals(np.linalg.solve(X, M)).real for M in Ms]
    print(
        "diagonal" if diag else "full constant",
        "spread",
        round(b, 2),
        "Mn=",
        np.round(X, 4).tolist(),
        "eig range",
        round(min(e.min() for e in ev), 3),
        round(max(e.max() for e in ev), 3),
    )
ev = [np.linalg.eigvals(np.linalg.solve(Mn, M)).real for Mn, M in zip(Mq0, Ms, strict=True)]
lo, hi = min(e.min() for e in ev), max(e.max() for e in ev)
print("M(q, mid payload): eig range", round(lo, 3), round(hi, 3), "spread", round(hi / lo, 2))
