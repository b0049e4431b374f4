"""Stage 3, simulation: designed controllers closed around simulated plants.

Owns: the plants (``plants``: the SEA arm in CasADi, compiled step), sensor models
(``sensors``), the closed-loop runner (``simulate``), runs of a spec's scenarios with the
proposed controller and the baselines (``runs``, ``baselines``, ``baseline_tuning``), the
coupled-arm linearised check (``coupling``), metrics (``metrics``), traces for rerun
(``trace``) and the simulation report (``report``).

May import: ``seadesign.spec``, ``seadesign.design`` and the shared top-level modules.
"""
