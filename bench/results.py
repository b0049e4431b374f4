"""Where the benchmarks leave their numbers: ``build/bench/<name>.json`` (for a dashboard or a
diff between runs), printed as a table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def write_results(name: str, out: dict[str, Any], width: int = 40, show: bool = True) -> None:
    """``out`` to ``build/bench/<name>.json`` and, with ``show``, one ``key value`` line each."""
    path = ROOT / "build" / "bench"
    path.mkdir(parents=True, exist_ok=True)
    (path / f"{name}.json").write_text(json.dumps(out, indent=2) + "\n")
    if show:
        for k, v in out.items():
            print(f"{k:{width}s} {v:.4g}" if isinstance(v, float) else f"{k:{width}s} {v}")
