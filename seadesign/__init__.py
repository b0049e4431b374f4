"""seadesign: robust motion controller synthesis and verification for SEA-driven robots.

The pipeline, one package per stage; each stage imports only the stages before it
(``tests/test_layout.py`` keeps that true):

1. ``spec``: the input (format, safe loading, validation, scenarios);
2. ``design``: Eq. (7) and its Brunovsky form (CasADi), the second-order DOb (Eqs. 9-12), K and
   P of Eq. (18) by LMIs, the law of Eqs. (15)-(16), margins, the discrete controller,
   ``design.json`` and ``report.md``;
3. ``sim``: plants, closed-loop simulation, baselines, coupled-arm check, metrics, traces;
4. ``embedded``: C export, software- and processor-in-the-loop;
5. ``verification``: the checks of ``seadesign verify``, sweeps and their yields;
6. ``api``: the Python API (``load_spec``, ``synthesize``, ``generate_c``, ``simulate``,
   ``verify``, ``sweep``), re-exported here and loaded on first use;
7. ``cli``: the commands, thin layers over the API.

At the top, only what every stage shares: ``errors``, ``outputs`` (atomic writes) and
``results`` (the simulation result every consumer reads).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # for type checkers and editors; at run time __getattr__ loads them
    from seadesign.api import (
        Certificate,
        Design,
        Firmware,
        Simulation,
        Spec,
        Sweep,
        Verification,
        Yield,
        generate_c,
        load_design,
        load_spec,
        simulate,
        sweep,
        synthesize,
        verify,
    )
    from seadesign.errors import (
        CertificateError,
        DesignError,
        MissingDependencyError,
        ModelError,
        OutputError,
        SeadesignError,
        SpecError,
    )

#: The API's names (``seadesign.api``), importable from ``seadesign`` itself.
API = frozenset(
    ("Certificate", "Design", "Firmware", "Simulation", "Spec", "Sweep", "Verification", "Yield",
     "generate_c", "load_design", "load_spec", "simulate", "sweep", "synthesize", "verify")
)  # fmt: skip
#: The exceptions the API raises (``seadesign.errors``), importable from ``seadesign``.
ERRORS = frozenset(
    ("SeadesignError", "SpecError", "DesignError", "CertificateError", "OutputError",
     "MissingDependencyError", "ModelError")
)  # fmt: skip


def __getattr__(name: str) -> Any:
    """The API and the exceptions on first use (PEP 562): ``import seadesign`` stays light."""
    if name in API:
        import seadesign.api

        return getattr(seadesign.api, name)
    if name in ERRORS:
        import seadesign.errors

        return getattr(seadesign.errors, name)
    raise AttributeError(f"module 'seadesign' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *API, *ERRORS})


__all__ = [
    "Certificate",
    "CertificateError",
    "Design",
    "DesignError",
    "Firmware",
    "MissingDependencyError",
    "ModelError",
    "OutputError",
    "SeadesignError",
    "Simulation",
    "Spec",
    "SpecError",
    "Sweep",
    "Verification",
    "Yield",
    "__version__",
    "generate_c",
    "load_design",
    "load_spec",
    "simulate",
    "sweep",
    "synthesize",
    "verify",
]
