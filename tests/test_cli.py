"""Tests of the ``seadesign`` command line: help, check, schema and synth.

Commands run in-process through typer's CliRunner (stdout and stderr kept apart) unless a test
is about separate processes. Every synth of a bundled spec that several tests read is run once per
module; tests that change an output directory work on a copy of it.
"""

from __future__ import annotations

import copy
import errno
import hashlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import pytest
import yaml
from jsonschema import Draft202012Validator
from typer.testing import CliRunner, Result

from seadesign.cli.main import app

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
BUNDLED = sorted(p.name for p in SPECS.glob("*.yaml"))
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IMAGE_RE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")
JOINT_KEYS = {
    "A", "b", "T", "Lambda", "beta", "a_c", "observer_gains", "K", "P", "Q",
    "closed_loop_poles", "certificate", "ultimate_bound", "margins",
}  # fmt: skip

runner = CliRunner()


def invoke(*args: str | Path) -> Result:
    """Run ``seadesign ARGS`` in-process (warnings of the numerics silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return runner.invoke(app, [str(a) for a in args])


def assert_no_traceback(result: Result) -> None:
    assert "Traceback" not in result.stdout
    assert "Traceback" not in result.stderr


def flat(text: str) -> str:
    """Help text without rich's box drawing and line wrapping."""
    text = re.sub(r"[│╭╮╰╯─]", " ", text)
    return " ".join(text.split())


def spec_data(name: str) -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((SPECS / name).read_text())
    return data


def write_spec(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def bench_with(tmp_path: Path, section: str, key: str, value: Any) -> Path:
    """The bench spec with ``joints[0].<section>.<key>`` set to ``value``, written to tmp_path."""
    data = copy.deepcopy(spec_data("bench_sea.yaml"))
    data["joints"][0][section][key] = value
    return write_spec(tmp_path / f"bench_{section}_{key}.yaml", data)


def infeasible_region_spec(tmp_path: Path) -> Path:
    """The bench spec asking for decay rate 500 rad/s inside a disk of radius 400 rad/s."""
    data = copy.deepcopy(spec_data("bench_sea.yaml"))
    data["joints"][0]["design"].update(decay_rate=500.0, max_natural_frequency=400.0)
    return write_spec(tmp_path / "infeasible.yaml", data)


def snapshot(directory: Path) -> dict[str, bytes]:
    """Every file in ``directory`` (hidden ones too) with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def temporaries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.glob(".*.tmp"))


def canonical_sha256(data: Any) -> str:
    """SHA-256 of canonical JSON (sorted keys, no spaces), computed independently of seadesign."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


# --------------------------------------------------------------------------------------------
# Module-scoped runs of synth (each ~1-3 s)
# --------------------------------------------------------------------------------------------

USER_FILE = "my_notes.txt"
USER_BYTES = b"notes of the user, not seadesign's\n"


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path]:
    """``synth specs/bench_sea.yaml -o DIR`` into a DIR that already holds a user's file."""
    out = tmp_path_factory.mktemp("bench") / "out"
    out.mkdir()
    (out / USER_FILE).write_bytes(USER_BYTES)
    return invoke("synth", SPECS / "bench_sea.yaml", "-o", out), out


@pytest.fixture(scope="module")
def bench_doc(bench_run: tuple[Result, Path]) -> dict[str, Any]:
    result, out = bench_run
    assert result.exit_code == 0, result.stderr
    doc: dict[str, Any] = json.loads((out / "design.json").read_text())
    return doc


@pytest.fixture(scope="module")
def force_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path]:
    out = tmp_path_factory.mktemp("force") / "out"
    return invoke("synth", SPECS / "bench_force.yaml", "-o", out), out


@pytest.fixture
def good_dir(bench_run: tuple[Result, Path], tmp_path: Path) -> Path:
    """A copy of the output directory of a good bench run (design.json, report, user file)."""
    result, out = bench_run
    assert result.exit_code == 0, result.stderr
    copy_dir = tmp_path / "good"
    shutil.copytree(out, copy_dir)
    return copy_dir


