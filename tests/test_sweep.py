"""Robustness campaigns (``seadesign sweep``): the yield arithmetic against a hand count, the
per-sample draw, a sweep on a local process pool and on a Dask scheduler and worker started
here on 127.0.0.1 (identical results), resuming an interrupted sweep, the refusals, the gate
of ``verify --sweep``."""

from __future__ import annotations

import copy
import json
import math
import os
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner, Result

from seadesign.cli.main import app
from seadesign.spec.spec import Spec, load_spec
from seadesign.verification.sweep import campaign, engine, stats, task

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
#: Samples of the sweeps run here: enough for a pool of two and an interruption in the middle.
SAMPLES = 4
#: Seed of the sweeps run here.
SEED = 11
#: Seconds the Dask scheduler and worker get to come up (they import numpy, scipy, CasADi).
DASK_START_TIMEOUT = 60.0

runner = CliRunner()


def invoke(*args: str | Path) -> Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return runner.invoke(app, [str(a) for a in args])


def short_spec(tmp_path: Path, **changes: Any) -> Path:
    """bench_scenarios with a 1.5 s regulation and a 1.5 s tracking run (short, still with
    their requirements and min_yield)."""
    data: dict[str, Any] = yaml.safe_load((SPECS / "bench_scenarios.yaml").read_text())
    data = copy.deepcopy(data)
    data["scenarios"] = [sc for sc in data["scenarios"] if sc["name"] in ("regulation", "tracking")]
    for sc in data["scenarios"]:
        sc["duration"] = 1.5
        sc["settle"] = 1.2
    data["scenarios"][0]["references"][0]["steps"] = [{"time": 0.3, "value": 0.5}]
    data.update(changes)
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Spec:
    return load_spec(short_spec(tmp_path_factory.mktemp("short")))


@pytest.fixture(scope="module")
def local_records(short: Spec) -> list[dict[str, Any]]:
    """The reference sweep: a local pool of two processes."""
    return campaign(short, list(short.scenarios), SAMPLES, SEED, workers=2).records


# -- arithmetic ---------------------------------------------------------------------------


def test_wilson_interval_matches_published_values() -> None:
    # Brown, Cai & DasGupta (2001) / any table: 8 of 10 at 95 % -> [0.490, 0.943];
    # 0 of 10 -> [0, 0.278]; 10 of 10 -> [0.722, 1].
    assert stats.wilson(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert stats.wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert stats.wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)


def _record(k: int, max_error: float | None, peak: float) -> dict[str, Any]:
    joint = {"max_error": max_error, "rms_error": 1e-4, "peak_torque": peak}
    return {"k": k, "parameters": {"j.k": float(k)}, "scenarios": {"s": {"joints": {"j": joint}}}}


def test_yield_against_a_hand_count() -> None:
    req = stats.Requirement("s", "j", {"max_error": 1e-3, "max_torque": 100.0}, 0.5)
    # k: max_error, peak -> meets?   0: ok ok yes; 1: over ok no; 2: ok over no; 3: null no;
    # 4: ok ok yes (at the limit); 5: ok ok yes.
    records = [
        _record(0, 5e-4, 50.0),
        _record(1, 2e-3, 50.0),
        _record(2, 5e-4, 150.0),
        _record(3, None, 50.0),
        _record(4, 1e-3, 100.0),
        _record(5, 1e-4, 10.0),
    ]
    (y,) = stats.yields(records, [req])
    assert (y.passed, y.n) == (3, 6)
    assert y.value == 0.5
    assert y.holds  # 0.5 >= min_yield 0.5
    assert y.per_limit == {"max_error": (4, 4 / 6), "max_torque": (5, 5 / 6)}
    assert y.interval == stats.wilson(3, 6)
    assert (y.worst_k, y.worst_limit, y.worst_ratio) == (3, "max_error", math.inf)
    assert [stats.sample_passes(r, [req]) for r in records] == [1, 0, 0, 0, 1, 1]
    # Of the failures (1, 2, 3), those whose reference needs more than the torque limit: 1 and 3
    # (0 has an infeasible reference too, but passes; 2 records no demand, as a force joint).
    for k, over in ((0, 0.01), (1, 0.02), (2, None), (3, 0.03), (4, 0.0)):
        records[k]["scenarios"]["s"]["joints"]["j"]["reference_over_limit_time"] = over
    (y,) = stats.yields(records, [req])
    assert (y.infeasible_failures, y.infeasible_passes) == (2, 1)
    assert stats.infeasible_failures_text(y.as_dict()) == "2/3 (1/3 passing)"


