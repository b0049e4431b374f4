"""Stage 5, embedded export: the discrete controller as C for a microcontroller.

Owns: the C99 generator and the interpreted program it prints from (``codegen``), the compiled
controller in a Python loop (``sil``, software in the loop) and the Cortex-M4F run under QEMU
(``pil``, processor in the loop).

May import: ``seadesign.spec``, ``seadesign.plants``, ``seadesign.design`` and the shared
top-level modules; not ``seadesign.sim``, its sibling (``tests/test_layout.py``).
"""