# --------------------------------------------------------------------------------------------
# 1. --help
# --------------------------------------------------------------------------------------------


def test_help_lists_commands_and_exit_codes() -> None:
    result = invoke("--help")
    assert result.exit_code == 0, result.stderr
    text = flat(result.stdout)
    for command in ("check", "schema", "synth"):
        assert re.search(rf"\b{command}\b", text), command
    assert (
        "Exit codes: 0 success, 1 design failed or a certificate did not re-check, "
        "2 bad input" in text
    )


def test_no_arguments_shows_help() -> None:
    result = invoke()
    assert "Usage" in result.stdout + result.stderr
    assert "synth" in result.stdout + result.stderr


# --------------------------------------------------------------------------------------------
# 2. check
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUNDLED)
def test_check_bundled_spec(name: str) -> None:
    result = invoke("check", SPECS / name)
    assert result.exit_code == 0, result.stderr
    assert_no_traceback(result)
    data = spec_data(name)
    assert "valid seadesign spec" in result.stdout
    assert f"'{data['name']}'" in result.stdout
    for joint in data["joints"]:
        assert re.search(
            rf"^{re.escape(joint['name'])}\s+{joint['mode']}\b", result.stdout, re.M
        ), joint["name"]


def test_check_prints_the_spec_hash() -> None:
    from seadesign.spec.spec import load_spec

    result = invoke("check", SPECS / "bench_sea.yaml")
    assert result.exit_code == 0, result.stderr
    assert f"sha256 {load_spec(SPECS / 'bench_sea.yaml').sha256[:16]}" in result.stdout


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("stiffness", "stiff", "expected a number (in N m/rad), got 'stiff'"),
        ("stiffness", -5.0, "must be > 0 N m/rad, got -5"),
        ("stifness", 5000.0, "unknown key (expected one of: motor_inertia"),
    ],
    ids=["not-a-number", "negative", "misspelt-key"],
)
def test_check_bad_spec(tmp_path: Path, key: str, value: Any, expected: str) -> None:
    spec = bench_with(tmp_path, "nominal", key, value)
    result = invoke("check", spec)
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert f"joints[0].nominal.{key}: {expected}" in result.stderr
    assert str(spec) in result.stderr
    assert "valid seadesign spec" not in result.stdout


def test_check_missing_field(tmp_path: Path) -> None:
    data = copy.deepcopy(spec_data("bench_sea.yaml"))
    del data["joints"][0]["nominal"]["stiffness"]
    result = invoke("check", write_spec(tmp_path / "missing.yaml", data))
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert "joints[0].nominal.stiffness: missing required field" in result.stderr


def test_check_reports_every_problem_at_once(tmp_path: Path) -> None:
    data = copy.deepcopy(spec_data("bench_sea.yaml"))
    data["joints"][0]["nominal"]["stiffness"] = "stiff"
    data["joints"][0]["mode"] = "torque"
    result = invoke("check", write_spec(tmp_path / "two.yaml", data))
    assert result.exit_code == 2
    assert "2 problems" in result.stderr
    assert "joints[0].nominal.stiffness" in result.stderr
    assert "joints[0].mode: expected one of position | force, got 'torque'" in result.stderr


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"seadesign: 1\nname: x\nsample_time: [\n", "not valid YAML at line"),
        (b"- 1\n- 2\n", "expected a mapping"),
        (b"\xff\xfe\x00", "not UTF-8 text"),
    ],
    ids=["yaml-syntax", "not-a-mapping", "not-utf8"],
)
def test_check_unparsable_file(tmp_path: Path, content: bytes, expected: str) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_bytes(content)
    result = invoke("check", spec)
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert expected in result.stderr


