"""``verify``: every check of a design, end to end (``Verification``).

The checks (``seadesign.verification``): the design's certificates re-checked from the stored
matrices, the law against its definition, the sampled loop (``sampled[joint]``) and the loop
that runs (``running[joint]``), the generated C compiled strictly and under sanitizers,
back-to-back and closed-loop software-in-the-loop against the Python reference,
processor-in-the-loop where the Cortex-M toolchain is installed, the scenarios' requirements,
the arm-level law's coupled checks, and with ``yield_draws`` the requirements' yields.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from seadesign.api.designs import Design, is_design_file, load_design
from seadesign.spec.spec import Spec

if TYPE_CHECKING:
    from seadesign.verification.check import Check


@dataclass(frozen=True)
class Verification:
    """The checks of one verify run, in the order they ran, for the design ``name``."""

    name: str
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.passed]

    def check(self, name: str) -> Check:
        """The check called ``name`` (``KeyError`` if there is none)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_json(self) -> str:
        """The checks as JSON (what ``verify --json`` writes)."""
        from seadesign.verification.formats import as_json

        return as_json(list(self.checks))

    def to_junit(self) -> str:
        """The checks as JUnit XML (what ``verify --junit`` writes)."""
        from seadesign.verification.formats import junit

        return junit(list(self.checks), self.name)

    def __repr__(self) -> str:
        failed = ", ".join(c.name for c in self.failed) or "none failed"
        n = len(self.checks)
        return f"<Verification {self.name!r}: {n - len(self.failed)}/{n} checks pass; {failed}>"


def verify(
    target: Design | Spec | str | Path,
    *,
    keep_c: str | Path | None = None,
    require_pil: bool = False,
    engine: str = "casadi",
    yield_draws: int | None = None,
) -> Verification:
    """Verify ``target`` (a ``Design``, a design.json, or a spec, designed here with every
    joint kept, fragile ones marked, so that every check runs) end to end.

    ``keep_c``: keep the generated C there. ``require_pil``: fail, not skip, the
    processor-in-the-loop checks without the Cortex-M toolchain and QEMU. ``engine``: the
    physics engine of the closed-loop checks (``casadi`` or ``mujoco``). ``yield_draws``: also
    sweep that many drawn plants (seed: the spec's ``actual.seed``) and gate each requirement's
    yield on its ``min_yield`` (``yield[scenario.joint]``).

    >>> import seadesign as sd
    >>> v = sd.verify("specs/bench_sea.yaml")
    >>> v.passed, v.check("sampled[joint1]").passed
    (True, True)
    """
    from seadesign.api.engines import require_engine
    from seadesign.errors import Problem, SpecError
    from seadesign.verification.gate import verify as run_verify

    require_engine(engine)
    if yield_draws is not None and yield_draws <= 0:
        message = f"must be a positive integer, got {yield_draws}"
        raise SpecError([Problem("yield_draws", message)])
    doc, sha = _document(target)
    yields = _yield_checks(doc, yield_draws) if yield_draws is not None else []
    out = Path(keep_c) if keep_c is not None else None
    checks = run_verify(doc, sha, out, require_pil=require_pil, plant=engine) + yields
    return Verification(str(doc["spec"]["name"]), tuple(checks))


def _document(target: Design | Spec | str | Path) -> tuple[dict[str, Any], str]:
    """The design document to verify and its SHA-256: a design as it is (of its bytes, for a
    file), or the document of a spec designed here, fragile joints kept (of its JSON text)."""
    if isinstance(target, Design):
        return target.document, target.sha256
    if not isinstance(target, Spec) and is_design_file(Path(target)):
        d = load_design(target)
        return d.document, d.sha256
    from seadesign.design.adjustment import robust_design
    from seadesign.design.document import document, dumps
    from seadesign.spec.spec import load_spec

    spec = target if isinstance(target, Spec) else load_spec(target)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # A joint whose sampled loop does not hold is designed anyway and marked
        # fragile, so that every check runs and sampled[...] fails with the others.
        text = dumps(document(robust_design(spec, "fragile")))
    return json.loads(text), hashlib.sha256(text.encode()).hexdigest()


def _yield_checks(doc: dict[str, Any], draws: int) -> list[Check]:
    """The yield checks of ``draws`` drawn plants (seed: the spec's actual.seed, one worker
    per core); refused first for a spec without a ``min_yield`` (``SpecError``)."""
    from seadesign.cores import available_cores
    from seadesign.spec.spec import validate_spec
    from seadesign.verification.sweep import yield_checks

    s = validate_spec(doc["spec"], "design.json", doc.get("robot_urdf"))
    return list(yield_checks(s, draws, s.actual_seed, available_cores()))
