"""``seadesign verify`` passes on good designs and catches what it must catch."""

from __future__ import annotations

import copy
import json
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from seadesign.cli.main import app
from seadesign.embedded.codegen.emit import render
from seadesign.embedded.codegen.load import discrete_joints
from seadesign.spec.spec import validate_spec
from seadesign.verification.code_checks import check_back_to_back, trajectory
from seadesign.verification.design_checks import check_certificate, check_law

from .conftest import SPECS

pytestmark = pytest.mark.filterwarnings("ignore")


@pytest.fixture(scope="module")
def doc(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("v")
    res = CliRunner().invoke(
        app, ["synth", str(SPECS / "bench_force.yaml"), "-o", str(out), "--no-report"]
    )
    assert res.exit_code == 0
    d: dict[str, Any] = json.loads((out / "design.json").read_text())
    d["_path"] = str(out / "design.json")
    return d


def test_verify_passes_with_junit_and_json(doc: dict[str, Any], tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app,
        [
            "verify",
            doc["_path"],
            "--junit",
            str(tmp_path / "v.xml"),
            "--json",
            str(tmp_path / "v.json"),
        ],
    )
    assert res.exit_code == 0, res.stdout + res.stderr
    report = json.loads((tmp_path / "v.json").read_text())
    assert report["passed"] and len(report["checks"]) >= 8
    xml = (tmp_path / "v.xml").read_text()
    assert "<testsuite" in xml and 'failures="0"' in xml


def _spec(doc: dict[str, Any]) -> Any:
    return validate_spec(doc["spec"], "", doc.get("robot_urdf"))


def test_flipped_sign_in_K_fails_the_certificate(doc: dict[str, Any]) -> None:
    bad = copy.deepcopy(doc)
    bad["joints"][0]["K"][0] *= -1
    c = check_certificate(bad, 0, _spec(bad))
    assert not c.passed and "LMI" in c.detail
    assert not check_law(bad, 0, bad["sample_time"]).passed  # Fx = -K T no longer holds


def test_wrong_observer_gain_fails_the_law_check(doc: dict[str, Any]) -> None:
    bad = copy.deepcopy(doc)
    bad["joints"][1]["observer_gains"][1] *= 1.01
    c = check_law(bad, 1, bad["sample_time"])
    assert not c.passed and "observer" in c.detail


def test_edited_discrete_gain_fails_the_law_check(doc: dict[str, Any]) -> None:
    bad = copy.deepcopy(doc)
    bad["joints"][0]["discrete"]["Fd"][3] *= 1.001
    assert not check_law(bad, 0, bad["sample_time"]).passed


def test_hand_edited_design_fails_through_the_cli(doc: dict[str, Any], tmp_path: Path) -> None:
    bad = copy.deepcopy(doc)
    bad.pop("_path")
    bad["joints"][0]["K"][2] *= 3.0
    path = tmp_path / "design.json"
    path.write_text(json.dumps(bad))
    res = CliRunner().invoke(app, ["verify", str(path)])
    assert res.exit_code == 1 and "certificate[torque_axis]" in res.stderr


def _mutated_back_to_back(doc: dict[str, Any], mutate: Any) -> Any:
    spec = _spec(doc)
    joints = discrete_joints(doc)
    _, c = render(spec.name, joints, "float64", "x", "x")
    mutated = mutate(c)
    assert mutated != c
    Y, R = trajectory(spec, len(joints))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return check_back_to_back(spec.name, joints, spec, "float64", Y[:400], R[:400], mutated)


def _in_step(edit: Any, at: str = "_step(") -> Any:
    """Apply ``edit`` to the code from the first step function on (not to the tables or the
    first reset); ``at``: from that function on instead (``_k0_step(``: kernel 0's step, after
    a shared observer function)."""

    def apply(c: str) -> str:
        head, body = c.split(at, 1)
        return head + at + edit(body)

    return apply


def _in_tables(edit: Any) -> Any:
    """Apply ``edit`` to the coefficient tables only."""

    def apply(c: str) -> str:
        head, body = c.split("/* Kernel ", 1)
        return edit(head) + "/* Kernel " + body

    return apply


def _skip_last_state(b: str) -> str:
    """Off by one: the kernel's state update leaves the last observer state behind (the loop
    over the mismatched channel's rows, which writes the new states in place, stops a row
    early)."""
    return re.sub(
        r"k < (\d+)(; \+\+k\) \{\n[^\n]*\n\s*j->z\[3 \+ k\] =)",
        lambda m: f"k < {int(m[1]) - 1}{m[2]}",
        b,
        count=1,
    )


def _flip_law(b: str) -> str:
    return re.sub(r"raw = (-?)", lambda m: "raw = " + ("" if m[1] else "-"), b, count=1)


@pytest.mark.parametrize(
    "mutate",
    [
        pytest.param(
            _in_step(_skip_last_state),
            id="off-by-one-state-update",
        ),
        pytest.param(
            _in_tables(lambda b: re.sub(r"(\d\.\d{4})\d{3,}", r"\1", b, count=1)),
            id="truncated-literal",
        ),
        pytest.param(  # one-joint loop kernels print the coefficients read outside loops
            _in_step(lambda b: re.sub(r"(\d\.\d{4})\d{3,}", r"\1", b, count=1), "_k0_step("),
            id="truncated-literal-in-kernel",
        ),
        pytest.param(_in_step(_flip_law), id="flipped-sign-in-law"),
    ],
)
def test_mutated_code_fails_back_to_back(doc: dict[str, Any], mutate: Any) -> None:
    c = _mutated_back_to_back(doc, mutate)
    assert not c.passed, c.detail


def test_unmutated_code_passes_back_to_back(doc: dict[str, Any]) -> None:
    assert _mutated_back_to_back(doc, lambda c: c + "\n").passed


def test_verify_refuses_bad_input(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text("{not json")
    res = CliRunner().invoke(app, ["verify", str(p)])
    assert res.exit_code == 2 and "not valid JSON" in res.stderr
    np.testing.assert_equal(1, 1)


def test_pil_on_emulated_cortex_m4_is_bit_identical(doc: dict[str, Any], tmp_path: Path) -> None:
    from seadesign.embedded.pil.run import available, run_pil

    if not available():
        pytest.skip("no Cortex-M toolchain / QEMU (scripts/setup.sh installs them)")
    from seadesign.embedded.codegen.program import ProgramController

    spec = _spec(doc)
    joints = discrete_joints(doc)
    Y, R = trajectory(spec, len(joints))
    Y, R = Y[:300], R[:300]
    h, c = render(spec.name, joints, "float32", "x", "x")
    res = run_pil(spec.name, h, c, Y, R, tmp_path)
    prog = ProgramController(joints, "float32")
    prog.reset(Y[0])
    Up = np.array([prog.step(Y[k], R[k]) for k in range(Y.shape[0])]).astype(np.float32)
    assert np.array_equal(res.u, Up)
    assert res.text_bytes > 0
    # The state is what the header declares: per joint z[6], g[ng], xp[4], rp[5], dp[6], up
    # (floats) and two int32 flags.
    ng = max([j.n_generator for j in joints] + [1])
    assert res.state_bytes == len(joints) * (4 * (6 + ng + 4 + 5 + 6 + 1) + 8)
    # Instructions per step are counted exactly (a QEMU plugin): the same on a second run.
    assert res.instructions_per_step is not None and res.instructions_per_step > 50
    again = run_pil(spec.name, h, c, Y, R, tmp_path / "again")
    assert again.instructions_per_step == res.instructions_per_step


#: Flash and work per joint on the Cortex-M4F the exported controller is laid out for
#: (``emit.FLASH_BUDGET_PER_JOINT``; README): also for a joint whose kernel nothing shares.
FLASH_PER_JOINT = 1024
INSTRUCTIONS_PER_JOINT = 400


def _single_joint_spec(kind: str, tmp_path: Path) -> Path:
    """A bundled single-joint spec, or a spec of bench_force's force joint alone."""
    if kind != "force_alone":
        return SPECS / f"{kind}.yaml"
    import yaml

    data = yaml.safe_load((SPECS / "bench_force.yaml").read_text())
    data["name"], data["joints"] = "force_alone", data["joints"][:1]
    path = tmp_path / "force_alone.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("kind", "mode"),
    [("bench_sea", "position"), ("bench_scenarios", "position"), ("force_alone", "force")],
)
def test_single_joint_controller_fits_the_flash_budget_on_cortex_m4(
    kind: str, mode: str, tmp_path: Path
) -> None:
    """One joint, so its kernel is printed as loops over its table (straight-line code no other
    joint shares: 1.1-1.3 KiB): a position joint, one with a torque limit (the clip), and a force
    joint (the generator, the most terms) must each fit 1 KiB of flash, stay within 400
    instructions per step and equal the interpreted program bit for bit on the M4."""
    from seadesign.embedded.pil.run import available, run_pil

    if not available():
        pytest.skip("no Cortex-M toolchain / QEMU (scripts/setup.sh installs them)")
    from seadesign.embedded.codegen.emit import FLASH_BUDGET_PER_JOINT
    from seadesign.embedded.codegen.program import ProgramController

    assert FLASH_BUDGET_PER_JOINT == FLASH_PER_JOINT
    spec_path = _single_joint_spec(kind, tmp_path)
    res = CliRunner().invoke(
        app, ["synth", str(spec_path), "-o", str(tmp_path / "d"), "--no-report"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "d" / "design.json").read_text())
    spec = _spec(doc)
    joints = discrete_joints(doc)
    assert len(joints) == 1
    Y, R = trajectory(spec, 1)
    Y, R = Y[:300], R[:300]
    h, c = render(spec.name, joints, "float32", "x", "x")
    assert f"({mode}, loops)" in c
    pil = run_pil(spec.name, h, c, Y, R, tmp_path / "pil")
    prog = ProgramController(joints, "float32")
    prog.reset(Y[0])
    Up = np.array([prog.step(Y[k], R[k]) for k in range(Y.shape[0])]).astype(np.float32)
    assert np.array_equal(pil.u.view(np.uint32), Up.view(np.uint32))
    assert 0 < pil.text_bytes <= FLASH_PER_JOINT, pil.text_bytes
    assert pil.instructions_per_step is not None
    assert pil.instructions_per_step <= INSTRUCTIONS_PER_JOINT, pil.instructions_per_step


def test_requirements_are_checked_and_can_fail(tmp_path: Path) -> None:
    import yaml

    data = yaml.safe_load((SPECS / "bench_scenarios.yaml").read_text())
    data["scenarios"] = [data["scenarios"][1]]  # tracking
    data["scenarios"][0]["requirements"] = [{"joint": "joint1", "rms_error": 1e-9}]
    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump(data))
    res = CliRunner().invoke(app, ["verify", str(spec)])
    assert res.exit_code == 1 and "requirements[tracking]" in res.stderr
    data["scenarios"][0]["requirements"] = [{"joint": "nope", "rms_error": 1.0}]
    spec.write_text(yaml.safe_dump(data))
    bad = CliRunner().invoke(app, ["verify", str(spec)])
    assert bad.exit_code == 2 and "unknown joint 'nope'" in bad.stderr