def test_check_missing_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    result = invoke("check", missing)
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert f"{missing}: 1 problem" in result.stderr
    assert "file not found" in result.stderr


def test_check_directory(tmp_path: Path) -> None:
    result = invoke("check", tmp_path)
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert "is a directory" in result.stderr


# --------------------------------------------------------------------------------------------
# 3. Ill-conditioned joints
# --------------------------------------------------------------------------------------------

ILL_CONDITIONED = [
    ("stiffness", 1e-30),
    ("stiffness", 1e-10),
    ("link_damping", 1e6),  # T ill-conditioned
    ("link_damping", 1e9),
    ("link_damping", 1e12),  # not controllable to working precision
]


@pytest.mark.parametrize("command", ["check", "synth"])
@pytest.mark.parametrize(("param", "value"), ILL_CONDITIONED)
def test_ill_conditioned_joint_is_refused(
    tmp_path: Path, command: str, param: str, value: float
) -> None:
    spec = bench_with(tmp_path, "nominal", param, value)
    out = tmp_path / "out"
    args = ["synth", spec, "-o", out] if command == "synth" else ["check", spec]
    result = invoke(*args)
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert_no_traceback(result)
    # The problem is located at the parameter and quotes its value and the condition number.
    assert f"joints[0].nominal.{param}: the joint " in result.stderr
    assert f"{param} = {value:g}" in result.stderr
    assert "condition number" in result.stderr
    assert "valid seadesign spec" not in result.stdout
    assert not (out / "design.json").exists()


@pytest.mark.parametrize("command", ["check", "synth"])
def test_ill_conditioned_message_names_the_file(tmp_path: Path, command: str) -> None:
    """Like every other refused spec, the message starts with the spec file."""
    spec = bench_with(tmp_path, "nominal", "stiffness", 1e-30)
    args = ["synth", spec, "-o", tmp_path / "out"] if command == "synth" else ["check", spec]
    result = invoke(*args)
    assert result.exit_code == 2
    assert f"error: {spec}: 1 problem" in result.stderr


# --------------------------------------------------------------------------------------------
# 4. schema
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def printed_schema() -> dict[str, Any]:
    result = invoke("schema")
    assert result.exit_code == 0, result.stderr
    schema: dict[str, Any] = json.loads(result.stdout)
    return schema


def test_schema_is_valid_draft_2020_12(printed_schema: dict[str, Any]) -> None:
    Draft202012Validator.check_schema(printed_schema)
    assert printed_schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize("name", BUNDLED)
def test_schema_accepts_bundled_specs(printed_schema: dict[str, Any], name: str) -> None:
    Draft202012Validator(printed_schema).validate(spec_data(name))


def test_schema_refuses_a_bad_spec(printed_schema: dict[str, Any]) -> None:
    data = copy.deepcopy(spec_data("bench_sea.yaml"))
    data["joints"][0]["nominal"]["stiffness"] = "stiff"
    errors = list(Draft202012Validator(printed_schema).iter_errors(data))
    assert errors
    assert any(list(e.absolute_path) == ["joints", 0, "nominal", "stiffness"] for e in errors)


# --------------------------------------------------------------------------------------------
# 5. synth of the bench spec
# --------------------------------------------------------------------------------------------


def test_synth_bench_exit_and_table(bench_run: tuple[Result, Path]) -> None:
    result, out = bench_run
    assert result.exit_code == 0, result.stderr
    assert_no_traceback(result)
    row = re.search(
        r"^joint1\s+position\s.*\bok\s+ok [-0-9.e+]+, [0-9.e+]+\s+[-0-9.e+]+$", result.stdout, re.M
    )
    assert row, result.stdout
    assert "rad" in row.group(0)
    assert f"wrote {out / 'design.json'} and {out / 'report.md'}" in result.stdout
    assert (out / "design.json").is_file()
    assert (out / "report.md").is_file()
    assert temporaries(out) == []


