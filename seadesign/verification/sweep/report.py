"""A sweep's summary (``summary``: yields, worst samples, sensitivities as one JSON document)
and its report (``report_files``: report.md, the summary and one figure of distributions per
scenario), as a design review reads them."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from seadesign.design.figures import _png, _pyplot
from seadesign.spec.spec import Spec
from seadesign.verification.sweep.stats import (
    LEVEL,
    LIMITS,
    METRICS,
    Requirement,
    infeasible_failures_text,
    sensitivities,
    significance,
    yields,
)

#: Parameters listed per metric in the report's sensitivity table.
TOP_PARAMETERS = 3


def rerun_command(spec: Spec, scenario: str, k: int, seed: int) -> str:
    return f"seadesign simulate {spec.source} --scenario {scenario} --draw {k} --seed {seed}"


def summary(
    spec: Spec,
    records: list[dict[str, Any]],
    requirements: list[Requirement],
    seed: int,
    scenarios: list[str],
    precision: str = "float64",
) -> dict[str, Any]:
    """Yields (Wilson intervals at ``LEVEL``), each requirement's worst sample with its
    parameters and the command that re-runs it, the rank correlations."""
    by_k = {int(r["k"]): r for r in records}
    ys = []
    for y in yields(records, requirements):
        d = y.as_dict()
        if y.worst_k >= 0:
            w = by_k[y.worst_k]
            d["worst"]["seeds"] = w["seeds"]
            d["worst"]["parameters"] = w["parameters"]
            d["worst"]["command"] = rerun_command(spec, y.requirement.scenario, y.worst_k, seed)
        ys.append(d)
    n = len(records)
    passed = sum(all(r.met(rec) for r in requirements) for rec in records)
    return {
        "spec": spec.source,
        "spec_sha256": spec.sha256,
        "seed": seed,
        "samples": n,
        "scenarios": scenarios,
        "precision": precision,
        "level": LEVEL,
        "all_requirements": {"passed": passed, "yield": passed / n if n else 0.0},
        "requirements": ys,
        "sensitivity_method": "spearman",
        "sensitivity_significance": significance(n) if n > 1 else None,
        "sensitivities": sensitivities(records),
    }


def _values(records: list[dict[str, Any]], scenario: str, joint: str, metric: str) -> Any:
    v = [r["scenarios"][scenario]["joints"][joint][metric] for r in records]
    return np.array([math.nan if x is None else x for x in v], dtype=np.float64)


def distribution_figure(
    records: list[dict[str, Any]], scenario: str, requirements: list[Requirement]
) -> bytes:
    """Rows: joints; columns: rms error, max error, peak torque (histograms over the samples,
    the requirement's limit as a red line)."""
    plt = _pyplot()
    joints = list(records[0]["scenarios"][scenario]["joints"])
    limit_of = {(r.joint, LIMITS[k]): v for r in requirements for k, v in r.limits.items()}
    fig, axes = plt.subplots(
        len(joints), len(METRICS), figsize=(11.0, 2.4 * len(joints) + 0.6), squeeze=False
    )
    for i, joint in enumerate(joints):
        unit = records[0]["scenarios"][scenario]["joints"][joint]["unit"]
        for j, metric in enumerate(METRICS):
            ax = axes[i][j]
            v = _values(records, scenario, joint, metric)
            finite = v[np.isfinite(v)]
            if finite.size:
                ax.hist(finite, bins=max(5, min(40, finite.size // 4)), color="tab:blue")
            lim = limit_of.get((joint, metric))
            if lim is not None:
                ax.axvline(lim, color="tab:red", lw=1.2, label="limit")
                ax.legend(fontsize=7)
            diverged = v.size - finite.size
            tail = f" ({diverged} diverged)" if diverged else ""
            u = "N m" if metric == "peak_torque" else unit
            ax.set_xlabel(f"{joint} {metric} [{u}]{tail}", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[i][0].set_ylabel("samples")
    fig.suptitle(f"{scenario}: {len(records)} samples", fontsize=9)
    fig.tight_layout()
    return _png(fig)


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f} %"


def markdown(doc: dict[str, Any], figures: list[str]) -> str:
    n = doc["samples"]
    lines = [
        f"# Sweep of {doc['spec']}",
        "",
        f"{n} actual plants drawn from `actual.uncertainty` (uniform, relative) with their "
        f"sensor-noise seeds, seed {doc['seed']}, each closed around the compiled C controller "
        f"({doc.get('precision', 'float64')}, closed-loop SIL) on "
        f"{', '.join(doc['scenarios'])}. Spec SHA-256 `{doc['spec_sha256']}`.",
        "",
        f"All requirements met by {doc['all_requirements']['passed']} of {n} samples "
        f"({_pct(doc['all_requirements']['yield'])}).",
        "",
        "## Yield per requirement",
        "",
        f"Yield = samples meeting every limit of the requirement / {n}; interval: Wilson score "
        f"at {doc['level']:.0%}. The gate of `verify --yield-draws` holds when the yield reaches "
        "`min_yield`.",
        "",
        "Reference infeasible: of the samples failing the requirement, those whose plant "
        "needs more than the joint's torque limit just to track the reference exactly, and the "
        "same among the passing ones (the base rate). There no law tracks exactly.",
        "",
        "| requirement | limits | passed | yield | interval | min_yield | gate | worst sample "
        "| reference infeasible: failed (passing) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for y in doc["requirements"]:
        limits = ", ".join(
            f"{k} {v:.3g} ({_pct(y['per_limit'][k]['yield'])})" for k, v in y["limits"].items()
        )
        lo, hi = y["interval"]
        gate = "-" if y["min_yield"] is None else ("holds" if y["holds"] else "FAILS")
        mins = "-" if y["min_yield"] is None else f"{y['min_yield']:g}"
        w = y["worst"]
        ratio = "diverged" if w["ratio"] is None else f"{w['ratio']:.3g} x {w['limit']}"
        lines.append(
            f"| {y['scenario']}.{y['joint']} | {limits} | {y['passed']}/{y['samples']} | "
            f"{_pct(y['yield'])} | {_pct(lo)} - {_pct(hi)} | {mins} | {gate} | "
            f"{w['sample']} ({ratio}) | {infeasible_failures_text(y)} |"
        )
    lines += ["", "## Worst samples", ""]
    for y in doc["requirements"]:
        w = y["worst"]
        if "parameters" not in w:
            continue
        params = ", ".join(f"{k} {v:.4g}" for k, v in w["parameters"].items())
        lines += [
            f"- {y['scenario']}.{y['joint']}: sample {w['sample']} (plant seed "
            f"{w['seeds']['plant']}, noise seed {w['seeds']['noise']}): {params}. Re-run alone: "
            f"`{w['command']}`",
        ]
    sig = doc["sensitivity_significance"]
    lines += [
        "",
        "## Sensitivities",
        "",
        "Spearman's rank correlation of each metric with each drawn parameter (monotone "
        "relations of any shape, unitless, robust to a diverged sample)"
        + (f"; |rho| > {sig:.2f} differs from 0 at ~5 % with {n} samples." if sig else "."),
        "",
        "| scenario | joint | metric | strongest parameters (rho) |",
        "|---|---|---|---|",
    ]
    for s in doc["sensitivities"]:
        top = ", ".join(
            f"{r['parameter']} {r['rho']:+.2f}" + ("" if sig and abs(r["rho"]) > sig else " (n.s.)")
            for r in s["ranked"][:TOP_PARAMETERS]
        )
        lines.append(f"| {s['scenario']} | {s['joint']} | {s['metric']} | {top or '-'} |")
    lines += ["", "## Distributions", ""]
    lines += [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def report_files(
    doc: dict[str, Any], records: list[dict[str, Any]], requirements: list[Requirement]
) -> dict[str, bytes]:
    """report.md, summary.json and ``sweep_<scenario>.png`` per scenario."""
    files: dict[str, bytes] = {}
    names = []
    for sc in doc["scenarios"]:
        name = f"sweep_{sc}.png"
        reqs = [r for r in requirements if r.scenario == sc]
        files[name] = distribution_figure(records, sc, reqs)
        names.append(name)
    files["summary.json"] = (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()
    files["report.md"] = markdown(doc, names).encode()
    return files
