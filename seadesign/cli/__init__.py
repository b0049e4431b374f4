"""Stage 8, the command line: one module per command (typer), thin layers over the Python API
(``seadesign.api``) that add options, tables, progress bars, exit codes and messages.

May import: every stage. Heavy modules are imported inside the command that needs them, so
``seadesign --help`` stays fast.
"""
