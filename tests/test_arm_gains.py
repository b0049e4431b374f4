"""The arm-level gains synth designs (``design.arm.gains``): the eigenvalue sensitivities the
search steps on, the design on planar3 with only ``{mode: collocated, min_damping: 0.1}``
re-checked through the controller the simulations run, gains the spec gives kept, and a
requirement no gains meet refused with what to relax."""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np
import pytest

from seadesign.spec.spec import Spec, validate_spec
from tests.conftest import spec_data

#: Relative agreement of the analytic damping gradient with central differences (the LP's
#: forward-difference step is 1e-6; central differences at 1e-5 agree to ~1e-6 on a simple mode).
GRADIENT_TOL = 1e-3


def _reduced(**control: Any) -> Spec:
    data = spec_data("planar3")
    data["robot"]["control"] = {"mode": "collocated", "min_damping": 0.1, **control}
    return validate_spec(data)


def test_damping_gradient_matches_differences() -> None:
    """``loop_modes``' gradient (left/right eigenvectors) against central differences of the
    least damping ratio, on one loop of planar3's bank."""
    from seadesign.design.arm.gain_models import ParametricLaw, least_damping, model_bank
    from seadesign.design.arm.gain_search import loop_modes
    from seadesign.design.arm.gain_space import Space
    from seadesign.design.arm.law import LawParts
    from seadesign.spec.arm_control import ArmControl

    spec = _reduced()
    given = ArmControl.of(spec.data)
    law = ParametricLaw(spec, given, given.free, LawParts(True, True, True))
    bank = model_bank(spec, law)
    m = bank[len(bank) // 3]
    space = Space(given.free, (25.0, 700.0), 0.5)
    u = np.random.default_rng(3).uniform(0.2, 0.8, len(given.free))
    modes = loop_modes(spec, law, m, space.theta, u)
    i = int(np.argmin(modes.damping))
    assert modes.damping[i] == pytest.approx(least_damping(spec, law, m, space.theta(u)), abs=1e-12)
    h = 1e-5
    for j in range(u.size):
        e = np.zeros_like(u)
        e[j] = h
        fd = (
            least_damping(spec, law, m, space.theta(u + e))
            - least_damping(spec, law, m, space.theta(u - e))
        ) / (2 * h)
        assert modes.gradient[i, j] == pytest.approx(fd, rel=GRADIENT_TOL, abs=1e-6), j


@pytest.mark.slow
def test_planar3_gains_designed_and_rechecked() -> None:
    """All eight gains designed: the bank's nominal loops at min_damping, and (independently)
    the sampled scan of the controller the simulations run, over every posture of the
    tracking scenario; the corners' shortfall is a warning, not hidden."""
    from seadesign.design.arm.gains import collocated_control, designed_spec, gain_design
    from seadesign.design.arm.postures import scenario_postures
    from seadesign.design.arm.sampled_scan import linear_controller, sampled_scan
    from seadesign.sim.actual_plant import build_plant
    from seadesign.sim.runs import Designs
    from seadesign.spec.arm_control import DESIGNED

    spec = _reduced()
    g = gain_design(spec)
    assert g.designed == DESIGNED and g.least_damping >= 0.1
    assert g.corner_damping is not None and g.corner_damping > 0.0
    assert all("corners" in w for w in g.warnings) == (g.corner_damping < 0.1)
    assert g.payload_error is not None and g.payload_error[1] < g.payload_error[0]
    control = collocated_control(spec)
    assert all(getattr(control, k) == g.settings[k] for k in DESIGNED)
    full = designed_spec(spec)
    sc = next(s for s in full.scenarios if s.name == "tracking")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Designs(full).for_scenario(sc)
    arm = build_plant(d.spec, sc).arms[0]
    law = linear_controller(d.spec, d, "arm-collocated", sc)
    res = sampled_scan(d.spec, law, arm, scenario_postures(d.spec, sc))
    assert res.stable and res.least_damped.damping >= 0.1, res.summary()


def test_given_gains_stay_fixed() -> None:
    """Only the gains the spec leaves out are free; a fully given control designs nothing."""
    from seadesign.design.arm.gains import collocated_control
    from seadesign.spec.arm_control import DESIGNED, ArmControl
    from seadesign.spec.spec import load_spec
    from tests.conftest import SPECS

    spec = load_spec(SPECS / "planar3.yaml")
    assert ArmControl.of(spec.data).free == ()
    c = collocated_control(spec)
    assert (c.damping, c.lag_stiffness, c.rayleigh_alpha) == (0.69, 1.3, 24.5)
    partial = _reduced(damping=0.69, lag_frequency=2.05)
    free = ArmControl.of(partial.data).free
    assert free == tuple(k for k in DESIGNED if k not in ("damping", "lag_frequency"))


@pytest.mark.slow
def test_unreachable_damping_refused_with_a_way_out(tmp_path: Any) -> None:
    """min_damping 0.5 on planar3: synth exits 1, names robot.control and what to relax, and
    prints no traceback."""
    import yaml
    from typer.testing import CliRunner

    from seadesign.cli.main import app

    data = spec_data("planar3")
    data["robot"]["control"] = {"mode": "collocated", "min_damping": 0.5}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(app, ["synth", str(path), "-o", str(tmp_path / "d"), "--no-report"])
    assert res.exit_code == 1, res.output
    assert "robot.control: no gains of the collocated family" in res.output
    assert "diagnosis:" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "d" / "design.json").exists()


def test_the_gain_record_holds_no_wall_time() -> None:
    """design.json is the same bytes for the same spec: the designed gains' record leaves the
    design's wall time out, and reads back without it."""
    from seadesign.design.arm.gains import GainDesign

    fields = {f.name: None for f in dataclasses.fields(GainDesign) if f.name != "seconds"}
    g = GainDesign(**fields, seconds=12.5)
    doc = g.document()
    assert "seconds" not in doc
    assert GainDesign(**doc).document() == doc
