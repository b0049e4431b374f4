"""The results of ``seadesign verify`` as JUnit XML (for CI dashboards) and as JSON."""

from __future__ import annotations

import json
import math
from typing import Any

from seadesign.verification.check import Check


def junit(checks: list[Check], suite: str) -> str:
    from xml.sax.saxutils import escape, quoteattr

    fails = sum(not c.passed for c in checks)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<testsuite name={quoteattr(suite)} tests="{len(checks)}" failures="{fails}">',
    ]
    for c in checks:
        lines.append(
            f"  <testcase classname={quoteattr(suite)} name={quoteattr(c.name)} "
            f'time="{c.seconds:.3f}">'
        )
        if not c.passed:
            lines.append(
                f"    <failure message={quoteattr(c.detail[:200])}>{escape(c.detail)}</failure>"
            )
        lines.append("  </testcase>")
    lines.append("</testsuite>")
    return "\n".join(lines) + "\n"


def as_json(checks: list[Check]) -> str:
    def num(x: float | None) -> Any:
        return None if x is None or not math.isfinite(x) else x

    return (
        json.dumps(
            {
                "passed": all(c.passed for c in checks),
                "checks": [
                    {
                        "name": c.name,
                        "passed": c.passed,
                        "value": num(c.value),
                        "limit": num(c.limit),
                        "detail": c.detail,
                        "seconds": c.seconds,
                    }
                    for c in checks
                ],
            },
            indent=1,
        )
        + "\n"
    )
