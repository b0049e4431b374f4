"""``simulate``: a spec's scenarios in closed loop on its actual plant (``Simulation``).

The plant is the spec's actual one (robot, payloads, friction, hysteresis, contact, sensors);
the primary controller is the arm-level law of ``robot.control`` on position scenarios, else
the paper's law per joint (Eqs. 9-18); ``baselines`` adds the PID and conventional DOb.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from seadesign.spec.spec import Spec

if TYPE_CHECKING:
    from seadesign.sim.runs import Run
    from seadesign.spec.scenarios import Scenario


@dataclass(frozen=True)
class Simulation:
    """The runs of one simulation (one per scenario and controller), of ``spec``; ``defaulted``
    when the spec has no scenarios and the default step and sine ran instead
    (``sim.default_scenarios``)."""

    spec: Spec
    runs: tuple[Run, ...]
    defaulted: bool = False

    @property
    def metrics(self) -> dict[str, Any]:
        """``{"scenarios": {S: {"controllers": {C: {"joints": {J: {...}}}}}}}`` (null where a
        run diverged): what ``simulate --json`` writes."""
        from seadesign.sim.runs import metrics_document

        return metrics_document(list(self.runs))

    def to_json(self) -> str:
        return json.dumps(self.metrics, indent=1, sort_keys=True, allow_nan=False) + "\n"

    def write_report(self, directory: str | Path) -> list[Path]:
        """Write report.md and its figures into ``directory`` (atomically)."""
        from seadesign.outputs import write_files
        from seadesign.sim.report import report_files

        return write_files(Path(directory), report_files(self.spec, list(self.runs)))

    def write_rrd(self, path: str | Path) -> list[Path]:
        """The rerun recordings: ``path`` itself for a single run, else one per scenario and
        controller, ``<stem>_<scenario>_<controller>.rrd`` next to it."""
        from seadesign.sim.trace import write_rrd

        p, written = Path(path), []
        for r in self.runs:
            name = f"{p.stem}_{r.scenario.name}_{r.result.controller}.rrd"
            target = p if len(self.runs) == 1 else p.with_name(name)
            write_rrd(r.result, target)
            written.append(target)
        return written

    def __repr__(self) -> str:
        names = ", ".join(f"{r.scenario.name}/{r.result.controller}" for r in self.runs)
        return f"<Simulation {self.spec.name!r}: {len(self.runs)} run(s): {names}>"


def simulate(
    spec: Spec | str | Path,
    scenarios: Sequence[str] | None = None,
    *,
    baselines: bool = False,
    engine: str = "casadi",
    draw: int | None = None,
    seed: int | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> Simulation:
    """Simulate ``scenarios`` of ``spec`` (names; None: every scenario, or the default step
    and sine where the spec defines none) with the primary controller, and with
    ``baselines`` the baselines too. ``engine``: ``casadi`` (our model, RK4) or ``mujoco``.
    ``draw``: run draw K of a sweep (its drawn plant and noise; ``seed``: the sweep's seed,
    default the spec's ``actual.seed``). ``progress(label, fraction)`` is called as runs go.

    >>> import seadesign as sd
    >>> sim = sd.simulate("specs/bench_sea.yaml")
    >>> sim.defaulted, [r.scenario.name for r in sim.runs]
    (True, ['default_step', 'default_sine'])
    """
    from seadesign.api.engines import require_engine
    from seadesign.sim.runs import run_scenarios

    require_engine(engine)
    s = drawn_spec(spec, draw, seed)
    chosen, defaulted = chosen_scenarios(s, scenarios)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_scenarios(s, chosen, None, progress, baselines, engine)
    return Simulation(s, tuple(runs), defaulted)


def drawn_spec(spec: Spec | str | Path, draw: int | None, seed: int | None) -> Spec:
    """The spec, or with ``draw`` K the one with sweep draw K's plant and noise seeds
    (``sim.sweep_samples.sample_spec``; the sweep's seed: ``seed``, else actual.seed)."""
    from seadesign.errors import Problem, SpecError
    from seadesign.spec.spec import load_spec

    s = spec if isinstance(spec, Spec) else load_spec(spec)
    if draw is None:
        return s
    from seadesign.sim.sweep_samples import sample_spec, uncertainty

    if draw < 0:
        raise SpecError([Problem("draw", f"must be >= 0, got {draw}")])
    uncertainty(s)
    return sample_spec(s, seed if seed is not None else s.actual_seed, draw)


def chosen_scenarios(spec: Spec, names: Sequence[str] | None) -> tuple[list[Scenario], bool]:
    """The scenarios named (in the spec's order; an unknown name is a ``SpecError``), every
    scenario for None, and the default ones where the spec has none (then True)."""
    from seadesign.errors import Problem, SpecError

    if not spec.scenarios:
        if names:
            raise SpecError([Problem("scenarios", "the spec defines no scenarios")], spec.source)
        from seadesign.sim.default_scenarios import default_scenarios

        return list(default_scenarios(spec)), True
    known = [sc.name for sc in spec.scenarios]
    unknown = [n for n in names or () if n not in known]
    if unknown:
        message = f"unknown scenario {', '.join(unknown)} (the spec has: {', '.join(known)})"
        raise SpecError([Problem("scenarios", message)], spec.source)
    return [sc for sc in spec.scenarios if names is None or sc.name in names], False
