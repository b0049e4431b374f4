"""The sample-time rule: the fastest pole a controller period supports.

A pole ``p`` (the observer's, or the closed loop's largest natural frequency) is accepted when
``|p| * sample_time <= MAX_POLE_SAMPLE_PRODUCT``. The rule is a spec problem of the field that
sets the pole (``spec.validate_spec``), deferrable because ``synth --adjust`` resolves it by
choosing a slower pole (``Spec.rate_problems``, ``design.adjustment``).
"""

from __future__ import annotations

import math

from seadesign.errors import Problem

#: Largest |pole| * sample_time accepted for the observer and for the closed loop. At 0.5 the
#: sampling rate is 4*pi ~ 12.6 times the pole frequency; the discrete observer (trapezoidal
#: integration) is then still within a few per cent of the continuous design, whereas beyond
#: ~1 the discretised observer departs qualitatively from the continuous one (see the notes,
#: section 3). Faster observers need a shorter sample time.
MAX_POLE_SAMPLE_PRODUCT = 0.5


def round_down(x: float, digits: int = 3) -> float:
    """``x`` rounded towards zero to ``digits`` significant digits (a limit safe to follow)."""
    if x <= 0:
        return x
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(x / scale * (1 + 1e-12)) * scale


def rate_limit(sample_time: float) -> float:
    """The fastest pole (rad/s, to 3 digits, rounded down) the sample time supports."""
    return round_down(MAX_POLE_SAMPLE_PRODUCT / sample_time)


def check_rate(
    path: str, what: str, omega: float, sample_time: float, problems: list[Problem]
) -> None:
    product = omega * sample_time
    if product > MAX_POLE_SAMPLE_PRODUCT:
        problems.append(
            Problem(
                path,
                f"sample_time {sample_time:g} s cannot support {what} {omega:g} rad/s: need "
                f"|pole| * sample_time <= {MAX_POLE_SAMPLE_PRODUCT:g} "
                f"(sample_time <= {round_down(MAX_POLE_SAMPLE_PRODUCT / omega):g} s, or a slower "
                f"pole <= {rate_limit(sample_time):g} rad/s, as `synth --adjust` chooses), got "
                f"{product:.6g}",
            )
        )