@pytest.mark.slow
def test_verify_passes_on_the_stiff_arm(tmp_path: Path) -> None:
    """The whole gate on a coupled 3-link arm where the decentralised design holds: the
    closed-loop SIL of the compiled controller with both payloads meets the requirements."""
    out = tmp_path / "v.json"
    res = CliRunner().invoke(app, ["verify", str(SPECS / "planar3_stiff.yaml"), "--json", str(out)])
    assert res.exit_code == 0, res.stdout + res.stderr
    checks = {c["name"]: c for c in json.loads(out.read_text())["checks"]}
    for sc in ("regulation", "tracking"):
        assert checks[f"coupled[{sc}]"]["passed"] and checks[f"coupled[{sc}]"]["value"] < 0
        assert checks[f"closed_loop[{sc}]"]["passed"]
        assert checks[f"requirements[{sc}]"]["passed"]


@pytest.mark.slow
def test_verify_passes_on_the_papers_arm(tmp_path: Path) -> None:
    """planar3 with its SEA springs, both payloads and both balls: every check, the arm-level
    laws' coupled certificates and their exported C in the loop on all four scenarios included
    (the compiled arm law, and the contact-force law around the force-mode joints' C)."""
    out = tmp_path / "v.json"
    res = CliRunner().invoke(app, ["verify", str(SPECS / "planar3.yaml"), "--json", str(out)])
    assert res.exit_code == 0, res.stdout + res.stderr
    checks = {c["name"]: c for c in json.loads(out.read_text())["checks"]}
    for sc in ("regulation", "tracking", "force_soft", "force_stiff"):
        assert checks[f"coupled[{sc}]"]["passed"] and checks[f"coupled[{sc}]"]["value"] < 0
        assert checks[f"closed_loop[{sc}]"]["passed"]
    for name in ("back_to_back[arm/float64]", "closed_loop[arm/float32]", "sanitizers[arm]"):
        assert checks[name]["passed"]
    for sc in ("regulation", "tracking"):  # the arm-level law along its motions (measured 6.1,
        moving = checks[f"moving[{sc}]"]  # 5.8 1/s: the first step's transient)
        assert moving["passed"] and moving["value"] <= moving["limit"]
    assert (
        checks["requirements[regulation]"]["passed"] and checks["requirements[tracking]"]["passed"]
    )


