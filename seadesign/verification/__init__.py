"""Stage 6, verification: the gate ``seadesign verify`` runs.

Owns: the checks and their results, split by what they look at: the design's own numbers
(``design_checks``), the generated C (``code_checks``), closed loops (``loop_checks``), what
every check is and the session they share (``check``), the order they run in (``gate``), and
the output formats (``formats``: JUnit XML, JSON).

May import: every earlier stage (``spec``, ``plants``, ``design``, ``sim``, ``embedded``) and
the shared top-level modules.
"""
