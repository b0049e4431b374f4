"""seadesign: robust motion controller synthesis and verification for SEA-driven robots.

The pipeline, one package per stage; each stage imports only the stages before it
(``tests/test_layout.py`` keeps that true):

1. ``spec``: the input (format, safe loading, validation, scenarios);
2. ``design``: Eq. (7) and its Brunovsky form (CasADi), the second-order DOb (Eqs. 9-12), K and
   P of Eq. (18) by LMIs, the law of Eqs. (15)-(16), margins, the discrete controller,
   ``design.json`` and ``report.md``;
3. ``sim``: plants, closed-loop simulation, baselines, coupled-arm check, metrics, traces;
4. ``embedded``: C export, software- and processor-in-the-loop;
5. ``verify``: the checks of ``seadesign verify``;
6. ``cli``: the commands.

At the top, only what every stage shares: ``errors``, ``outputs`` (atomic writes) and
``results`` (the simulation result every consumer reads).
"""

__version__ = "0.1.0"
