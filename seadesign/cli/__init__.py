"""Stage 7, the command line: one module per command (typer), exit codes and messages.

May import: every stage. Heavy modules are imported inside the command that needs them, so
``seadesign --help`` stays fast.
"""
