"""``seadesign check SPEC``: validate a spec and print a one-screen summary."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from seadesign.cli.common import guarded, say, table


def check(
    spec: Annotated[
        Path, typer.Argument(help="Spec file (YAML).", metavar="SPEC", show_default=False)
    ],
) -> None:
    """Validate SPEC (format, physics, numerical conditioning) and print a summary."""
    with guarded():
        from seadesign.design.model import models_of
        from seadesign.spec.implementation import describe_implementation
        from seadesign.spec.spec import load_spec

        s = load_spec(spec)
        models = models_of(s)
    say(f"{spec}: valid seadesign spec '{s.name}' (sha256 {s.sha256[:16]})")
    if s.description:
        say(f"  {s.description}")
    say(f"sample time {s.sample_time:g} s ({1 / s.sample_time:g} Hz), {len(s.joints)} joint(s)")
    rows = []
    for j, m in zip(s.joints, models, strict=True):
        n = j.nominal
        locked = math.sqrt(n.stiffness / n.motor_inertia)  # link held still
        free = math.sqrt(n.stiffness * (1 / n.motor_inertia + 1 / n.link_inertia))
        fastest = max(abs(p) for p in j.observer.poles)
        obs = (
            f"(s+{j.observer.bandwidth:g})^3"
            if j.observer.bandwidth is not None
            else ", ".join(
                f"{p.real:g}{p.imag:+g}j" if p.imag else f"{p.real:g}" for p in j.observer.poles
            )
        )
        rows.append(
            [
                j.name,
                j.mode.value,
                f"{locked:.4g}/{free:.4g}",
                obs,
                f"{fastest * s.sample_time:.3g}",
                f"{j.design.decay_rate:g}/{j.design.min_damping:g}/{j.design.max_natural_frequency:g}",
                f"{j.disturbance_bounds.matched:g}/{j.disturbance_bounds.mismatched:g}",
                f"{m.ctrb_condition:.2g}/{m.T_condition:.2g}",
            ]
        )
    say(
        table(
            [
                "joint",
                "mode",
                "w_locked/w_free",
                "observer",
                "|p|Ts",
                "alpha/zeta/w_max",
                "d3 m/mm",
                "cond C/T",
            ],
            rows,
        )
    )
    say(
        "units: rad/s; w_locked = sqrt(k/J) (link held), w_free = sqrt(k (1/J + 1/m)); "
        "d3 = bound on the disturbances' third derivative [N m/s^3]"
    )
    seen: set[str] = set()
    for j in s.joints:
        text = describe_implementation(j.implementation)
        if text not in seen:
            who = [k.name for k in s.joints if describe_implementation(k.implementation) == text]
            say(f"implementation ({', '.join(who)}): {text}")
            seen.add(text)
    for note in s.notes:
        say(note)
    for j in s.joints:
        if j.design.decay_rate >= j.design.max_natural_frequency:
            say(
                f"warning: joint {j.name}: no pole has Re <= -{j.design.decay_rate:g} and "
                f"|s| <= {j.design.max_natural_frequency:g}: synth will fail on this region"
            )
