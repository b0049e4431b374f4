"""The refusal's account of a mode no arm-level gains damp (``design.arm.gain_limits``): the
position and velocity paths' lags against the sampled chain's exact frequency response."""

from __future__ import annotations

import numpy as np
import pytest

from seadesign.spec.spec import validate_spec
from tests.conftest import spec_data

#: Agreement of the closed-form lags with the frequency response (both exact; round-off only).
LAG_TOL = 1e-9


@pytest.mark.parametrize("velocity", ["difference", "measured"])
def test_path_lags_are_the_sampled_chains_phase(velocity: str) -> None:
    """``path_lags`` against the phase of ``e^{-jwd}`` (delay), the zero-order hold's
    ``(1 - e^{-jwT}) / (jwT)`` and, for differenced velocities, ``(1 - e^{-jwT}) / T`` with
    the filter ``(1 - a) / (1 - a e^{-jwT})`` against the derivative ``jw``."""
    from seadesign.design.arm.gain_limits import path_lags

    data = spec_data("planar3")
    impl = {"velocity": velocity, "max_delay": 0.0007}
    if velocity == "difference":
        impl["velocity_filter"] = 1500.0
    data["implementation"] = impl
    spec = validate_spec(data)
    T, d = spec.sample_time, 0.0007
    for w in np.linspace(10.0, 0.95 * np.pi / T, 9):
        e = np.exp(-1j * w * T)
        position = np.exp(-1j * w * d) * (1 - e) / (1j * w * T)
        rate = position
        if velocity == "difference":
            a = np.exp(-1500.0 * T)
            rate = position * ((1 - e) / T) * (1 - a) / (1 - a * e) / (1j * w)
        p, v = path_lags(spec, 0, float(w))
        # the lags as angles of the unit phasors (no wrap: each is below 2 pi here)
        assert np.exp(-1j * p) == pytest.approx(position / abs(position), abs=LAG_TOL)
        assert np.exp(-1j * v) == pytest.approx(rate / abs(rate), abs=LAG_TOL)
    assert (velocity == "measured") == (p == v)
