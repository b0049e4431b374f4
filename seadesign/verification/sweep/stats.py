"""What a sweep's samples say: yields with confidence intervals, worst samples, sensitivities.

* **Yield** of a requirement (one ``requirements[]`` entry of a scenario: one joint, one or
  more limits) = the fraction of samples whose metrics meet every limit of it; a null metric
  (a diverged run) meets none. Each limit's own yield is reported beside it.
* **Confidence interval**: the Wilson score interval at ``LEVEL``. The normal-approximation
  (Wald) interval collapses to a width of zero at 0 or N passes, exactly where a campaign that
  passes lands; Wilson's stays inside [0, 1] and keeps its coverage close to the stated level
  down to a few tens of samples (Brown, Cai & DasGupta 2001).
* **Worst sample** of a requirement: the one with the largest ``metric / limit`` over its limits.
* **Failures with an infeasible reference**: of the samples failing a requirement, those whose
  drawn plant needs more than the joint's torque limit just to track the reference exactly
  (``reference_over_limit_time > 0``, ``sim.metrics``), beside the same count among the samples
  that pass (the base rate: an infeasible reference is not by itself a failure). There no law
  tracks exactly, and ``sim.torque_bound`` bounds the error a law without preview must leave.
* **Sensitivities**: Spearman's rank correlation of each metric with each drawn parameter. It
  measures a monotone relation whatever its shape and scale (an error that grows like 1/k or
  stays flat until a mode loses damping), is unitless so parameters compare directly, and one
  diverged sample moves it by one rank instead of dominating a least-squares slope. Values
  beyond ``~1.96 / sqrt(N - 1)`` differ from zero at about the 5 % level (the large-sample
  null distribution); smaller ones are noise of this many samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

from seadesign.spec.scenarios import Scenario

#: Confidence level of the yields' intervals.
LEVEL = 0.95
#: Requirement keys and the metric each limits (as ``loop_checks.REQUIREMENTS``).
LIMITS = {
    "max_error": "max_error",
    "rms_error": "rms_error",
    "settling_time": "settling_time",
    "max_torque": "peak_torque",
    "max_saturation_time": "saturation_time",
}
#: Metrics whose distributions and sensitivities a sweep reports.
METRICS = ("rms_error", "max_error", "peak_torque")


def wilson(passed: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``passed / n`` at ``level``."""
    if n <= 0:
        return (0.0, 1.0)
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    p = passed / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Requirement:
    """One ``requirements[]`` entry of a scenario: a joint's limits and its minimum yield."""

    scenario: str
    joint: str
    limits: dict[str, float]
    min_yield: float | None

    @property
    def label(self) -> str:
        return f"{self.scenario}.{self.joint}"

    def ratios(self, record: dict[str, Any]) -> dict[str, float]:
        """``metric / limit`` per limit of this requirement in a sample (inf for null)."""
        got = record["scenarios"][self.scenario]["joints"][self.joint]
        out = {}
        for key, limit in self.limits.items():
            value = got[LIMITS[key]]
            if value is None or not math.isfinite(value):
                out[key] = math.inf
            elif limit == 0.0:
                out[key] = 0.0 if value == 0.0 else math.inf
            else:
                out[key] = value / limit
        return out

    def met(self, record: dict[str, Any]) -> bool:
        return all(r <= 1.0 for r in self.ratios(record).values())


def requirements_of(scenarios: list[Scenario]) -> list[Requirement]:
    return [
        Requirement(
            sc.name,
            r["joint"],
            {k: float(r[k]) for k in LIMITS if k in r},
            r.get("min_yield"),
        )
        for sc in scenarios
        for r in sc.requirements
    ]


def sample_passes(record: dict[str, Any], requirements: list[Requirement]) -> bool:
    """Every requirement met by one sample (a campaign's 'yield so far' counts these)."""
    return all(r.met(record) for r in requirements)


@dataclass(frozen=True)
class Yield:
    requirement: Requirement
    passed: int
    n: int
    interval: tuple[float, float]
    per_limit: dict[str, tuple[int, float]]  # limit -> (passed, yield)
    worst_k: int
    worst_ratio: float
    worst_limit: str
    infeasible_failures: int = 0  # failing samples whose reference needs more than the limit
    infeasible_passes: int = 0  # passing samples whose reference needs more than the limit

    @property
    def value(self) -> float:
        return self.passed / self.n if self.n else 0.0

    @property
    def gated(self) -> bool:
        return self.requirement.min_yield is not None

    @property
    def holds(self) -> bool:
        """The gate of ``verify --yield-draws``: the measured yield reaches ``min_yield``."""
        m = self.requirement.min_yield
        return m is None or self.value >= m

    def as_dict(self) -> dict[str, Any]:
        r = self.requirement
        return {
            "scenario": r.scenario,
            "joint": r.joint,
            "limits": r.limits,
            "min_yield": r.min_yield,
            "passed": self.passed,
            "samples": self.n,
            "yield": self.value,
            "interval": list(self.interval),
            "level": LEVEL,
            "per_limit": {k: {"passed": p, "yield": y} for k, (p, y) in self.per_limit.items()},
            "worst": {
                "sample": self.worst_k,
                "limit": self.worst_limit,
                "ratio": self.worst_ratio if math.isfinite(self.worst_ratio) else None,
            },
            "holds": self.holds,
            "failures_with_infeasible_reference": self.infeasible_failures,
            "passes_with_infeasible_reference": self.infeasible_passes,
        }


