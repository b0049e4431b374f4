"""The arm-level law's payload estimate is projected onto masses that leave its model an arm
(``payload_estimate.payload_mass_floor``): a drawn planar3 with lighter links drove it to the
mass matrix's singular point and the arm fell; projected, the same draw meets its requirements."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from seadesign.design.arm.collocated_controller import CollocatedController
from seadesign.design.arm.jets import mass_matrix
from seadesign.design.arm.payload_estimate import PAYLOAD_INERTIA_SHARE, floors
from seadesign.plants.nominal import nominal_arm
from seadesign.sim.actual_plant import build_plant
from seadesign.sim.simulate import simulate
from seadesign.sim.sweep_samples import sample_spec
from seadesign.spec.spec import load_spec

from .conftest import SPECS

#: planar3's draw (campaign seed 7) whose lighter links (elbow 1.42, wrist 0.93 kg of 1.5 and
#: 1.0) drove the unprojected estimate to -0.296 kg at 1.8 s: the arm fell at 2.5 s.
LIGHT_DRAW = 61


def test_the_floor_keeps_half_the_arms_inertia() -> None:
    """At the floor the model's mass matrix keeps ``PAYLOAD_INERTIA_SHARE`` of the nominal one
    in its worst direction; at twice the floor it is singular (to the postures sampled)."""
    import casadi as ca

    spec = load_spec(SPECS / "planar3.yaml")
    m_floor = floors(spec)[1]
    assert -0.2 < m_floor < -0.1
    q, w = ca.SX.sym("q", 3), ca.SX.sym("w")
    M = ca.Function("M", [q, w], [mass_matrix(nominal_arm(spec), q, w)])
    rng = np.random.default_rng(5)
    least = {1.0: np.inf, 2.0: np.inf}
    for qi in rng.uniform(-np.pi, np.pi, (400, 3)):
        M0 = np.array(M(qi, 0.0))
        for factor in (1.0, 2.0):
            Mf = np.array(M(qi, factor * m_floor))
            least[factor] = min(least[factor], scipy.linalg.eigh(Mf, M0, eigvals_only=True).min())
    assert least[1.0] >= PAYLOAD_INERTIA_SHARE - 1e-9
    assert least[2.0] < 0.05  # twice the floor: all but singular somewhere


def test_the_light_draw_stays_up() -> None:
    spec = sample_spec(load_spec(SPECS / "planar3.yaml"), 7, LIGHT_DRAW)
    sc = next(s for s in spec.scenarios if s.name == "regulation")
    ctrl = CollocatedController(spec)
    res = simulate(spec, sc, ctrl, build_plant(spec, sc))
    after = res.t >= res.settle_time
    assert np.isfinite(res.error).all()
    assert np.abs(res.error[after]).max() < 0.01
    m = res.internals["payload_estimate"][:, 0]
    assert m.min() >= floors(spec)[1] - 1e-12
