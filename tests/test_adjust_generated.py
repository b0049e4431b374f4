"""synth and synth --adjust on generated specs (issue 22): a property test over physically
plausible single-joint specs, drawn from a fixed seed.

For every spec: plain synth (``robust_design(spec, "refuse")``) and ``--adjust`` each end with a
design or with a refusal of exit code 1 or 2 and a message (never another exception); every
design written passes verify's ``sampled[...]`` and ``running[...]`` checks (run in process on
the design document as synth writes it); a refusal of plain synth names what ``--adjust``
would do, and it does that; ``--adjust`` ends as bad input only for the spec's own values; and
when ``--adjust`` finds nothing, a grid over its family (``FAMILY_GRID``, independent of the
search's rays) holds nothing either.

The specs: the same hypothesis draw (``derandomize``) of ``EXAMPLES`` seeds per chunk, each
seed a numpy generator drawing every value of the spec (``plausible_spec``: log-uniform over
ranges from bench-top actuators to large joints), so that the examples are as independent as
the seeds; the chunks spread the run over pytest-xdist's workers.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seadesign.design.acceptance import evaluate
from seadesign.design.adjustment import robust_design
from seadesign.design.document import document, dumps
from seadesign.design.family import Point, at, ceiling, changes
from seadesign.design.model import models_of
from seadesign.errors import EXIT_BAD_INPUT, ModelError, SeadesignError
from seadesign.spec.spec import Spec, validate_spec

#: Examples per chunk, and chunks (parametrised: xdist runs them on its workers).
EXAMPLES = 15
CHUNKS = 2
#: The independent check of a refusal of --adjust: region x observer scales (of the ceiling)
#: at the spec's decay rate and a quarter of it.
FAMILY_GRID = ((1.0, 0.25), (1.0, 0.5, 0.25, 0.1), (1.0, 0.5, 0.25))


def plausible_spec(seed: int) -> dict[str, Any]:
    """A single-joint spec from ``seed``: sample time 0.5, 1 or 2 ms; region and observer up
    to 0.6 / sample_time (beyond the sample-time rule's 0.5 at times); SEA parameters from
    bench-top actuators to large joints (joint side of the gearing); a torque limit in half
    of them; 14 to 23 encoder bits, no delay to one sample, differenced or measured
    velocities."""
    rng = np.random.default_rng(seed)

    def log_uniform(lo: float, hi: float) -> float:
        return float(f"{10 ** rng.uniform(math.log10(lo), math.log10(hi)):.4g}")

    T = float(rng.choice([0.0005, 0.001, 0.002]))
    w = log_uniform(0.03 / T, 0.6 / T)
    joint: dict[str, Any] = {
        "name": "j",
        "mode": "force" if rng.uniform() < 0.25 else "position",
        "nominal": {
            "motor_inertia": log_uniform(0.01, 5.0),
            "motor_damping": log_uniform(0.05, 20.0),
            "stiffness": log_uniform(50.0, 20000.0),
            "link_inertia": log_uniform(0.01, 5.0),
            "link_damping": log_uniform(0.001, 1.0),
        },
        "observer": {"bandwidth": log_uniform(0.03 / T, 0.6 / T)},
        "design": {
            "decay_rate": float(f"{rng.uniform(0.05, 0.3) * w:.3g}"),
            "min_damping": float(f"{rng.uniform(0.5, 0.9):.2g}"),
            "max_natural_frequency": w,
        },
        "disturbance_bounds": {
            "matched": log_uniform(10.0, 5000.0),
            "mismatched": log_uniform(10.0, 5000.0),
        },
    }
    if rng.uniform() < 0.5:
        joint["torque_limit"] = log_uniform(20.0, 500.0)
    implementation = {
        "encoder_bits": int(rng.integers(14, 24)),
        "max_delay": float(rng.choice([0.0, 0.5, 1.0])) * T,
        "velocity": "measured" if rng.uniform() < 0.2 else "difference",
    }
    return {
        "seadesign": 1,
        "name": "generated",
        "sample_time": T,
        "implementation": implementation,
        "joints": [joint],
    }


def outcome(spec: Spec, policy: str) -> tuple[int, Any, str]:
    """(exit code, design or None, message) of ``robust_design`` as synth maps them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return 0, robust_design(spec, policy), ""
        except SeadesignError as err:
            return err.exit_code, None, str(err)


def failed_running_checks(d: Any) -> list[str]:
    """verify's sampled[...] and running[...] on the design document synth would write."""
    from seadesign.embedded.codegen.load import discrete_joints
    from seadesign.verification.check import Session
    from seadesign.verification.running_checks import check_running, check_sampled

    doc = json.loads(dumps(document(d)))
    spec = validate_spec(doc["spec"], "design.json", doc.get("robot_urdf"))
    session = Session(spec)
    out = []
    for i, joint in enumerate(discrete_joints(doc)):
        for c in (
            check_sampled(doc, i, session, joint),
            check_running(i, session, joint, spec.name),
        ):
            if not c.passed:
                out.append(f"{c.name}: {c.detail}")
    return out


def family_holds(spec: Spec) -> list[tuple[float, float, float]]:
    """The members of ``FAMILY_GRID`` that meet every constraint."""
    top = ceiling(spec, 0)
    found = []
    for a, w, g in itertools.product(*FAMILY_GRID):
        p = Point(
            top.max_natural_frequency * w,
            top.observer_scale * g,
            top.decay_rate * a,
            top.min_damping,
        )
        if evaluate(at(spec, 0, p)[0], 0, screen=True).accepted:  # accepted: by the full design
            found.append((a, w, g))
    return found


def own_values_refused(spec: Spec) -> bool:
    """Whether the spec's own values make an untrustworthy model (bad input, exit 2)."""
    try:
        models_of(dataclasses.replace(spec, rate_problems=()))
    except ModelError:
        return True
    return False


@pytest.mark.parametrize("chunk", range(CHUNKS))
@settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(seed=st.integers(min_value=0, max_value=10**6 - 1))
def test_adjust_on_generated_specs(chunk: int, seed: int) -> None:
    data = plausible_spec(chunk * 10**6 + seed)
    spec = validate_spec(data, "generated.yaml", defer_rates=True)
    plain = outcome(spec, "refuse")
    adjusted = outcome(spec, "adjust")
    for code, d, message in (plain, adjusted):
        assert code in (0, 1, 2)
        assert (d is not None) == (code == 0)
        assert code == 0 or message
        if d is not None:
            assert failed_running_checks(d) == [], (data, d.joints[0].adjustment)
    if plain[0] == 0:  # nothing to adjust: the same design
        assert adjusted[0] == 0 and not adjusted[1].joints[0].adjustment
        return
    if adjusted[0] == EXIT_BAD_INPUT:  # only ever the spec's own values
        assert own_values_refused(spec), adjusted[2]
        return
    if adjusted[0] == 0:  # plain synth said what --adjust writes, value by value
        d = adjusted[1]
        what = changes(spec.joints[0], d.spec.joints[0])
        assert what and all(str(c) in d.joints[0].adjustment for c in what)
        assert "`synth --adjust` would write " + ", ".join(map(str, what)) in plain[2], plain[2]
    else:
        assert "`synth --adjust` finds no design either" in plain[2], plain[2]
        assert family_holds(spec) == [], (data, adjusted[2])