def yields(records: list[dict[str, Any]], requirements: list[Requirement]) -> list[Yield]:
    """The yield of each requirement over ``records`` (one per sample)."""
    out = []
    n = len(records)
    for req in requirements:
        ratios = [req.ratios(rec) for rec in records]
        met = [all(v <= 1.0 for v in r.values()) for r in ratios]
        passed = sum(met)
        per_limit = {}
        for key in req.limits:
            p = sum(r[key] <= 1.0 for r in ratios)
            per_limit[key] = (p, p / n if n else 0.0)
        worst_k, worst_ratio, worst_limit = -1, -math.inf, ""
        infeasible = [_infeasible(rec, req) for rec in records]
        bad_infeasible = sum(i and not m for i, m in zip(infeasible, met, strict=True))
        good_infeasible = sum(i and m for i, m in zip(infeasible, met, strict=True))
        for rec, r in zip(records, ratios, strict=True):
            key = max(r, key=r.__getitem__) if r else ""
            value = r[key] if r else -math.inf
            if value > worst_ratio:
                worst_k, worst_ratio, worst_limit = int(rec["k"]), value, key
        out.append(
            Yield(
                req,
                passed,
                n,
                wilson(passed, n),
                per_limit,
                worst_k,
                worst_ratio,
                worst_limit,
                bad_infeasible,
                good_infeasible,
            )
        )
    return out


def _infeasible(record: dict[str, Any], req: Requirement) -> bool:
    over = record["scenarios"][req.scenario]["joints"][req.joint].get("reference_over_limit_time")
    return bool(over)


def _ranks(x: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Ranks with ties averaged (as Spearman's coefficient needs)."""
    from scipy.stats import rankdata

    return np.asarray(rankdata(x), dtype=np.float64)


def spearman(x: list[float], y: list[float]) -> float | None:
    """Spearman's rank correlation (None if either side is constant or has a null)."""
    a = np.array(x, dtype=np.float64)
    b = np.array([math.nan if v is None else v for v in y], dtype=np.float64)
    if a.size < 3 or not (np.isfinite(a).all() and np.isfinite(b).all()):
        return None
    ra, rb = _ranks(a), _ranks(b)
    if np.ptp(ra) == 0.0 or np.ptp(rb) == 0.0:
        return None
    return float(np.corrcoef(ra, rb)[0, 1])


def significance(n: int) -> float:
    """|rho| beyond which a rank correlation of ``n`` samples differs from 0 at ~5 %."""
    return 1.96 / math.sqrt(n - 1) if n > 1 else math.inf


def sensitivities(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, joint and metric (``METRICS``): every drawn parameter's rank correlation,
    strongest first."""
    if not records:
        return []
    names = sorted(records[0]["parameters"])
    out = []
    for scenario, run in records[0]["scenarios"].items():
        for joint in run["joints"]:
            for metric in METRICS:
                y = [r["scenarios"][scenario]["joints"][joint][metric] for r in records]
                rows = []
                for p in names:
                    rho = spearman([r["parameters"][p] for r in records], y)
                    if rho is not None:
                        rows.append({"parameter": p, "rho": rho})
                rows.sort(key=lambda row: -abs(row["rho"]))
                out.append({"scenario": scenario, "joint": joint, "metric": metric, "ranked": rows})
    return out


def infeasible_failures_text(y: dict[str, Any]) -> str:
    """``"x/f (y/p passing)"``: of the ``f`` samples failing a requirement (``Yield.as_dict``),
    the ``x`` whose reference is infeasible on their plant, and of the ``p`` passing, the ``y``;
    ``?`` for a summary written without the counts."""
    failed, passed = y["samples"] - y["passed"], y["passed"]
    bad = y.get("failures_with_infeasible_reference")
    good = y.get("passes_with_infeasible_reference")
    if bad is None or good is None:
        return "?"
    return f"{bad}/{failed} ({good}/{passed} passing)"
