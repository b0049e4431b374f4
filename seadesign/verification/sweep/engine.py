"""Running a sweep's samples: in this process, on a local process pool or on a Dask cluster,
streaming each finished sample to a JSON-lines file that a later run resumes.

The stream's first line is a header naming the sweep (spec SHA-256, seed, sample count,
scenarios); every further line is one sample (``task.run_sample``), in the order they finished.
A run whose header differs from the file's is refused (the file belongs to another sweep); a
last line cut short by an interruption is dropped and its sample run again.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from seadesign.errors import Problem, SeadesignError, SpecError
from seadesign.verification.sweep.task import Job, run_sample

#: Format of the stream's header.
STREAM_FORMAT = "seadesign-sweep/1"
#: Seconds to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = 10.0


class SweepError(SeadesignError, RuntimeError):
    """A sweep could not run as asked (exit code 2: an option or file to fix)."""

    exit_code = 2


@dataclass(frozen=True)
class Plan:
    """What identifies a sweep: the spec, the seed, the sample count, the scenarios and the
    compiled controller's precision."""

    spec_sha256: str
    seed: int
    samples: int
    scenarios: tuple[str, ...]
    precision: str = "float64"  # of the compiled controller

    def header(self) -> dict[str, Any]:
        return {
            "format": STREAM_FORMAT,
            "spec_sha256": self.spec_sha256,
            "seed": self.seed,
            "samples": self.samples,
            "scenarios": list(self.scenarios),
            "precision": self.precision,
        }


def _line(doc: dict[str, Any]) -> str:
    return json.dumps(doc, sort_keys=True, allow_nan=False) + "\n"


def read_stream(path: Path, plan: Plan) -> dict[int, dict[str, Any]]:
    """The samples already in ``path`` (none if it does not exist); refuses another sweep's
    file, and cuts a last line left incomplete by an interruption."""
    if not path.exists():
        return {}
    raw = path.read_bytes()
    complete = raw[: raw.rfind(b"\n") + 1]
    lines = complete.decode().splitlines()
    if not lines:
        path.write_bytes(b"")
        return {}
    try:
        header = json.loads(lines[0])
        records = [json.loads(s) for s in lines[1:]]
    except json.JSONDecodeError as e:
        raise SpecError(
            [Problem("--json", f"{path} is not a sweep's stream ({e}); give another file")]
        ) from None
    if header != plan.header():
        keys = ("spec_sha256", "seed", "samples", "scenarios", "precision")
        theirs = {k: header.get(k) for k in keys}
        ours = {k: v for k, v in plan.header().items() if k != "format"}
        diff = ", ".join(
            f"{k} {theirs.get(k)!r} (this run: {v!r})"
            for k, v in ours.items()
            if theirs.get(k) != v
        )
        raise SpecError(
            [
                Problem(
                    "--json",
                    f"{path} holds another sweep ({diff or 'another format'}); a sweep resumes "
                    "only with the same spec, --seed, --samples and scenarios: remove the file "
                    "or choose another --json to start a new one",
                )
            ]
        )
    if len(complete) != len(raw):
        with path.open("r+b") as f:
            f.truncate(len(complete))
    return {int(r["k"]): r for r in records}


#: A local pool worker's job (``_keep_job``): sent once per worker, not with every sample
#: (unpickling a planar3 job, its spec validated again, costs ~20 ms).
_JOB: list[Job] = []


def _keep_job(job: Job) -> None:
    _JOB[:] = [job]


def _run_kept(k: int) -> dict[str, Any]:
    return run_sample(k, _JOB[0])


def local_results(job: Job, ks: list[int], workers: int) -> Iterator[dict[str, Any]]:
    """Samples ``ks`` on ``workers`` local processes (in this process for one), as they end."""
    if workers <= 1:
        for k in ks:
            yield run_sample(k, job)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn: a fresh interpreter per worker (nothing inherited from a caller's threads).
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(ks)), mp_context=ctx, initializer=_keep_job, initargs=(job,)
    )
    try:
        futures = [pool.submit(_run_kept, k) for k in ks]
        for f in as_completed(futures):
            yield f.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def dask_results(job: Job, ks: list[int], address: str) -> Iterator[dict[str, Any]]:
    """Samples ``ks`` on the Dask cluster at ``address``, as they end. The workers must import
    seadesign (install it, or ``seadesign[dask]``, where they run)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SweepError(
            "--scheduler needs Dask: pip install 'seadesign[dask]' (or run without "
            "--scheduler: a local process pool)"
        ) from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as e:
        raise SweepError(
            f"--scheduler {address}: no Dask scheduler answered within {CONNECT_TIMEOUT:g} s "
            f"({type(e).__name__}: {e}); start one (dask scheduler) or check the address"
        ) from None
    with client:
        shared = client.scatter(job, broadcast=True, hash=False)
        futures = client.map(run_sample, ks, job=shared, pure=False)
        try:
            for f in as_completed(futures):
                if f.status == "cancelled":
                    raise SweepError(
                        f"--scheduler {address}: a task was cancelled (can the workers import "
                        "seadesign? install it where they run)"
                    )
                yield f.result()
        finally:
            client.cancel(futures)


def run(
    job: Job,
    plan: Plan,
    stream: Path | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    on_sample: Callable[[dict[str, Any], int], None] | None = None,
) -> list[dict[str, Any]]:
    """Every sample of ``plan`` (those already in ``stream`` are read, the others run and
    appended as they finish), ordered by sample index. ``on_sample(record, done)`` is called
    after each new sample."""
    done = read_stream(stream, plan) if stream is not None else {}
    todo = [k for k in range(plan.samples) if k not in done]
    out = None
    if stream is not None:
        stream.parent.mkdir(parents=True, exist_ok=True)
        out = stream.open("a", encoding="utf-8")
        if stream.stat().st_size == 0:
            out.write(_line(plan.header()))
            out.flush()
    try:
        if todo:
            results = (
                dask_results(job, todo, scheduler)
                if scheduler is not None
                else local_results(job, todo, workers)
            )
            for fresh in results:
                rec = json.loads(_line(fresh))  # as a resumed run reads it back
                done[int(rec["k"])] = rec
                if out is not None:
                    out.write(_line(rec))
                    out.flush()
                    os.fsync(out.fileno())
                if on_sample is not None:
                    on_sample(rec, len(done))
    finally:
        if out is not None:
            out.close()
    return [done[k] for k in sorted(done)]
