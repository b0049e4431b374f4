"""Discrete controllers from a ``design.json`` (the numbers as written, not recomputed)."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from seadesign.design.controller import DiscreteJoint
from seadesign.design.document import DESIGN_FORMAT_VERSION, DISCRETE_FIELDS
from seadesign.errors import Problem, SpecError
from seadesign.spec.loading import read_text
from seadesign.spec.spec import Mode


def _num(v: Any) -> float:
    if v == "inf":
        return math.inf
    if v == "-inf":
        return -math.inf
    return float(v)


def load_design(path: Path) -> tuple[dict[str, Any], str]:
    """The parsed design and the SHA-256 of its bytes."""
    text = read_text(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise SpecError([Problem("", f"not valid JSON: {err}")], str(path)) from err
    if not isinstance(doc, dict) or doc.get("design_format") != DESIGN_FORMAT_VERSION:
        raise SpecError([Problem("design_format", f"expected {DESIGN_FORMAT_VERSION}")], str(path))
    return doc, hashlib.sha256(text.encode()).hexdigest()


def discrete_joints(doc: dict[str, Any], source: str = "") -> list[DiscreteJoint]:
    out = []
    for i, j in enumerate(doc.get("joints", [])):
        dd = j.get("discrete")
        if not isinstance(dd, dict):
            raise SpecError(
                [
                    Problem(
                        f"joints[{i}].discrete",
                        "missing (design written by an older seadesign: run synth again)",
                    )
                ],
                source,
            )
        try:
            arrays = {k: np.array(dd[k], dtype=np.float64) for k in DISCRETE_FIELDS}
        except (KeyError, TypeError, ValueError) as err:
            raise SpecError(
                [Problem(f"joints[{i}].discrete", f"malformed: {err}")], source
            ) from err
        ng = arrays["Phi_g"].shape[0] if arrays["Phi_g"].ndim == 2 else 0
        out.append(
            DiscreteJoint(
                name=j["name"],
                mode=Mode(j["mode"]),
                sample_time=float(dd["sample_time"]),
                torque_limit=_num(dd["torque_limit"]),
                Phi=arrays["Phi"],
                G0=arrays["G0"],
                G1=arrays["G1"],
                Gu=arrays["Gu"],
                Lx=arrays["Lx"],
                Phi_g=arrays["Phi_g"].reshape(ng, ng),
                Gg0=arrays["Gg0"].reshape(ng, 11),
                Gg1=arrays["Gg1"].reshape(ng, 11),
                Fx=arrays["Fx"],
                Fr=arrays["Fr"],
                Fg=arrays["Fg"].reshape(ng),
                Fd=arrays["Fd"],
                init_d=arrays["init_d"],
                init_g=arrays["init_g"].reshape(ng, 4),
                torque_scale=arrays["torque_scale"],
            )
        )
    return out