def test_spearman_is_a_rank_correlation() -> None:
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    assert stats.spearman(x, [1.0, 8.0, 27.0, 64.0, 125.0]) == pytest.approx(1.0)
    assert stats.spearman(x, [5.0, 4.0, 3.0, 2.0, 1.0]) == pytest.approx(-1.0)
    assert stats.spearman(x, [2.0, 2.0, 2.0, 2.0, 2.0]) is None  # constant: undefined
    assert stats.spearman(x, [1.0, None, 3.0, 4.0, 5.0]) is None  # type: ignore[list-item]


# -- the draw -------------------------------------------------------------------------------


def test_a_sample_changes_only_the_seeds(short: Spec) -> None:
    from seadesign.sim.sweep_samples import drawn_parameters, sample_seeds, sample_spec

    a, b = sample_spec(short, SEED, 3), sample_spec(short, SEED, 3)
    assert a.sha256 == b.sha256
    plant, noise = sample_seeds(SEED, 3)
    da, ds = a.data, short.data
    assert (da["actual"]["seed"], da["implementation"]["seed"]) == (plant, noise)
    da["actual"]["seed"], da["implementation"]["seed"] = (
        ds["actual"]["seed"],
        ds["implementation"]["seed"],
    )
    assert da == ds
    # The spec's own draw is the one it always had; samples differ from it and each other.
    assert drawn_parameters(short) != drawn_parameters(a)
    assert drawn_parameters(sample_spec(short, SEED, 4)) != drawn_parameters(a)
    from seadesign.spec.scenarios import UNCERTAIN_KEYS

    assert set(drawn_parameters(a)) == {f"joint1.{k}" for k in UNCERTAIN_KEYS}


# -- local, Dask, resume ------------------------------------------------------------------------