def test_synth_report_images_exist(bench_run: tuple[Result, Path]) -> None:
    _, out = bench_run
    report = (out / "report.md").read_text()
    images = IMAGE_RE.findall(report)
    assert images, "report.md references no image"
    for name in images:
        path = out / name
        assert path.is_file(), name
        assert path.read_bytes().startswith(PNG_SIGNATURE), name


def test_design_json_header(bench_doc: dict[str, Any]) -> None:
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "bench_sea.yaml")
    assert bench_doc["design_format"] == 1
    assert bench_doc["spec"] == spec.data
    assert bench_doc["spec"]["name"] == "bench_sea"
    assert bench_doc["spec_sha256"] == canonical_sha256(bench_doc["spec"])
    assert bench_doc["spec_sha256"] == spec.sha256
    versions = bench_doc["versions"]
    assert isinstance(versions, dict)
    for pkg in ("python", "seadesign", "numpy", "scipy", "cvxpy"):
        assert isinstance(versions.get(pkg), str), pkg
    assert bench_doc["sample_time"] == 0.0005


def test_design_json_joint(bench_doc: dict[str, Any]) -> None:
    (joint,) = bench_doc["joints"]
    assert joint["name"] == "joint1"
    assert joint["mode"] == "position"
    missing = JOINT_KEYS - joint.keys()
    assert not missing, missing
    assert joint["certificate"]["passed"] is True
    assert joint["certificate"]["failures"] == []
    n = 4
    for key in ("A", "T", "Lambda", "P", "Q"):
        assert len(joint[key]) == n and all(len(r) == n for r in joint[key]), key
    for key in ("b", "beta", "a_c", "K"):
        assert len(joint[key]) == n, key
    P = joint["P"]
    scale = max(abs(v) for row in P for v in row)
    assert all(abs(P[i][j] - P[j][i]) <= 1e-12 * scale for i in range(n) for j in range(n))
    decay = bench_doc["spec"]["joints"][0]["design"]["decay_rate"]
    assert len(joint["closed_loop_poles"]) == n
    assert all(real <= -decay for real, _ in joint["closed_loop_poles"])
    bound = joint["ultimate_bound"]
    assert bound["unit"] == "rad"
    assert isinstance(bound["value"], float) and bound["value"] > 0
    assert isinstance(joint["margins"]["phase_margin_deg"], float)


def test_design_json_is_canonical(bench_run: tuple[Result, Path]) -> None:
    from seadesign.design.document import dumps

    _, out = bench_run
    text = (out / "design.json").read_text()
    assert dumps(json.loads(text)) == text


def test_synth_keeps_unrelated_user_files(bench_run: tuple[Result, Path]) -> None:
    result, out = bench_run
    assert result.exit_code == 0, result.stderr
    assert (out / USER_FILE).read_bytes() == USER_BYTES


