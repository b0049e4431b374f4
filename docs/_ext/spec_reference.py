"""The spec reference, generated from the spec format's JSON Schema when the site is built.

``seadesign.spec.spec_format.json_schema()`` is the one definition of the format (``seadesign
schema`` prints it); this module only prints it as Markdown: one section per object of the
format (the top level, then every nested object depth first, named by its path, e.g.
``joints[].nominal``), each with a table of its fields: type, default, constraints,
description. The page ``reference/spec.md`` holds the marker line :data:`MARKER`, which the
``source-read`` hook below replaces with the generated text."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

#: The line of a page that the generated reference replaces.
MARKER = "<!-- generated: spec reference -->"
#: The page that holds it.
DOCNAME = "reference/spec"

Schema = dict[str, Any]

#: Constraint keywords and how they read.
_BOUNDS = {
    "minimum": ">=",
    "exclusiveMinimum": ">",
    "maximum": "<=",
    "exclusiveMaximum": "<",
}
_MD_SPECIAL = "\\`*_[]<>|$"


def escape(text: str) -> str:
    """Markdown text that renders as ``text`` (backslash before every character MyST could
    read as markup: emphasis, links, raw HTML, table cells, math)."""
    return "".join("\\" + ch if ch in _MD_SPECIAL else ch for ch in text)


def code(text: str) -> str:
    """``text`` as inline code, safe inside a table cell (a pipe is escaped there)."""
    return "`" + text.replace("|", "\\|") + "`"


def label(path: str) -> str:
    """The reference target of the section of the object at ``path``."""
    slug = "".join(ch if ch.isalnum() else "-" for ch in path.replace("[]", "")).strip("-")
    return "spec-" + (slug or "top-level")


def _value(v: Any) -> str:
    return code(json.dumps(v))


def _is_object(node: Schema) -> bool:
    return node.get("type") == "object" and "properties" in node


def type_text(node: Schema, path: str) -> str:
    """The type of a field as it reads in the table; an object links to its section."""
    if "const" in node:
        return f"{_value(node['const'])} (constant)"
    if "enum" in node:
        return "one of " + ", ".join(_value(v) for v in node["enum"])
    if "oneOf" in node:
        return " or ".join(type_text(alt, path) for alt in node["oneOf"])
    kind = node.get("type")
    if _is_object(node):
        return f"{{ref}}`object <{label(path)}>`"
    if kind == "object":
        extra = node.get("additionalProperties")
        if isinstance(extra, dict):
            return "map of name to " + type_text(extra, path + ".*")
        return "object"
    if kind == "array":
        items = node.get("items", {})
        return "list of " + type_text(items, path + "[]")
    if isinstance(kind, list):
        return " or ".join(kind)
    return str(kind) if kind else "any"


def _items(n: int) -> str:
    return f"{n} item" if n == 1 else f"{n} items"


def constraints_text(node: Schema) -> str:
    """The value constraints of a field (bounds, lengths, patterns) as one cell."""
    parts = [f"{op} {node[key]:g}" for key, op in _BOUNDS.items() if key in node]
    lo, hi = node.get("minItems") or None, node.get("maxItems")
    if lo is not None and hi is not None:
        parts.append(f"{lo} to {_items(hi)}" if lo != hi else _items(lo))
    elif lo is not None:
        parts.append(f"at least {_items(lo)}")
    elif hi is not None:
        parts.append(f"at most {_items(hi)}")
    if "minLength" in node:
        parts.append(f"at least {node['minLength']} characters")
    if "maxLength" in node:
        parts.append(f"at most {node['maxLength']} characters")
    if "pattern" in node:
        parts.append("matches " + code(node["pattern"]))
    for alt in node.get("oneOf", []):
        inner = constraints_text(alt)
        if inner:
            parts.append(f"({inner})")
    items = constraints_text(node.get("items", {})) if node.get("type") == "array" else ""
    if items:
        parts.append(f"each item: {items}")
    return ", ".join(parts)


def _choice_rules(node: Schema) -> list[str]:
    """The 'exactly one of these fields' rules of an object (``allOf`` of ``oneOf`` requireds)."""
    rules = []
    for clause in node.get("allOf", []):
        options = [alt.get("required", []) for alt in clause.get("oneOf", [])]
        if options and all(len(o) == 1 for o in options):
            names = ", ".join(code(o[0]) for o in options)
            rules.append(f"Exactly one of {names} is given.")
    return rules


def objects(node: Schema, path: str = "") -> Iterator[tuple[str, Schema]]:
    """Every object of the format with a fixed set of fields, depth first, with its path."""
    yield path, node
    for name, child in node.get("properties", {}).items():
        yield from _nested(child, f"{path}.{name}" if path else name)


def _nested(node: Schema, path: str) -> Iterator[tuple[str, Schema]]:
    if _is_object(node):
        yield from objects(node, path)
    elif node.get("type") == "array":
        yield from _nested(node.get("items", {}), path + "[]")
    elif node.get("type") == "object" and isinstance(node.get("additionalProperties"), dict):
        yield from _nested(node["additionalProperties"], path + ".*")
    for alt in node.get("oneOf", []):
        yield from _nested(alt, path)


def section(path: str, node: Schema) -> list[str]:
    """The Markdown section of one object: heading, description, rules, the fields' table."""
    title = code(path) if path else "Top level"
    lines = [f"({label(path)})=", f"### {title}", ""]
    if node.get("description"):
        lines += [escape(node["description"]), ""]
    lines += [*_choice_rules(node), ""] if _choice_rules(node) else []
    if node.get("additionalProperties") is False:
        lines += ["Other keys are refused.", ""]
    required = set(node.get("required", []))
    lines += [
        "| field | type | required | default | constraints | description |",
        "|---|---|---|---|---|---|",
    ]
    for name, child in node["properties"].items():
        child_path = f"{path}.{name}" if path else name
        default = _value(child["default"]) if "default" in child else ""
        lines.append(
            f"| {code(name)} | {type_text(child, child_path)} | "
            f"{'yes' if name in required else ''} | {default} | "
            f"{constraints_text(child)} | "
            f"{escape(child.get('description', ''))} |"
        )
    return [*lines, ""]


def render(schema: Schema) -> str:
    """The whole generated reference for ``schema``."""
    lines: list[str] = []
    for path, node in objects(schema):
        lines += section(path, node)
    return "\n".join(lines)


def _schema_page() -> str:
    from seadesign.spec.spec_format import json_schema

    return render(json_schema())


def setup(app: Any) -> dict[str, Any]:
    from generated_page import register

    return register(app, DOCNAME, MARKER, _schema_page)
