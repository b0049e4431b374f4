"""How many worker processes a command starts by default: one per core this process may use.

``available_cores()`` is, in this order:

1. ``$SEADESIGN_WORKERS`` (a positive integer): the user's cap, e.g. on a shared machine, or one
   per test process when the test suite itself runs on every core;
2. the cores the process is allowed to run on (``os.sched_getaffinity``: ``taskset`` and
   container CPU sets count), where the platform tells;
3. ``os.cpu_count()``.

Commands with a worker option (``sweep --workers``) take that option first.
"""

from __future__ import annotations

import os

from seadesign.errors import Problem, SpecError

#: The environment variable that caps the default number of worker processes.
WORKERS_ENV = "SEADESIGN_WORKERS"


def available_cores() -> int:
    """The default number of worker processes (>= 1); ``SpecError`` (exit 2) if
    ``$SEADESIGN_WORKERS`` is set but not a positive integer."""
    text = os.environ.get(WORKERS_ENV, "").strip()
    if text:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise SpecError([Problem(WORKERS_ENV, f"must be a positive integer, got {text!r}")])
        return value
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1