def test_synth_no_report(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", SPECS / "bench_sea.yaml", "-o", out, "--no-report")
    assert result.exit_code == 0, result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["design.json"]
    assert "report.md" not in result.stdout


# --------------------------------------------------------------------------------------------
# 6. An unreachable pole region
# --------------------------------------------------------------------------------------------


def test_synth_infeasible_region_fresh_dir(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", infeasible_region_spec(tmp_path), "-o", out)
    assert result.exit_code == 1, (result.stdout, result.stderr)
    assert_no_traceback(result)
    assert "diagnosis" in result.stderr
    assert "design.decay_rate" in result.stderr or "design.max_natural_frequency" in result.stderr
    assert "joint1" in result.stderr
    assert not (out / "design.json").exists()


def test_synth_infeasible_region_keeps_earlier_result(tmp_path: Path, good_dir: Path) -> None:
    before = snapshot(good_dir)
    assert "design.json" in before
    result = invoke("synth", infeasible_region_spec(tmp_path), "-o", good_dir)
    assert result.exit_code == 1, (result.stdout, result.stderr)
    assert "diagnosis" in result.stderr
    assert snapshot(good_dir) == before
    assert temporaries(good_dir) == []


# --------------------------------------------------------------------------------------------
# 7. Atomic writes
# --------------------------------------------------------------------------------------------


def _fail_in_dumps(monkeypatch: pytest.MonkeyPatch) -> None:
    import seadesign.design.document

    def dumps(doc: dict[str, Any]) -> str:
        raise RuntimeError("injected failure in dumps")

    monkeypatch.setattr(seadesign.design.document, "dumps", dumps)


def _fail_in_fsync_of_design_json(monkeypatch: pytest.MonkeyPatch) -> None:
    """design.json's temporary file is written (in part) when fsync fails (disk full)."""
    import seadesign.outputs

    real_mkstemp, real_fsync = tempfile.mkstemp, os.fsync
    current: list[str] = [""]

    def mkstemp(*args: Any, **kwargs: Any) -> tuple[int, str]:
        fd, name = real_mkstemp(*args, **kwargs)
        current[0] = name
        return fd, name

    def fsync(fd: int) -> None:
        if Path(current[0]).name.startswith(".design.json."):
            os.write(fd, b"{ half a docu")
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(seadesign.outputs.tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(seadesign.outputs.os, "fsync", fsync)


def _fail_in_replace_of_design_json(monkeypatch: pytest.MonkeyPatch) -> None:
    """design.json's temporary file is complete when the rename fails."""
    import seadesign.outputs

    real_replace = os.replace

    def replace(src: Any, dst: Any) -> None:
        if Path(dst).name == "design.json":
            raise OSError(errno.EIO, "Input/output error")
        real_replace(src, dst)

    monkeypatch.setattr(seadesign.outputs.os, "replace", replace)


FAILURES = {
    "dumps": _fail_in_dumps,
    "fsync": _fail_in_fsync_of_design_json,
    "replace": _fail_in_replace_of_design_json,
}


@pytest.mark.parametrize("where", FAILURES)
def test_failed_write_leaves_design_json_untouched(
    monkeypatch: pytest.MonkeyPatch, good_dir: Path, where: str
) -> None:
    old = (good_dir / "design.json").read_bytes()
    FAILURES[where](monkeypatch)
    # Another spec, so that an overwritten design.json could not pass for the old one.
    result = invoke("synth", SPECS / "bench_force.yaml", "-o", good_dir)
    monkeypatch.undo()
    assert result.exit_code != 0
    assert (good_dir / "design.json").read_bytes() == old
    assert list(good_dir.glob(".design.json.*.tmp")) == []
    assert temporaries(good_dir) == []
    assert (good_dir / USER_FILE).read_bytes() == USER_BYTES


def test_failed_write_into_new_dir_leaves_no_design_json(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    _fail_in_fsync_of_design_json(monkeypatch)
    result = invoke("synth", SPECS / "bench_sea.yaml", "-o", out)
    monkeypatch.undo()
    assert result.exit_code != 0
    assert not (out / "design.json").exists()
    assert temporaries(out) == []


def test_write_error_is_reported_without_traceback(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """An unwritable output directory gives an 'error:' line, not an uncaught OSError."""
    import seadesign.outputs

    def mkstemp(*args: Any, **kwargs: Any) -> tuple[int, str]:
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(seadesign.outputs.tempfile, "mkstemp", mkstemp)
    result = invoke("synth", SPECS / "bench_sea.yaml", "-o", tmp_path / "out")
    monkeypatch.undo()
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code in (1, 2)
    assert_no_traceback(result)
    assert "error:" in result.stderr
    assert "Permission denied" in result.stderr


def test_outputs_respect_umask(tmp_path: Path) -> None:
    """Outputs get 0666 less the umask, like a plain open(), not mkstemp's 0600."""
    out = tmp_path / "out"
    old = os.umask(0o022)
    try:
        result = invoke("synth", SPECS / "bench_sea.yaml", "-o", out)
    finally:
        os.umask(old)
    assert result.exit_code == 0, result.stderr
    for name in ("design.json", "report.md", *IMAGE_RE.findall((out / "report.md").read_text())):
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o644, name


# --------------------------------------------------------------------------------------------
# 8. Reproducibility
# --------------------------------------------------------------------------------------------


def _synth_subprocess(spec: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "seadesign.cli.main", "synth", str(spec), "-o", str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300, check=False,
    )  # fmt: skip


def test_python_m_runs_the_app() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "seadesign.cli.main", "--help"],
        capture_output=True, text=True, cwd=ROOT, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "synth" in proc.stdout
    assert "Exit codes" in proc.stdout


def test_console_script_runs_the_app() -> None:
    # The environment's own script (next to its interpreter), else whatever PATH finds.
    beside = Path(sys.executable).parent / "seadesign"
    exe = str(beside) if beside.is_file() else shutil.which("seadesign")
    if exe is None:
        pytest.skip("the seadesign console script is not installed")
    proc = subprocess.run(
        [exe, "check", str(SPECS / "bench_sea.yaml")],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "joint1" in proc.stdout


@pytest.mark.slow
def test_synth_is_reproducible_across_processes(tmp_path: Path) -> None:
    spec = SPECS / "planar3.yaml"
    runs = [_synth_subprocess(spec, tmp_path / name) for name in ("one", "two")]
    for proc in runs:
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stderr
    one, two = (tmp_path / "one", tmp_path / "two")
    assert (one / "design.json").read_bytes() == (two / "design.json").read_bytes()
    assert (one / "report.md").read_bytes() == (two / "report.md").read_bytes()
    doc = json.loads((one / "design.json").read_text())
    assert [j["name"] for j in doc["joints"]] == ["shoulder", "elbow", "wrist"]
    assert all(j["certificate"]["passed"] for j in doc["joints"])


@pytest.mark.slow
def test_design_is_independent_of_worker_count() -> None:
    from seadesign.design.document import document, dumps
    from seadesign.design.pipeline import design
    from seadesign.spec.spec import load_spec

    spec = load_spec(SPECS / "planar3.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        serial = dumps(document(design(spec, workers=1)))
        parallel = dumps(document(design(spec, workers=2)))
    assert serial == parallel


# --------------------------------------------------------------------------------------------
# 9. Output path that is a file
# --------------------------------------------------------------------------------------------


def test_synth_out_is_a_file(tmp_path: Path) -> None:
    target = tmp_path / "design_here"
    target.write_bytes(b"not a directory\n")
    result = invoke("synth", SPECS / "bench_sea.yaml", "-o", target)
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert_no_traceback(result)
    assert f"error: {target}: 1 problem" in result.stderr
    assert "output path exists and is not a directory" in result.stderr
    assert target.read_bytes() == b"not a directory\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design_here"]


def test_synth_missing_spec(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", tmp_path / "nope.yaml", "-o", out)
    assert result.exit_code == 2
    assert_no_traceback(result)
    assert "file not found" in result.stderr
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# 10. Force and position joints in one spec
# --------------------------------------------------------------------------------------------


def test_synth_mixed_modes(force_run: tuple[Result, Path]) -> None:
    result, out = force_run
    assert result.exit_code == 0, result.stderr
    doc = json.loads((out / "design.json").read_text())
    joints = {j["name"]: j for j in doc["joints"]}
    assert set(joints) == {"torque_axis", "position_axis"}
    force, position = joints["torque_axis"], joints["position_axis"]
    assert force["mode"] == "force"
    assert force["ultimate_bound"]["unit"] == "N m"
    assert force["ultimate_bound"]["output"] == "spring torque error"
    assert position["mode"] == "position"
    assert position["ultimate_bound"]["unit"] == "rad"
    assert position["ultimate_bound"]["output"] == "link angle error"
    assert all(j["certificate"]["passed"] for j in doc["joints"])
    assert re.search(r"^torque_axis\s+force\s.*\sN m\s.*\bok\s+ok .*$", result.stdout, re.M)
    assert re.search(r"^position_axis\s+position\s.*\srad\s.*\bok\s+ok .*$", result.stdout, re.M)


# --------------------------------------------------------------------------------------------
# The loop that runs: synth refuses, adjusts or writes fragile designs; verify fails them
# --------------------------------------------------------------------------------------------


def _fast_bench(tmp_path: Path) -> Path:
    """The bench SEA with the first bench spec's region (400 rad/s, observer 300 rad/s): it
    diverges with one sample of delay and differenced velocities."""
    data = spec_data("bench_sea.yaml")
    data["joints"][0]["design"]["max_natural_frequency"] = 400.0
    data["joints"][0]["observer"] = {"bandwidth": 300.0}
    return write_spec(tmp_path / "fast.yaml", data)


def test_synth_refuses_a_region_the_running_loop_cannot_hold(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", _fast_bench(tmp_path), "-o", out, "--no-report")
    assert result.exit_code == 1, result.stdout
    assert_no_traceback(result)
    text = flat(result.stderr)
    assert "the loop that runs is not stable with margin" in text
    assert "it would hold with no delay (max_delay 0)" in text
    assert re.search(r"design\.max_natural_frequency \d+ rad/s", text), text
    assert "--adjust" in text and not out.exists()


def test_synth_adjust_writes_the_largest_region_that_holds(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", _fast_bench(tmp_path), "-o", out, "--no-report", "--adjust")
    assert result.exit_code == 0, result.stderr
    assert "note: joint joint1: adjusted for the loop that runs" in flat(result.stderr)
    doc = json.loads((out / "design.json").read_text())
    joint = doc["joints"][0]
    w = doc["spec"]["joints"][0]["design"]["max_natural_frequency"]
    assert w < 400.0 and joint["sampled_loop"]["holds"] and joint["sampled_loop"]["adjustment"]
    assert re.search(
        r"^joint1\s.*\bok\s+ok [-0-9.e+]+, [0-9.e+]+\s+[-0-9.e+]+$", result.stdout, re.M
    )


def test_fragile_design_is_written_on_request_and_verify_fails_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = invoke("synth", _fast_bench(tmp_path), "-o", out, "--no-report", "--allow-fragile")
    assert result.exit_code == 0, result.stderr
    assert "FRAGILE" in result.stderr and "FRAGILE" in result.stdout
    v = invoke("verify", out / "design.json", "--json", tmp_path / "v.json")
    assert v.exit_code == 1
    checks = {c["name"]: c for c in json.loads((tmp_path / "v.json").read_text())["checks"]}
    assert not checks["sampled[joint1]"]["passed"]
    assert "written as fragile" in checks["sampled[joint1]"]["detail"]
    assert checks["sampled[joint1]"]["value"] > 1.0  # unstable with one sample of delay


def test_adjust_and_allow_fragile_exclude_each_other(tmp_path: Path) -> None:
    result = invoke("synth", _fast_bench(tmp_path), "--adjust", "--allow-fragile")
    assert result.exit_code == 2
    assert "exclude each other" in result.stderr


def test_check_states_the_implementation_assumptions() -> None:
    result = invoke("check", SPECS / "bench_sea.yaml")
    assert result.exit_code == 0, result.stderr
    line = next(x for x in result.stdout.splitlines() if x.startswith("implementation"))
    for phrase in (
        "differenced velocities filtered at 2000 rad/s",
        "delay up to 0.5 ms",
        "16-bit encoders",
        "stiffness +-10%",
        "sampled decay >= 15 1/s",
    ):
        assert phrase in line, line
