"""``seadesign schema``: print the JSON Schema of the spec format."""

from __future__ import annotations

import json


def schema() -> None:
    """Print the JSON Schema of the spec format (for editor completion and validation)."""
    from seadesign.spec.spec_format import json_schema

    print(json.dumps(json_schema(), indent=2, sort_keys=True))
