"""A declarative description of input formats: one definition gives validation and JSON Schema.

Each node validates a plain value (as produced by a safe YAML load) against its definition,
records every problem it finds with the path of the field (``joints[0].nominal.stiffness``), and
returns the normalised value; ``schema()`` gives the equivalent JSON Schema (draft 2020-12) for
editor completion. Validation never stops at the first problem: a whole file is reported at once.
The node of names that become C symbols is ``seadesign.spec.identifiers``.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from seadesign.errors import Problem

#: Marker returned by a node whose value had a problem (the problem is already recorded).
INVALID: Any = object()


def describe(value: Any) -> str:
    """A short, quoted rendering of a found value for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null (empty)"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        return repr(value)
    return repr(value)


def type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, Mapping):
        return "mapping"
    if isinstance(value, list | tuple):
        return "list"
    if value is None:
        return "null"
    return type(value).__name__


def join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


class Node:
    """Base of the format description."""

    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        raise NotImplementedError

    def schema(self) -> dict[str, Any]:
        raise NotImplementedError


@dataclass(frozen=True)
class Number(Node):
    """A finite real number with optional bounds and a unit (used in messages and the schema)."""

    unit: str
    description: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    integer: bool = False

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        unit = f" {self.unit}" if self.unit else ""
        kind = "an integer" if self.integer else "a number"
        in_unit = f" (in {self.unit})" if self.unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            problems.append(Problem(path, f"expected {kind}{in_unit}, got {describe(value)}"))
            return INVALID
        if self.integer and not isinstance(value, int):
            problems.append(Problem(path, f"expected {kind}, got {describe(value)}"))
            return INVALID
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer literal beyond float range
            finite = False
        if not finite:
            problems.append(
                Problem(path, f"must be finite{unit and ' (' + self.unit + ')'}, got {value!r}")
            )
            return INVALID
        checks: tuple[tuple[float | None, str, Callable[[float, float], bool]], ...] = (
            (self.gt, ">", operator.gt),
            (self.ge, ">=", operator.ge),
            (self.lt, "<", operator.lt),
            (self.le, "<=", operator.le),
        )
        for bound, op, ok in checks:
            if bound is not None and not ok(value, bound):
                problems.append(Problem(path, f"must be {op} {bound:g}{unit}, got {value!r}"))
                return INVALID
        return int(value) if self.integer else float(value)

    def schema(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "integer" if self.integer else "number"}
        if self.gt is not None:
            out["exclusiveMinimum"] = self.gt
        if self.ge is not None:
            out["minimum"] = self.ge
        if self.lt is not None:
            out["exclusiveMaximum"] = self.lt
        if self.le is not None:
            out["maximum"] = self.le
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if text:
            out["description"] = text.strip()
        return out


@dataclass(frozen=True)
class Const(Node):
    """An exact value (format versions)."""

    value: int
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if isinstance(value, bool) or not isinstance(value, int) or value != self.value:
            problems.append(
                Problem(
                    path, f"unsupported value {describe(value)}: this version reads {self.value}"
                )
            )
            return INVALID
        return self.value

    def schema(self) -> dict[str, Any]:
        return {"const": self.value, "description": self.description}


@dataclass(frozen=True)
class Text(Node):
    """Free text."""

    description: str = ""
    max_length: int = 2000

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, str):
            problems.append(Problem(path, f"expected a string, got {describe(value)}"))
            return INVALID
        if len(value) > self.max_length:
            problems.append(Problem(path, f"must be at most {self.max_length} characters"))
            return INVALID
        return value

    def schema(self) -> dict[str, Any]:
        return {"type": "string", "maxLength": self.max_length, "description": self.description}


@dataclass(frozen=True)
class Boolean(Node):
    """true or false (YAML's true/false; not 0/1, not strings)."""

    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, bool):
            problems.append(Problem(path, f"expected true or false, got {describe(value)}"))
            return INVALID
        return value

    def schema(self) -> dict[str, Any]:
        return {"type": "boolean", "description": self.description}


@dataclass(frozen=True)
class Choice(Node):
    """One of a fixed set of strings."""

    choices: tuple[str, ...]
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, str) or value not in self.choices:
            options = " | ".join(self.choices)
            problems.append(Problem(path, f"expected one of {options}, got {describe(value)}"))
            return INVALID
        return value

    def schema(self) -> dict[str, Any]:
        return {"enum": list(self.choices), "description": self.description}


