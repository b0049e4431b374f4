"""seadesign: robust motion controller synthesis and verification for SEA-driven robots.

The pipeline (one module per step): ``spec`` (the input) -> ``model`` (Eq. 7 and its Brunovsky
form, CasADi) -> ``observer`` (second-order DOb, Eqs. 9-12) -> ``synthesis`` (K, P of Eq. 18 by
LMIs) -> ``law`` (Eqs. 15-16) -> ``analysis`` (margins, python-control) -> ``design`` ->
``document`` (design.json) and ``report`` (report.md).
"""

__version__ = "0.1.0"
