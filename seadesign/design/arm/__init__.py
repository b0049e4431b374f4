"""The arm-level design: control laws for the whole arm and their certificates.

Owns: the collocated position law with its payload estimate and integral action (``law``) and
the controller that steps it (``collocated_controller``), the contact-force law under its outer
map (``force``), the exact sampled loop of the coupled arm that any linear law is closed in
(``loop``), the postures a scenario takes the arm through (``postures``), the check that gates
there, that loop at every posture and delay (``sampled_scan``), the continuous coupled-arm check
that diagnoses the paper's law (``coupling``), the energy certificate of the nonlinear arm at
every posture (``energy``), and what synth writes of them into ``design.json`` and
``report.md`` (``record``).

May import: ``seadesign.spec``, ``seadesign.plants``, the rest of ``seadesign.design`` and the
shared top-level modules.
"""
