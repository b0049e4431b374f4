"""A page whose marker line is replaced, when the site is built, by text generated from the
code (the spec reference from the JSON Schema, the CLI reference from the application), and
which is read again on every build, since Sphinx does not track the code it comes from."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def register(app: Any, docname: str, marker: str, render: Callable[[], str]) -> dict[str, Any]:
    """Connect the page ``docname`` to ``render`` in the Sphinx application ``app``: its
    ``marker`` line becomes ``render()``'s text (a page without the marker fails the build)."""

    def source_read(_app: Any, name: str, source: list[str]) -> None:
        if name != docname:
            return
        if marker not in source[0]:
            raise RuntimeError(f"{docname}.md lost its marker line {marker!r}")
        source[0] = source[0].replace(marker, render())

    def always_outdated(
        _app: Any, _env: Any, _added: set[str], _changed: set[str], _removed: set[str]
    ) -> list[str]:
        return [docname]

    app.connect("source-read", source_read)
    app.connect("env-get-outdated", always_outdated)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
