"""The format node of names that become part of the generated C (a spec's, a joint's, a
scenario's): a valid C identifier, neither a C99 keyword nor reserved in C nor a macro of the
standard headers the generated code includes."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from seadesign.errors import Problem
from seadesign.spec.schema import INVALID, Node, describe

_C_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: C99 keywords (ISO/IEC 9899:1999, 6.4.1) plus a few macros of the standard headers the
#: generated code includes, which would break the build if used as names.
C_RESERVED = frozenset(
    {
        "auto",
        "break",
        "case",
        "char",
        "const",
        "continue",
        "default",
        "do",
        "double",
        "else",
        "enum",
        "extern",
        "float",
        "for",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "typedef",
        "union",
        "unsigned",
        "void",
        "volatile",
        "while",
        "_Bool",
        "_Complex",
        "_Imaginary",
        "bool",
        "true",
        "false",
        "NULL",
        "int8_t",
        "int16_t",
        "int32_t",
        "int64_t",
        "uint8_t",
        "uint16_t",
        "uint32_t",
        "uint64_t",
        "size_t",
        "main",
    }
)


@dataclass(frozen=True)
class Identifier(Node):
    """A name that must be a valid, non-reserved C identifier (it becomes part of C symbols)."""

    max_length: int
    description: str = ""

    def validate(self, value: Any, path: str, problems: list[Problem]) -> Any:
        if not isinstance(value, str):
            problems.append(
                Problem(path, f"expected a string (C identifier), got {describe(value)}")
            )
            return INVALID
        if not _C_IDENTIFIER.fullmatch(value):
            problems.append(
                Problem(
                    path,
                    "must be a valid C identifier (a letter or _, then letters, digits or _), "
                    f"got {value!r}",
                )
            )
            return INVALID
        if value in C_RESERVED:
            problems.append(
                Problem(path, f"must not be a C keyword or reserved name, got {value!r}")
            )
            return INVALID
        if value.startswith("__") or (value.startswith("_") and value[1:2].isupper()):
            problems.append(
                Problem(
                    path,
                    f"must not start with __ or _ and a capital (reserved in C), got {value!r}",
                )
            )
            return INVALID
        if len(value) > self.max_length:
            problems.append(
                Problem(path, f"must be at most {self.max_length} characters, got {len(value)}")
            )
            return INVALID
        return value

    def schema(self) -> dict[str, Any]:
        return {
            "type": "string",
            "pattern": _C_IDENTIFIER.pattern,
            "maxLength": self.max_length,
            "description": self.description,
        }