def test_stack_depth_adds_the_kernel_frame_to_the_entry_point(tmp_path: Path) -> None:
    from seadesign.embedded.pil.run import _stack_depth

    su = tmp_path / "arm.su"
    su.write_text(
        "arm.c:45:13:arm_k0_reset\t8\tstatic\n"
        "arm.c:63:12:arm_k0_step\t56\tstatic\n"
        "arm.c:80:12:arm_k1_step\t72\tstatic\n"
        "arm.c:100:6:arm_reset\t16\tstatic\n"
        "arm.c:107:5:arm_step\t40\tstatic\n"
    )
    assert _stack_depth("arm", su) == 40 + 72
    assert _stack_depth("arm", tmp_path / "missing.su") == 0


@pytest.fixture(scope="module")
def limited_doc(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A design whose joint has a torque limit (bench_scenarios: 300 N m)."""
    out = tmp_path_factory.mktemp("lim")
    spec = SPECS / "bench_scenarios.yaml"
    res = CliRunner().invoke(app, ["synth", str(spec), "-o", str(out), "--no-report"])
    assert res.exit_code == 0
    return dict(json.loads((out / "design.json").read_text()))


def _wrong_limit_entry(b: str) -> str:
    """The clip reads the table entry before the limit (an off-by-one in the table index)."""
    return re.sub(r"raw > c\[(\d+)\]", lambda m: f"raw > c[{int(m[1]) - 1}]", b, count=1)


def test_a_wrong_clip_is_caught_by_the_saturating_replay(limited_doc: dict[str, Any]) -> None:
    """The unsaturated replay never clips; the saturating one must, and a clip against the
    wrong table entry (or none at all) differs from the program."""
    spec = _spec(limited_doc)
    joints = discrete_joints(limited_doc)
    Y, R = trajectory(spec, len(joints))
    Y, R = Y[:400], R[:400]
    _, c = render(spec.name, joints, "float64", "x", "x")
    good = check_back_to_back(spec.name, joints, spec, "float64", Y, R, c)
    assert good.passed and "(400 clipped)" in good.detail, good.detail
    for mutate in (_wrong_limit_entry, lambda b: b.replace("raw > c[", "raw > 1e300 + c[", 1)):
        bad = mutate(c)
        assert bad != c
        chk = check_back_to_back(spec.name, joints, spec, "float64", Y, R, bad)
        assert not chk.passed, chk.detail


def test_loop_that_runs_is_checked_for_a_spec_without_scenarios(
    doc: dict[str, Any], tmp_path: Path
) -> None:
    """bench_force has no scenarios: the sampled loop and the compiled controller's default
    bench run are checked all the same, per joint (position: step and sine; force: stepped
    sines against a rigid environment, with the tracking bandwidth)."""
    res = CliRunner().invoke(app, ["verify", doc["_path"], "--json", str(tmp_path / "v.json")])
    assert res.exit_code == 0, res.stdout + res.stderr
    checks = {c["name"]: c for c in json.loads((tmp_path / "v.json").read_text())["checks"]}
    for joint in ("torque_axis", "position_axis"):
        assert checks[f"sampled[{joint}]"]["passed"]
        assert checks[f"sampled[{joint}]"]["value"] < checks[f"sampled[{joint}]"]["limit"]
        assert checks[f"running[{joint}]"]["passed"], checks[f"running[{joint}]"]["detail"]
    force = checks["running[torque_axis]"]["detail"]
    assert "force tracking bandwidth" in force and "Hz predicted" in force
    assert checks["running[torque_axis]"]["value"] <= 1.0  # dB from the sampled loop's prediction
    bw = doc["joints"][0]["sampled_loop"]["force_tracking_bandwidth_hz"]
    assert 20.0 < bw < 1000.0, bw  # nominal actuator, longest delay


def test_larger_gains_fail_the_sampled_check(doc: dict[str, Any], tmp_path: Path) -> None:
    """A design hand-edited to 3x the feedback gain (law and discrete matrices alike, so that
    only the loop's dynamics give it away) fails sampled[...]."""
    edited = copy.deepcopy(doc)
    edited.pop("_path")
    j = edited["joints"][1]  # position_axis
    for block in (j["control_law"], j["discrete"]):
        for key in ("Fx", "Fr", "Fd"):
            block[key] = [3.0 * v for v in block[key]]
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(edited))
    res = CliRunner().invoke(app, ["verify", str(path), "--json", str(tmp_path / "v.json")])
    assert res.exit_code == 1
    checks = {c["name"]: c for c in json.loads((tmp_path / "v.json").read_text())["checks"]}
    assert not checks["sampled[position_axis]"]["passed"]
    assert checks["sampled[torque_axis]"]["passed"]


def _force_mode_planar3(tmp_path: Path) -> dict[str, Any]:
    """planar3's design: its joints are declared in force mode (the position scenarios say
    position)."""
    out = tmp_path / "d"
    spec = SPECS / "planar3.yaml"
    res = CliRunner().invoke(app, ["synth", str(spec), "-o", str(out), "--no-report"])
    assert res.exit_code == 0, res.stdout + res.stderr
    d: dict[str, Any] = json.loads((out / "design.json").read_text())
    return d


@pytest.mark.slow
def test_force_bench_stays_within_the_torque_limit(tmp_path: Path) -> None:
    """The force bench is what the sampled loop predicts only while the drive does not clip:
    planar3's force-mode joints (150 / 80 / 40 N m) were 12 / 17 / 21 dB off when 10 N m sines
    against the locked link asked for up to J w^2 / k times that (340 N m at 40 Hz on the
    shoulder) and each frequency switched at an arbitrary phase (a 6.9 N m step of the wrist's
    reference, which its clipped loop did not leave). Sized and faded sines agree."""
    from seadesign.verification.check import Session
    from seadesign.verification.running_checks import check_running

    d = _force_mode_planar3(tmp_path)
    spec = validate_spec(d["spec"], "design.json", d.get("robot_urdf"))
    session = Session(spec)
    for i, joint in enumerate(discrete_joints(d)):
        chk = check_running(i, session, joint, spec.name)
        assert chk.passed, chk.detail
        assert "sat at its limit" not in chk.detail, chk.detail


def test_force_references_are_smooth_and_sized() -> None:
    """Every sine fades in and out (the reference and its two derivatives are continuous, so
    switching frequency steps nothing) and is sized by the predicted torque per N m."""
    from seadesign.sim import bench
    from seadesign.spec.implementation import resolve

    T = 0.0005
    impl = resolve(None, None, T, 15.0)
    gain = np.geomspace(1.0, 1e3, len(bench.FORCE_FREQUENCIES))
    t, R, segs, amps = bench.force_references(T, impl, 150.0, gain)
    assert np.all(amps <= bench.FORCE_TORQUE_SHARE * 150.0 / gain * (1 + 1e-12))
    assert amps[0] == 10.0 and amps[-1] < 0.1
    w = 2 * np.pi * np.array(bench.FORCE_FREQUENCIES)
    # no sample steps the reference by more than its fastest sine does (the old switch: ~A)
    assert np.max(np.abs(np.diff(R[:, 0]))) <= 1.2 * np.max(amps * w) * T
    for (f, _a, b), A, wf in zip(segs, amps, w, strict=True):
        switch = b + bench.FORCE_RAMP_PERIODS / f  # the next frequency starts here
        near = np.abs(t - switch) <= T  # all three near 0 there (a cut sine: ~A, A w, A w^2)
        assert np.all(np.abs(R[near, :3]) <= 0.05 * A * np.array([1, wf, wf * wf])), f
        on = (t >= b - bench.FORCE_PERIODS / f) & (t < b)  # the fitted window: full amplitude
        assert abs(np.max(np.abs(R[on, 0])) - A) < 2e-2 * A, f