@dataclass(frozen=True)
class Seq(Node):
    """A list of items of one kind."""

    item: Node
    description: str = ""
    min_items: int = 0
    max_items: int | None = None

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, list):
            problems.append(Problem(path, f"expected a list, got {describe(value)}"))
            return INVALID
        if len(value) < self.min_items:
            problems.append(
                Problem(path, f"expected at least {self.min_items} item(s), got {len(value)}")
            )
            return INVALID
        if self.max_items is not None and len(value) > self.max_items:
            problems.append(
                Problem(path, f"expected at most {self.max_items} item(s), got {len(value)}")
            )
            return INVALID
        out = [self.item.validate(v, join(path, i), problems) for i, v in enumerate(value)]
        return INVALID if any(v is INVALID for v in out) else out

    def schema(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": "array",
            "items": self.item.schema(),
            "minItems": self.min_items,
        }
        if self.max_items is not None:
            out["maxItems"] = self.max_items
        if self.description:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class Table(Node):
    """A mapping from names (strings) to values of one kind."""

    value: Node
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, Mapping):
            problems.append(Problem(path, f"expected a mapping, got {describe(value)}"))
            return INVALID
        out: dict[str, Any] = {}
        for key, v in value.items():
            if not isinstance(key, str):
                problems.append(Problem(join(path, str(key)), "expected a name (a string)"))
                out[str(key)] = INVALID
                continue
            out[key] = self.value.validate(v, join(path, key), problems)
        return INVALID if any(v is INVALID for v in out.values()) else out

    def schema(self) -> dict[str, Any]:
        return {
            "type": "object",
            "additionalProperties": self.value.schema(),
            "description": self.description,
        }


@dataclass(frozen=True)
class Either(Node):
    """A value of one of several shapes, told apart by its type (a number or a mapping)."""

    number: Node
    mapping: Node
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if isinstance(value, Mapping):
            return self.mapping.validate(value, path, problems)
        return self.number.validate(value, path, problems)

    def schema(self) -> dict[str, Any]:
        return {
            "oneOf": [self.number.schema(), self.mapping.schema()],
            "description": self.description,
        }


@dataclass(frozen=True)
class Record(Node):
    """A mapping with known keys; unknown keys are refused, absent optional keys get defaults.

    ``exclusive`` lists groups of keys of which exactly one must be given.
    """

    fields: Mapping[str, Node]
    required: tuple[str, ...] = ()
    defaults: Mapping[str, Any] = field(default_factory=dict)
    exclusive: tuple[tuple[str, ...], ...] = ()
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, Mapping):
            problems.append(Problem(path, f"expected a mapping, got {describe(value)}"))
            return INVALID
        out: dict[str, Any] = {}
        bad = False
        for key in value:
            if not isinstance(key, str) or key not in self.fields:
                known = ", ".join(self.fields)
                problems.append(
                    Problem(join(path, str(key)), f"unknown key (expected one of: {known})")
                )
                bad = True
        for key in self.required:
            if key not in value:
                problems.append(Problem(join(path, key), "missing required field"))
                bad = True
        for group in self.exclusive:
            given = [k for k in group if k in value]
            if len(given) != 1:
                what = "both of" if len(given) > 1 else "none of"
                problems.append(
                    Problem(
                        path,
                        f"give exactly one of {' | '.join(group)}, got {what} "
                        f"{', '.join(given or group)}",
                    )
                )
                bad = True
        for key, node in self.fields.items():
            if key in value and isinstance(key, str):
                v = node.validate(value[key], join(path, key), problems)
                bad = bad or v is INVALID
                out[key] = v
            elif key in self.defaults and self.defaults[key] is not None:
                # A None default marks an optional field that stays absent.
                out[key] = self.defaults[key]
        return INVALID if bad else out

    def schema(self) -> dict[str, Any]:
        props = {}
        for key, node in self.fields.items():
            sub = node.schema()
            if key in self.defaults and self.defaults[key] is not None:
                sub["default"] = self.defaults[key]
            props[key] = sub
        out: dict[str, Any] = {
            "type": "object",
            "properties": props,
            "additionalProperties": False,
            "required": list(self.required),
        }
        if self.exclusive:
            out["allOf"] = [
                {"oneOf": [{"required": [k]} for k in group]} for group in self.exclusive
            ]
        if self.description:
            out["description"] = self.description
        return out


def check_unique(names: Sequence[tuple[str, str]], problems: list[Problem], what: str) -> None:
    """Record a problem for every (path, name) whose name was already used earlier."""
    seen: dict[str, str] = {}
    for path, name in names:
        if name in seen:
            problems.append(
                Problem(path, f"duplicate {what} {name!r} (first used at {seen[name]})")
            )
        else:
            seen[name] = path
