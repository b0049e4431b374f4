"""Stage 4, simulation: designed controllers closed around simulated plants.

Owns: the actual plant of a scenario (``actual_plant``), sensor models (``sensors``), the
closed-loop runner (``simulate``), runs of a spec's scenarios with the proposed controller and
the baselines (``runs``; the baseline controllers and their tuning: the package ``baselines``),
metrics (``metrics``), traces for rerun (``trace``) and the simulation report (``report``). The
plants they run on are the stage before (``seadesign.plants``); the coupled-arm checks are the
design's (``design.arm``).

May import: ``seadesign.spec``, ``seadesign.plants``, ``seadesign.design`` and the shared
top-level modules.
"""
