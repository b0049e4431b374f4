"""synth --adjust (issue 22): the family it searches, the constraints a design must meet, the
refusals that name the way out, and the specs the issue names (``tests/specs/``)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from seadesign.design.acceptance import evaluate, judge
from seadesign.design.adjustment import robust_design
from seadesign.design.document import document, dumps
from seadesign.design.family import Point, at, ceiling, changes, origin
from seadesign.design.model import models_of
from seadesign.design.pipeline import NOISE_SIGMAS, design_joint, discretise
from seadesign.design.running_bench import position_bench
from seadesign.design.saturation import torque_limit_certificate
from seadesign.errors import EXIT_BAD_INPUT, EXIT_DESIGN_FAILED, DesignError, SpecError
from seadesign.spec.spec import Spec, load_spec, validate_spec

from .test_cli import flat, invoke

HERE = Path(__file__).resolve().parent / "specs"
ANKLE = HERE / "ankle_torque_limited.yaml"
FAST_OBSERVER = HERE / "observer_beyond_sample_time.yaml"
HOPELESS = HERE / "stiff_light_motor.yaml"


def verify_running(d: Any) -> list[Any]:
    """verify's ``sampled[...]`` and ``running[...]`` checks on a design, in process, from the
    design document as synth writes it."""
    from seadesign.embedded.codegen.load import discrete_joints
    from seadesign.verification.check import Session
    from seadesign.verification.running_checks import check_running, check_sampled

    doc = json.loads(dumps(document(d)))
    spec = validate_spec(doc["spec"], "design.json", doc.get("robot_urdf"))
    session = Session(spec)
    out = []
    for i, joint in enumerate(discrete_joints(doc)):
        out += [check_sampled(doc, i, session, joint), check_running(i, session, joint, spec.name)]
    return out


def quiet_design(spec: Spec, policy: str) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robust_design(spec, policy)


# --------------------------------------------------------------------------------------------
# The torque-limited ankle: the common scale held the sampled loop but saturated on noise
# --------------------------------------------------------------------------------------------


def test_the_torque_limited_ankle_is_adjusted_to_a_design_verify_passes() -> None:
    spec = load_spec(ANKLE)
    with pytest.raises(DesignError) as info:
        quiet_design(spec, "refuse")
    refusal = str(info.value)
    assert "the loop that runs is not stable with margin" in refusal
    assert "`synth --adjust` would write design.max_natural_frequency" in refusal
    assert "make it faster" not in refusal
    d = quiet_design(spec, "adjust")
    jd = d.joints[0]
    # What the refusal said --adjust would write is what it writes.
    w = d.spec.joints[0].design.max_natural_frequency
    assert f"design.max_natural_frequency {w:g} rad/s (was 300)" in refusal
    assert f"design.max_natural_frequency {w:g} rad/s (was 300)" in jd.adjustment
    assert "bound by" in jd.adjustment
    v = judge(jd)
    assert v.accepted, v.detail
    assert NOISE_SIGMAS * jd.torque_noise <= 60.0
    checks = verify_running(d)
    assert all(c.passed for c in checks), [(c.name, c.detail) for c in checks if not c.passed]
    # Slowing only: every value the family owns at most the spec's.
    before, after = spec.joints[0], d.spec.joints[0]
    assert after.design.max_natural_frequency < before.design.max_natural_frequency
    assert max(abs(p) for p in after.observer.poles) <= max(abs(p) for p in before.observer.poles)
    assert after.design.decay_rate <= before.design.decay_rate


def test_synth_adjust_on_the_ankle_from_the_command_line(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", ANKLE, "-o", out, "--no-report", "--adjust")
    assert result.exit_code == 0, result.stderr
    text = flat(result.stderr)
    assert "note: joint ankle: adjusted for the loop that runs" in text
    assert "noise" not in text.split("bound by")[0]  # no noise warning: it is within the limit
    assert "warning" not in text
    v = invoke("verify", out / "design.json")
    assert v.exit_code == 0, v.stdout


# --------------------------------------------------------------------------------------------
# The sample-time rule: bad input for check and plain synth, resolved by --adjust
# --------------------------------------------------------------------------------------------


def test_an_observer_beyond_the_sample_time_is_refused_by_check_and_plain_synth() -> None:
    spec = load_spec(FAST_OBSERVER)  # a command's read: the problem is kept for the design
    assert [p.path for p in spec.rate_problems] == ["joints[0].observer.bandwidth"]
    with pytest.raises(SpecError) as strict:
        load_spec(FAST_OBSERVER, defer_rates=False)
    assert "a slower pole <= 250 rad/s" in str(strict.value)
    with pytest.raises(SpecError) as checked:
        models_of(spec)  # what check and every design go through
    assert checked.value.exit_code == EXIT_BAD_INPUT
    with pytest.raises(SpecError) as info:
        quiet_design(spec, "refuse")
    err = info.value
    assert err.exit_code == EXIT_BAD_INPUT
    assert err.problems[0].path == "joints[0].observer.bandwidth"
    assert "cannot support the observer pole at 457 rad/s" in str(err)
    assert "`synth --adjust` would write" in str(err)
    with pytest.raises(SpecError):
        quiet_design(spec, "fragile")


def test_adjust_brings_the_observer_within_the_sample_time_and_designs() -> None:
    spec = load_spec(FAST_OBSERVER)
    d = quiet_design(spec, "adjust")
    jd = d.joints[0]
    g = max(abs(p) for p in d.spec.joints[0].observer.poles)
    assert g * spec.sample_time <= 0.5
    assert d.spec.rate_problems == ()
    assert "observer.bandwidth" in jd.adjustment and "(was 457)" in jd.adjustment
    assert judge(jd).accepted
    # The written spec validates strictly (nothing deferred) and designs the same joint.
    again = validate_spec(d.spec.data, "adjusted.yaml")
    assert again.joints[0] == d.spec.joints[0]
    assert all(c.passed for c in verify_running(d))


def test_a_spec_with_the_rate_problem_and_bad_values_reports_both_at_once() -> None:
    data = yaml.safe_load(FAST_OBSERVER.read_text())
    data["joints"][0]["nominal"]["stiffness"] = -1.0
    with pytest.raises(SpecError) as info:
        validate_spec(data, "both.yaml", defer_rates=True)
    assert sorted(p.path for p in info.value.problems) == [
        "joints[0].nominal.stiffness",
        "joints[0].observer.bandwidth",
    ]


# --------------------------------------------------------------------------------------------
# Nothing in the family holds: a design failure with its cause, never bad input
# --------------------------------------------------------------------------------------------


def test_a_problem_of_the_adjusted_region_is_a_design_failure_not_bad_input() -> None:
    spec = load_spec(HOPELESS)
    models_of(spec)  # the spec's own values are well posed
    with pytest.raises(DesignError) as info:
        quiet_design(spec, "adjust")
    err = info.value
    assert err.exit_code == EXIT_DESIGN_FAILED
    assert "no design in --adjust's family holds" in err.message
    assert "the closest" in err.diagnosis and "fails" in err.diagnosis
    with pytest.raises(DesignError) as plain:
        quiet_design(spec, "refuse")
    assert "`synth --adjust` finds no design either" in plain.value.diagnosis


def test_the_command_line_exit_codes_of_a_hopeless_spec(tmp_path: Path) -> None:
    adjusted = invoke("synth", HOPELESS, "-o", tmp_path / "a", "--no-report", "--adjust")
    assert adjusted.exit_code == 1, adjusted.stderr
    assert "no design in --adjust's family holds" in flat(adjusted.stderr)
    assert not (tmp_path / "a").exists()


# --------------------------------------------------------------------------------------------
# The family and its constraints
# --------------------------------------------------------------------------------------------


def test_a_member_of_the_family_changes_only_what_it_moves() -> None:
    spec = load_spec(ANKLE)
    j = spec.joints[0]
    same, none = at(spec, 0, origin(j))
    assert none == () and same.joints[0] == j
    p = Point(123.456, 0.5, 10.0, 0.7)
    out, what = at(spec, 0, p)
    k = out.joints[0]
    assert k.design.max_natural_frequency == 123.0  # rounded down to 3 digits
    assert k.observer.bandwidth == 100.0
    assert k.design.decay_rate == 10.0 and k.design.min_damping == 0.7
    # The default min_decay_rate (half the decay rate) follows, and is listed.
    assert k.implementation.min_decay_rate == 5.0
    fields = [c.field for c in what]
    assert fields == [
        "design.max_natural_frequency",
        "observer.bandwidth",
        "design.decay_rate",
        "implementation.min_decay_rate (default: half the decay rate)",
    ]
    assert str(what[0]) == "design.max_natural_frequency 123 rad/s (was 300)"
    assert changes(j, k) == what


def test_explicit_observer_poles_scale_together() -> None:
    data = yaml.safe_load(ANKLE.read_text())
    data["joints"][0]["observer"] = {"poles": [-150.0, {"re": -120.0, "im": 90.0}]}
    spec = validate_spec(data, "poles.yaml")
    out, what = at(spec, 0, dataclasses.replace(origin(spec.joints[0]), observer_scale=0.5))
    poles = sorted(out.joints[0].observer.poles, key=lambda z: (z.real, z.imag))
    assert poles == [complex(-75.0, 0.0), complex(-60.0, -45.0), complex(-60.0, 45.0)]
    assert [c.field for c in what] == ["observer.poles (the fastest)"]


#: The bench's 32-bit quantum (1.5e-9 rad) is all that differs; a limit cycle amplifies it.
EXACT, LIMIT_CYCLE = 1e-6, 1e-3


@pytest.mark.parametrize(
    ("point", "limit", "rel"),
    [
        pytest.param(Point(20.0, 0.2, 5.0, 0.7), math.inf, EXACT, id="slow-no-limit"),
        pytest.param(Point(95.0, 0.3165, 20.0, 0.7), 60.0, LIMIT_CYCLE, id="limit-cycle"),
        pytest.param(Point(69.0, 0.4795, 20.0, 0.7), 60.0, EXACT, id="saturates-recovers"),
    ],
)
def test_the_bench_prediction_is_the_bench(point: Point, limit: float, rel: float) -> None:
    """The running bench's position run predicted on the sampled loop with the torque clipped
    equals the bench's run of the same controller (encoders of 32 bits: no quantisation, at
    the certificate's worst corner and delay) at the ends of the phases: a slow loop's error
    at 1 Hz, a loop the 60 N m limit sends into a limit cycle, and one that comes back."""
    from seadesign.design.controller import ProposedController
    from seadesign.design.running_bench import position_references, settled_windows
    from seadesign.design.sampled import LinearSEA
    from seadesign.sim import bench

    spec = load_spec(ANKLE)
    jd = design_joint(at(spec, 0, point)[0], 0)
    cert = jd.sampled
    assert cert is not None and cert.holds
    impl = dataclasses.replace(jd.spec.implementation, encoder_bits=32)
    dj = discretise(jd, spec.sample_time, limit)
    predicted = position_bench(dj, cert.worst_parameters, cert.worst_delay, impl)
    t, R, ends = position_references(spec.sample_time, impl)
    run = bench.run(
        ProposedController([dj]),
        LinearSEA.free(cert.worst_parameters),
        impl,
        cert.worst_delay,
        spec.sample_time,
        R,
        np.eye(4)[2],
    )
    e = R[:, 0] - run.output
    measured = max(float(np.max(np.abs(e[w]))) for w in settled_windows(t, ends, impl))
    assert predicted.settled_error == pytest.approx(measured, rel=rel, abs=1e-9)
    saturated = float(np.mean(np.abs(run.u) >= limit))
    assert predicted.saturated == pytest.approx(saturated, abs=1e-3)
    assert predicted.noise < 1e-6  # 32-bit encoders


def test_the_disturbance_bounds_factor_a_coverage_refusal_names_is_exact() -> None:
    """The invariant-ellipsoid LMIs are homogeneous in the disturbance map: bounds scaled by f
    scale the feedback torque in the ellipsoid by f with the same gain."""
    data: dict[str, Any] = yaml.safe_load(ANKLE.read_text())
    spec = validate_spec(data, "a.yaml")
    p = Point(60.0, 0.4, 20.0, 0.7)
    a = design_joint(at(spec, 0, p)[0], 0)
    scaled = copy.deepcopy(data)
    scaled["joints"][0]["disturbance_bounds"] = {"matched": 125.0, "mismatched": 125.0}
    b = design_joint(at(validate_spec(scaled, "b.yaml"), 0, p)[0], 0)

    def torque(jd: Any) -> float:
        s = jd.synthesis
        return torque_limit_certificate(
            s.K, s.P, s.X, jd.model.flat_output_gain, s.output, 60.0
        ).invariant_set_torque

    assert np.allclose(a.synthesis.K, b.synthesis.K, rtol=1e-6)
    assert torque(b) == pytest.approx(0.25 * torque(a), rel=1e-6)


def test_plain_synth_refuses_a_design_that_saturates_on_noise() -> None:
    """The ankle at what the common scale of region and observer chose before (98.4 / 65.6
    rad/s): its sampled loop holds, but its encoders' noise torque is over the 60 N m limit
    (3 sigma). It is refused without --adjust, naming the bits and the limit that would hold
    it."""
    spec = load_spec(ANKLE)
    top = ceiling(spec, 0)
    p = dataclasses.replace(top, max_natural_frequency=98.4, observer_scale=0.328)
    member = at(spec, 0, p)[0]
    v = evaluate(member, 0)
    assert v.constraint == "noise"
    assert v.design is not None and v.design.sampled is not None and v.design.sampled.holds
    assert NOISE_SIGMAS * v.design.torque_noise > 60.0
    with pytest.raises(DesignError) as info:
        quiet_design(member, "refuse")
    text = info.value.diagnosis
    assert "it would hold with 24-bit encoders" in text
    assert "torque_limit >=" in text
    fragile = quiet_design(member, "fragile").joints[0]
    assert fragile.fragile
