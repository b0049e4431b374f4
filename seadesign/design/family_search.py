"""The search of a joint's family (``family``) for a design that meets every constraint of the
loop that runs (``acceptance``): what ``synth --adjust`` writes, and what a refusal says it
would write.

What it chooses (lexicographically): the spec's own decay rate if a member at it holds, else
half of it, else a quarter (``DECAY_LEVELS``: a lower decay rate also lowers a defaulted
``min_decay_rate``, the requirement a slow loop fails); at that decay rate, the first of three
directions along which a member holds (``RAYS``), each a ray from the fastest member (the
ceiling: the spec's values brought within the sample-time rule) in logarithmic coordinates,

1. the region slowed alone (``max_natural_frequency`` by ``s``, the observer kept: the
   estimation errors the ultimate bound grows with scale as ``1 / g^3``);
2. the region slowed by ``s`` and the observer by ``sqrt(s)`` (what the encoders' noise torque
   asks for: it falls with the gains, the region's much faster than the observer's);
3. both by ``s`` (their ratio kept);

and on that ray the largest ``s`` that holds: a scan down from 1 in steps of ``SCALE_RATIO``
to ``SCALE_MIN``, then ``BISECTIONS`` bisections of the last step. A ray stops where a slower
member cannot do better: a loop that is stable but decays too slowly, a region that cannot be
met, an ellipsoid that does not cover the torque limit. A lowered decay rate at or
below a ``min_decay_rate`` the spec sets is not tried. The minimum damping is kept,
but where the region itself cannot be met, that member is tried once more with it halved.

Why this one (measured on 40 generated specs, the 27 plain synth refused, against a dense
grid of 8 x 8 region x observer scales at the three decay rates: docs/engineering-notes.md):
the common scale alone (the search before) finds a design for 16 of the 19 specs where the grid
has one; the three rays find all 19, in ~12 designs per spec (the grid: ~130), with the
certified ultimate bound within a median factor 1.7 of the grid's best. Whether a member holds
is not monotone in any direction (too fast a design breaks under the delay, too slow a one
misses the decay rate at the tolerance corners, and a slow observer can destabilise a fast
region), so the search can only be as complete as its rays: the refusal that it finds nothing
says so, and names what the closest member fails and the assumption whose relaxation would
make it hold (``relaxation``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from seadesign.design.acceptance import CONSTRAINTS, Verdict, evaluate
from seadesign.design.family import Change, Point, at, ceiling, written
from seadesign.spec.spec import Spec

#: Decay rates tried, as fractions of the spec's, in order.
DECAY_LEVELS = (1.0, 0.5, 0.25)
#: The rays: exponents of ``s`` on the region's and the observer's scale.
RAYS = ((1.0, 0.0), (1.0, 0.5), (1.0, 1.0), (0.0, 1.0))
#: Scan of a ray: each step multiplies ``s`` by this, down to ``SCALE_MIN`` (a region 25 times
#: slower than asked is not an adjustment).
SCALE_RATIO = 0.5
SCALE_MIN = 0.04
#: Bisections of the last step (a ratio of 2 shrinks to 1.09).
BISECTIONS = 3
#: Bisections of a step the scan jumped from a diverging loop to one that decays too slowly.
BAND_BISECTIONS = 3
#: The damping's relaxation where the region cannot be met.
DAMPING_RELAXATION = 0.5


@dataclass(frozen=True)
class Adjusted:
    """The member the search chose: its spec, design, what changed and what bound it."""

    point: Point
    spec: Spec
    verdict: Verdict
    changes: tuple[Change, ...]
    #: The constraints that stopped it from being faster: the next faster member's verdict on
    #: its ray and, when the decay rate was lowered, the best verdict at the higher one.
    bound_by: tuple[str, ...]


@dataclass(frozen=True)
class SearchResult:
    adjusted: Adjusted | None
    #: Every member judged, in order.
    trail: tuple[tuple[Point, Verdict], ...]
    #: When nothing holds: the member that came nearest (``closest``), judged by its full
    #: design.
    nearest: tuple[Point, Verdict] | None = None

    def closest(self) -> tuple[Point, Verdict] | None:
        """The member that came nearest to holding: the furthest in the order the constraints
        are judged, then the nearest to meeting the one it fails."""
        if not self.trail:
            return None
        return max(
            self.trail, key=lambda pv: (CONSTRAINTS.index(pv[1].constraint), pv[1].closeness)
        )


class _Judge:
    """Judges members of joint ``index``'s family once each (the same rounded values, the same
    design), remembering the order."""

    def __init__(self, spec: Spec, index: int, known: tuple[tuple[Point, Verdict], ...]) -> None:
        self.spec, self.index = spec, index
        j = spec.joints[index]
        self.memo: dict[tuple[float, float, float, float], Verdict] = {
            written(j, p): v for p, v in known
        }
        self.trail: list[tuple[Point, Verdict]] = list(known)
        self.returned: list[Verdict] = []  # every verdict returned, judged now or before

    def __call__(self, p: Point) -> Verdict:
        k = written(self.spec.joints[self.index], p)
        if k not in self.memo:
            v = evaluate(at(self.spec, self.index, p)[0], self.index, screen=True)
            if v.constraint == "region" and p.decay_rate < p.max_natural_frequency:
                v = self._with_less_damping(p, v)
            self.memo[k] = v
            self.trail.append((p, v))
        self.returned.append(self.memo[k])
        return self.memo[k]

    def full(self, p: Point) -> Verdict:
        """``p``'s verdict by its full design (what a message quotes): the one judged, unless
        a screening design judged it (``acceptance.evaluate``)."""
        v = self(p)
        if not v.screened:
            return v
        w = evaluate(at(self.spec, self.index, p)[0], self.index)
        self.memo[written(self.spec.joints[self.index], p)] = w
        return w

    def _with_less_damping(self, p: Point, v: Verdict) -> Verdict:
        q = replace(p, min_damping=DAMPING_RELAXATION * p.min_damping)
        w = evaluate(at(self.spec, self.index, q)[0], self.index, screen=True)
        return w if w.accepted else v


def _member(top: Point, s: float, ray: tuple[float, float], decay: float) -> Point:
    ew, eg = ray
    return Point(
        top.max_natural_frequency * s**ew, top.observer_scale * s**eg, decay, top.min_damping
    )


def _stops(v: Verdict) -> bool:
    """A verdict past which a slower member on the same ray cannot do better."""
    return v.too_slow or v.constraint in ("region", "coverage", "tracking")


def _scan(
    judge: Callable[[Point], Verdict], top: Point, ray: tuple[float, float], decay: float
) -> tuple[Point, Verdict, Point | None, Verdict | None] | None:
    """The ray's largest member that holds (scan, then bisection), with the failing member
    just faster than it (None if the ray's first member holds)."""
    s, failing = 1.0, None
    while s >= SCALE_MIN:
        p = _member(top, s, ray, decay)
        v = judge(p)
        if v.accepted:
            break
        if _stops(v):
            inside = _band(judge, top, ray, decay, failing, s, v)
            if inside is None:
                return None
            s, p, v = inside
            break
        failing = (s, p, v)
        s *= SCALE_RATIO
    else:
        return None
    if failing is None:
        return p, v, None, None
    hi, fp, fv = failing
    lo = s
    for _ in range(BISECTIONS):
        mid = math.sqrt(lo * hi)
        q = _member(top, mid, ray, decay)
        w = judge(q)
        if w.accepted:
            lo, p, v = mid, q, w
        else:
            hi, fp, fv = mid, q, w
    return p, v, fp, fv


def _too_fast(v: Verdict) -> bool:
    """A failure a slower member can mend: a loop that diverges, or too much noise torque."""
    return (v.constraint == "sampled" and not v.too_slow) or v.constraint == "noise"


def _band(
    judge: Callable[[Point], Verdict],
    top: Point,
    ray: tuple[float, float],
    decay: float,
    failing: tuple[float, Point, Verdict] | None,
    s: float,
    v: Verdict,
) -> tuple[float, Point, Verdict] | None:
    """A member that holds between one too fast (``failing``: it diverges or saturates on
    noise) and the next step's, which a slower member cannot mend (``v`` at ``s``: it decays
    too slowly, cannot follow the running bench, or does not cover the torque limit): the band
    a step of the scan can jump over (measured: a diagonal that diverged at 0.6 of the ceiling
    and decayed too slowly at 0.36 held at 0.5). Bisection on which of the two it fails like,
    ``BAND_BISECTIONS`` times; None if it finds none."""
    if failing is None or not _too_fast(failing[2]) or v.constraint == "region":
        return None
    hi, lo = failing[0], s
    for _ in range(BAND_BISECTIONS):
        mid = math.sqrt(lo * hi)
        q = _member(top, mid, ray, decay)
        w = judge(q)
        if w.accepted:
            return mid, q, w
        if _too_fast(w):
            hi = mid
        else:
            lo = mid
    return None


def _eased_by_decay(v: Verdict) -> bool:
    """A failure a lower decay rate can mend: a loop that decays too slowly (a defaulted
    ``min_decay_rate`` follows the decay rate), a region with no room for the poles, or the
    running bench (its phases last the settling time the decay rate certifies). A loop that
    diverges under the delay does the same at any decay rate (measured: its spectral radius
    agreed to 5 digits at the three rates)."""
    return v.too_slow or v.constraint in ("region", "tracking")


def _describe(spec: Spec, index: int, p: Point, v: Verdict) -> str:
    values = ", ".join(str(c) for c in at(spec, index, p)[1]) or "the spec's values"
    return f"at {values}: {v.constraint}: {v.detail}"


def search(spec: Spec, index: int, known: tuple[tuple[Point, Verdict], ...] = ()) -> SearchResult:
    """Search joint ``index``'s family (module docstring); ``known`` verdicts are not judged
    again (the spec's own design, judged by its first pass)."""
    judge = _Judge(spec, index, known)
    top = ceiling(spec, index)
    bound_by: list[str] = []
    for level in DECAY_LEVELS:
        decay = level * top.decay_rate
        fastest = _member(top, 1.0, RAYS[0], decay)
        required = at(spec, index, fastest)[0].joints[index].implementation.min_decay_rate
        if level < 1.0 and decay <= required:
            break  # below a min_decay_rate the spec sets: a lower decay rate cannot hold it
        start = len(judge.returned)
        found = [f for f in (_scan(judge, top, ray, decay) for ray in RAYS) if f is not None]
        if found:
            p, v, fp, fv = min(found, key=lambda f: f[1].bound)
            out, changes = at(spec, index, p)
            if fp is not None and fv is not None:
                bound_by.insert(0, _describe(spec, index, fp, judge.full(fp)))
            return SearchResult(Adjusted(p, out, v, changes, tuple(bound_by)), tuple(judge.trail))
        bound_by.append(
            f"no member at decay_rate {decay:g} rad/s holds (the fastest "
            + _describe(spec, index, fastest, judge.full(fastest))
            + ")"
        )
        if not any(_eased_by_decay(v) for v in judge.returned[start:]):
            break
    near = SearchResult(None, tuple(judge.trail)).closest()
    if near is not None:
        near = (near[0], judge.full(near[0]))
        if near[1].accepted:  # its screening design failed it: the full one is the design
            out, changes = at(spec, index, near[0])
            return SearchResult(
                Adjusted(near[0], out, near[1], changes, tuple(bound_by)), tuple(judge.trail)
            )
    return SearchResult(None, tuple(judge.trail), near)
