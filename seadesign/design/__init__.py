"""Stage 3, the design: from a validated spec to a certified discrete controller.

Owns: the joint model of Eq. (7) and its Brunovsky form (``model``, CasADi), the second-order
disturbance observer (``observer``, Eqs. 9-12), the LMIs for K and P of Eq. (18) (``synthesis``),
the control law of Eqs. (15)-(16) (``law``), margins (``analysis``, python-control), the pipeline
that runs them per joint (``pipeline``), the one discrete implementation of the law
(``controller``, discretised with a first-order hold: ``discretisation``), the loop that runs
(``sampled``) and its certificate (``sampled_certificate``), the checked ultimate bound
(``boundcheck``), and what a design is written as: ``design.json`` (``document``) and
``report.md`` (``report``, with the figures of ``figures`` drawn in other processes by
``figure_workers``); the arm-level laws and their certificates (``arm``).

May import: ``seadesign.spec``, ``seadesign.plants`` (the arm-level design linearises the
plant's model) and the shared top-level modules.
"""
