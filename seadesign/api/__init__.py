"""Stage 7, the Python API the command line is built on: spec -> design -> C, simulation,
verification and sweeps, each returning a typed result with ``to_json()`` and a readable
``repr``, and raising the exceptions of ``seadesign.errors`` (``SpecError`` for bad input,
``DesignError`` when no design holds), never ``SystemExit``.

May import: every earlier stage (``spec``, ``plants``, ``design``, ``sim``, ``embedded``,
``verify``) and the shared modules; heavy modules only inside the functions that need them, so
that ``import seadesign.api`` (and ``seadesign --help``) stays light.

>>> import seadesign as sd
>>> spec = sd.load_spec("specs/bench_sea.yaml")
>>> spec
<Spec 'bench_sea': 1 joint(s) (joint1), 0 scenario(s), sample time 0.0005 s>
"""

from __future__ import annotations

from seadesign.api.designs import Certificate, Design, load_design, synthesize
from seadesign.api.firmware import Firmware, generate_c
from seadesign.api.simulation import Simulation, simulate
from seadesign.api.sweeps import Sweep, Yield, sweep
from seadesign.api.verification import Verification, verify
from seadesign.spec.spec import Spec, load_spec

__all__ = [
    "Certificate",
    "Design",
    "Firmware",
    "Simulation",
    "Spec",
    "Sweep",
    "Verification",
    "Yield",
    "generate_c",
    "load_design",
    "load_spec",
    "simulate",
    "sweep",
    "synthesize",
    "verify",
]
