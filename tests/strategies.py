"""Hypothesis strategies: admissible joints (parameters, observer, pole region) over wide ranges."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from seadesign.spec.spec import DesignRegion, NominalParameters


def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(min_value=lo, max_value=hi, allow_nan=False).map(lambda x: 10.0**x)


#: SEA parameters from bench-top actuators to large joints (joint side of the gearing).
nominal_parameters = st.builds(
    NominalParameters,
    motor_inertia=log_uniform(-2.0, 1.0),
    motor_damping=log_uniform(-3.0, 1.5),
    stiffness=log_uniform(2.0, 6.0),
    link_inertia=log_uniform(-2.5, 0.5),
    link_damping=log_uniform(-4.0, 0.0),
)


@st.composite
def regions(draw: Any) -> DesignRegion:
    w_max = draw(log_uniform(0.5, 3.0))
    return DesignRegion(
        decay_rate=draw(st.floats(min_value=0.02, max_value=0.4)) * w_max,
        min_damping=draw(st.floats(min_value=0.0, max_value=0.99)),
        max_natural_frequency=w_max,
    )