def test_local_pool_equals_one_process(short: Spec, local_records: list[dict[str, Any]]) -> None:
    here = campaign(short, list(short.scenarios), SAMPLES, SEED, workers=1).records
    assert here == local_records
    assert [r["k"] for r in local_records] == list(range(SAMPLES))
    assert set(local_records[0]["scenarios"]) == {"regulation", "tracking"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def dask_scheduler(tmp_path: Path) -> Iterator[str]:
    """A Dask scheduler and one worker process (two single-threaded workers) on 127.0.0.1,
    shut down when the test ends."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    log = (tmp_path / "dask.log").open("w")
    common = {"env": env, "stdout": log, "stderr": subprocess.STDOUT, "cwd": tmp_path}
    scheduler = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--no-dashboard",
        ],
        **common,  # type: ignore[call-overload]
    )
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            address,
            "--nworkers",
            "2",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        ],
        **common,  # type: ignore[call-overload]
    )
    try:
        from distributed import Client

        with Client(address, timeout=DASK_START_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=DASK_START_TIMEOUT)
        yield address
    finally:
        for p in (worker, scheduler):
            p.terminate()
        for p in (worker, scheduler):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)
        log.close()


@pytest.mark.slow
def test_dask_cluster_gives_the_local_results(
    short: Spec, local_records: list[dict[str, Any]], dask_scheduler: str, tmp_path: Path
) -> None:
    stream = tmp_path / "dask.jsonl"
    on_dask = campaign(
        short, list(short.scenarios), SAMPLES, SEED, stream, scheduler=dask_scheduler
    ).records
    assert on_dask == local_records
    assert len(stream.read_text().splitlines()) == 1 + SAMPLES


class Interrupted(KeyboardInterrupt):
    pass


def test_an_interrupted_sweep_resumes_where_it_stopped(
    short: Spec, local_records: list[dict[str, Any]], tmp_path: Path
) -> None:
    stream = tmp_path / "s.jsonl"

    def stop_after_two(record: dict[str, Any], done: int) -> None:
        if done == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        campaign(short, list(short.scenarios), SAMPLES, SEED, stream, on_sample=stop_after_two)
    assert len(stream.read_text().splitlines()) == 1 + 2
    # A write cut short by the interruption: its sample runs again.
    with stream.open("a") as f:
        f.write('{"k": 2, "parame')
    ran: list[int] = []
    resumed = campaign(
        short,
        list(short.scenarios),
        SAMPLES,
        SEED,
        stream,
        on_sample=lambda rec, done: ran.append(rec["k"]),
    )
    assert ran == [2, 3]
    assert resumed.records == local_records
    lines = stream.read_text().splitlines()
    assert len(lines) == 1 + SAMPLES
    assert sorted(json.loads(s)["k"] for s in lines[1:]) == list(range(SAMPLES))


def test_a_stream_of_another_sweep_is_refused(short: Spec, tmp_path: Path) -> None:
    stream = tmp_path / "s.jsonl"
    plan = engine.Plan(short.sha256, SEED, SAMPLES, ("regulation", "tracking"))
    stream.write_text(json.dumps(plan.header()) + "\n")
    other = engine.Plan(short.sha256, SEED + 1, SAMPLES, ("regulation", "tracking"))
    with pytest.raises(ValueError, match=r"--json.*another sweep.*seed 11 \(this run: 12\)"):
        engine.read_stream(stream, other)


def test_simulate_sample_reruns_the_sweeps_plant(
    short: Spec, local_records: list[dict[str, Any]], tmp_path: Path
) -> None:
    from seadesign.verification.loop_checks import CLOSED_LOOP_RTOL

    out = tmp_path / "m.json"
    r = invoke(
        "simulate", short.source, "--scenario", "tracking", "--sample", 2, "--seed", SEED,
        "--json", out,
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    python = json.loads(out.read_text())["scenarios"]["tracking"]["controllers"]["paper-per-joint"]
    swept = local_records[2]["scenarios"]["tracking"]["joints"]["joint1"]
    # The sweep runs the compiled C, simulate the Python reference: closed_loop[...]'s tolerance.
    assert python["joints"]["joint1"]["rms_error"] == pytest.approx(
        swept["rms_error"], rel=CLOSED_LOOP_RTOL
    )


# -- the command ----------------------------------------------------------------------------


def test_sweep_command_writes_stream_and_report(tmp_path: Path) -> None:
    spec = short_spec(tmp_path)
    stream, report = tmp_path / "s.jsonl", tmp_path / "rep"
    r = invoke(
        "sweep", spec, "--samples", 3, "--all", "--json", stream, "--report", report,
        "--workers", 1, "--seed", SEED,
    )  # fmt: skip
    assert r.exit_code == 0, r.stderr
    assert "regulation.joint1" in r.stdout and "tracking.joint1" in r.stdout
    assert "--draw" in r.stdout  # the command that re-runs the worst draw
    assert "yield so far" in r.stderr
    doc = json.loads((report / "summary.json").read_text())
    assert doc["samples"] == 3 and doc["seed"] == SEED
    assert {y["min_yield"] for y in doc["requirements"]} == {0.95}
    for name in ("report.md", "sweep_regulation.png", "sweep_tracking.png"):
        assert (report / name).stat().st_size > 0
    again = invoke("sweep", spec, "-n", 3, "--all", "--json", stream, "--workers", 1, "--seed", 11)
    assert again.exit_code == 0 and "resuming: 3 of 3" in again.stderr


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["--samples", "0", "--all"], "--samples"),
        (["--samples", "2", "--scenario", "nope"], "--scenario"),
        (["--samples", "2"], "--scenario"),  # two scenarios, none chosen
        (["--samples", "2", "--all", "--workers", "0"], "--workers"),
        (["--samples", "2", "--all", "--scheduler", "tcp://127.0.0.1:{port}"], "--scheduler"),
    ],
    ids=["zero-samples", "unknown-scenario", "no-scenario", "zero-workers", "no-scheduler"],
)
def test_bad_input_is_refused_with_the_option(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], option: str
) -> None:
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 1.0)
    spec = short_spec(tmp_path)
    r = invoke("sweep", spec, *(a.format(port=_free_port()) for a in args))
    assert r.exit_code == 2, r.stdout + r.stderr
    assert option in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_a_spec_without_uncertainty_is_refused(tmp_path: Path) -> None:
    data = yaml.safe_load(short_spec(tmp_path).read_text())
    del data["actual"]["uncertainty"]
    spec = tmp_path / "certain.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = invoke("sweep", spec, "-n", 2, "--all")
    assert r.exit_code == 2
    assert "actual.uncertainty" in r.stderr


@pytest.mark.parametrize(
    ("requirement", "message"),
    [
        ({"joint": "joint1", "max_error": 1e-3, "min_yield": 1.5}, "min_yield: must be <= 1"),
        ({"joint": "joint1", "min_yield": 0.9}, "min_yield: needs a limit"),
    ],
    ids=["above-one", "without-a-limit"],
)
def test_min_yield_is_validated_with_its_path(
    tmp_path: Path, requirement: dict[str, Any], message: str
) -> None:
    data = yaml.safe_load(short_spec(tmp_path).read_text())
    data["scenarios"][1]["requirements"] = [requirement]
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = invoke("check", spec)
    assert r.exit_code == 2
    assert f"scenarios[1].requirements[0].{message}" in r.stderr


def test_yield_gate(short: Spec) -> None:
    from seadesign.verification.sweep import yield_checks

    checks = yield_checks(short, 3, SEED)
    assert [c.name for c in checks] == ["yield[regulation.joint1]", "yield[tracking.joint1]"]
    for c in checks:
        assert c.limit == 0.95 and c.value is not None
        assert c.passed == (c.value >= 0.95)


def test_the_yield_gate_fails_a_requirement_tightened_beyond_the_sweep(
    short: Spec, local_records: list[dict[str, Any]], tmp_path: Path
) -> None:
    """The gate measures, it does not echo: with regulation's max_error set below the best
    sample's error, no sample meets it and ``yield[regulation.joint1]`` fails, while the
    tracking requirement, untouched, passes as before."""
    from seadesign.verification.sweep import yield_checks

    errors = [r["scenarios"]["regulation"]["joints"]["joint1"]["max_error"] for r in local_records]
    data = short.data
    data["scenarios"][0]["requirements"][0]["max_error"] = 0.5 * min(errors)
    tight = tmp_path / "tight.yaml"
    tight.write_text(yaml.safe_dump(data, sort_keys=False))
    before = {c.name: c for c in yield_checks(short, SAMPLES, SEED)}
    after = {c.name: c for c in yield_checks(load_spec(tight), SAMPLES, SEED)}
    assert before["yield[regulation.joint1]"].passed
    assert not after["yield[regulation.joint1]"].passed
    assert after["yield[regulation.joint1]"].value == 0.0
    assert after["yield[tracking.joint1]"].passed == before["yield[tracking.joint1]"].passed


def test_verify_sweep_without_min_yield_is_refused(tmp_path: Path) -> None:
    data = yaml.safe_load(short_spec(tmp_path).read_text())
    for sc in data["scenarios"]:
        for req in sc["requirements"]:
            req.pop("min_yield")
    spec = tmp_path / "ungated.yaml"
    spec.write_text(yaml.safe_dump(data))
    t0 = time.perf_counter()
    r = invoke("verify", spec, "--sweep", 2)
    assert r.exit_code == 2
    assert "min_yield" in r.stderr
    assert time.perf_counter() - t0 < 30.0  # refused before the other checks run


def test_job_pickles(short: Spec) -> None:
    import pickle

    job = task.prepare(short, list(short.scenarios), SEED)
    assert pickle.loads(pickle.dumps(job)).key == job.key


def test_drawn_parameters_of_a_urdf_arm() -> None:
    """planar3's arm comes from a URDF: a sample lists its bodies' drawn masses (kg) and the
    factors on their inertia tensors, besides the actuators' values."""
    from seadesign.sim.sweep_samples import drawn_parameters, sample_spec
    from seadesign.spec.spec import load_spec

    from .conftest import SPECS

    spec = load_spec(SPECS / "planar3.yaml")
    drawn = drawn_parameters(sample_spec(spec, 7, 0))
    assert 1.8 <= drawn["shoulder.link_mass"] <= 2.2  # 2.0 kg +- 10 %
    assert 0.8 <= drawn["wrist.link_inertia"] <= 1.2  # a factor, +- 20 %
    assert 2.78 * 0.9 <= drawn["shoulder.motor_inertia"] <= 2.78 * 1.1


def test_a_float32_sweep_runs_the_firmware_arithmetic_and_is_its_own_sweep(tmp_path: Any) -> None:
    """``--precision float32`` closes the loop around the C as the firmware computes it: the
    metrics agree with the float64 sweep to the closed-loop SIL tolerance, and its stream is
    another sweep's for a float64 resume (refused)."""
    from seadesign.errors import SpecError
    from seadesign.spec.spec import load_spec
    from seadesign.verification.sweep import campaign

    from .conftest import SPECS

    spec = load_spec(SPECS / "bench_scenarios.yaml")
    sc = [spec.scenarios[0]]
    stream = tmp_path / "s.jsonl"
    c32 = campaign(spec, sc, 2, 3, stream, precision="float32")
    c64 = campaign(spec, sc, 2, 3)
    assert c32.summary["precision"] == "float32"
    for a, b in zip(c32.records, c64.records, strict=True):
        for j, m in a["scenarios"][sc[0].name]["joints"].items():
            ref = b["scenarios"][sc[0].name]["joints"][j]["rms_error"]
            assert abs(m["rms_error"] - ref) <= 1e-2 * ref
    with pytest.raises(SpecError, match="precision"):
        campaign(spec, sc, 2, 3, stream, precision="float64")
    with pytest.raises(SpecError, match="--precision"):
        campaign(spec, sc, 2, 3, precision="float16")
