"""Where seadesign keeps what outlives one run, outside the user's working directory.

One root, chosen in this order:

1. ``$SEADESIGN_CACHE``;
2. the platform's user cache folder, from ``platformdirs``: ``$XDG_CACHE_HOME/seadesign``, by
   default ``~/.cache/seadesign`` on Linux (XDG Base Directory Specification),
   ``~/Library/Caches/seadesign`` on macOS.

Under it, one folder per kind of content (``cache_dir(kind)``): ``plants`` (compiled plant
steps), ``mujoco`` (the compiled passive-force plugin and MuJoCo's own log), ``errors`` (the
tracebacks of internal errors). Everything in it can be deleted at any time; what was cached is
rebuilt on the next run.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """The root folder of seadesign's cache (not created)."""
    explicit = os.environ.get("SEADESIGN_CACHE")
    if explicit:
        return Path(explicit)
    import platformdirs

    return platformdirs.user_cache_path("seadesign", appauthor=False)


def cache_dir(kind: str) -> Path:
    """The folder for one kind of cached content (not created: writers create it, so that a
    read-only cache only fails where something is written)."""
    return cache_root() / kind
