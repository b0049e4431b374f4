"""``sweep``: a robustness campaign over the spec's ``actual.uncertainty`` (``Sweep``).

Each draw is an actual plant drawn from the uncertainty box (and sensor-noise seeds), closed
around the compiled C controller on the chosen scenarios; per requirement the yield with its
Wilson score interval, the worst draw and the parameters the metrics depend on most.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seadesign.spec.spec import Spec


@dataclass(frozen=True)
class Yield:
    """One requirement's yield over the sweep: ``passed`` of ``draws``, the 95 % Wilson
    interval, its ``min_yield`` (None if it has none) and the worst draw's index."""

    requirement: str
    passed: int
    draws: int
    fraction: float
    interval: tuple[float, float]
    min_yield: float | None
    worst_draw: int | None


@dataclass(frozen=True)
class Sweep:
    """A finished sweep: its ``summary`` document (what ``sweep --report`` writes as
    summary.json), its per-draw ``records`` and its requirements."""

    summary: dict[str, Any]
    records: list[dict[str, Any]] = field(repr=False)
    requirements: list[Any] = field(repr=False)

    @property
    def yields(self) -> list[Yield]:
        out = []
        for y in self.summary["requirements"]:
            lo, hi = y["interval"]
            out.append(
                Yield(
                    f"{y['scenario']}.{y['joint']}",
                    int(y["passed"]),
                    int(y["samples"]),
                    float(y["yield"]),
                    (float(lo), float(hi)),
                    y["min_yield"],
                    y["worst"].get("sample"),
                )
            )
        return out

    def to_json(self) -> str:
        return json.dumps(self.summary, indent=1, sort_keys=True) + "\n"

    def write_report(self, directory: str | Path) -> list[Path]:
        """Write report.md, summary.json and the distributions' figures into ``directory``."""
        from seadesign.outputs import write_files
        from seadesign.verification.sweep.report import report_files

        return write_files(
            Path(directory), report_files(self.summary, self.records, self.requirements)
        )

    def __repr__(self) -> str:
        a = self.summary["all_requirements"]
        return (
            f"<Sweep {self.summary['spec']!r}: {self.summary['samples']} "
            f"draws, all requirements met on {a['passed']} ({100 * a['yield']:.1f} %)>"
        )


def sweep(
    spec: Spec | str | Path,
    draws: int,
    scenarios: Sequence[str] | None = None,
    *,
    seed: int | None = None,
    stream: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    precision: str = "float64",
    on_draw: Callable[[dict[str, Any], int], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> Sweep:
    """Draw ``draws`` actual plants of ``spec`` (seed: ``seed``, else ``actual.seed``) and
    run ``scenarios`` (names; None: all) on each, on ``workers`` local processes (default one
    per core; 1: this process) or on the Dask ``scheduler`` (``tcp://HOST:PORT``). ``stream``:
    a JSON-lines file the draws are written to as they finish, and resumed from. ``precision``:
    of the compiled controller (``float64`` as verify's closed loops, ``float32`` as firmware).
    ``on_draw(record, done)`` and ``on_start(already)`` report progress."""
    from seadesign.api.simulation import chosen_scenarios
    from seadesign.cores import available_cores
    from seadesign.errors import Problem, SpecError
    from seadesign.spec.spec import load_spec
    from seadesign.verification.sweep import campaign

    if draws <= 0:
        raise SpecError([Problem("draws", f"must be a positive integer, got {draws}")])
    if workers is not None and workers <= 0:
        raise SpecError([Problem("workers", f"must be a positive integer, got {workers}")])
    s = spec if isinstance(spec, Spec) else load_spec(spec)
    if not s.scenarios:
        raise SpecError([Problem("scenarios", "the spec defines no scenarios")], s.source)
    chosen, _ = chosen_scenarios(s, scenarios)
    from seadesign.sim.sweep_samples import uncertainty

    uncertainty(s)
    n = workers if workers is not None else available_cores()
    seed_ = seed if seed is not None else s.actual_seed
    out = Path(stream) if stream is not None else None
    c = campaign(s, chosen, draws, seed_, out, n, scheduler, on_draw, on_start, precision)
    return Sweep(c.summary, c.records, c.requirements)
