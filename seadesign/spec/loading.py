"""Safe reading of input files: size limit, UTF-8, YAML without object-building tags.

Only plain YAML scalars, lists and mappings are built, duplicate keys are refused (judged before
merge keys are flattened, so ``<<: *joint`` with overrides works), aliases may not expand past a
limit ("alias bombs"), and ``5e3`` is read as a number (PyYAML's YAML 1.1 resolver would read it
as a string). Every failure is a ``SpecError`` (exit code 2) naming the file.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from seadesign.errors import Problem, SpecError

#: YAML 1.2 floats, plus the YAML 1.1 spellings PyYAML accepts (underscores): unlike PyYAML's
#: resolver this reads 5e3, -.5 and .5e3 as numbers.
_FLOAT_RE = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)

#: Largest number of values a spec may expand to (after YAML aliases): refuses "alias bombs"
#: whose expansion would make validation take exponential time.
MAX_EXPANDED_NODES = 200_000


def _make_loader() -> type:
    import yaml

    class SpecLoader(yaml.SafeLoader):  # type: ignore[misc]
        """SafeLoader that refuses duplicate keys and reads 5e3 as a float."""

    def construct_mapping(loader: Any, node: Any, deep: bool = False) -> dict[Any, Any]:
        # Duplicates are judged among the keys written in this mapping; keys brought in by a
        # merge (<<: *anchor) may be overridden, as YAML's merge-key rules say.
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = loader.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError as err:
                raise yaml.constructor.ConstructorError(
                    None, None, "a mapping key must be a plain value", key_node.start_mark
                ) from err
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        loader.flatten_mapping(node)
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            out[loader.construct_object(key_node, deep=deep)] = loader.construct_object(
                value_node, deep=deep
            )
        return out

    SpecLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
    # Replace the float resolver so that exponent forms without a dot (5e3) are numbers.
    resolvers = {
        k: [r for r in v if r[0] != "tag:yaml.org,2002:float"]
        for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    SpecLoader.yaml_implicit_resolvers = resolvers
    SpecLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))
    # Timestamps and binary blobs are not part of the format: read them as what they look like.
    SpecLoader.yaml_implicit_resolvers = {
        k: [r for r in v if r[0] != "tag:yaml.org,2002:timestamp"]
        for k, v in SpecLoader.yaml_implicit_resolvers.items()
    }
    return SpecLoader


def parse_yaml(text: str, source: str = "") -> Any:
    """Parse YAML text safely; syntax errors become a SpecError with line and column."""
    import yaml

    try:
        data = yaml.load(text, Loader=_make_loader())
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        what = err.problem or str(err)
        raise SpecError([Problem("", f"not valid YAML at {where}: {what}")], source) from err
    except yaml.YAMLError as err:
        raise SpecError([Problem("", f"not valid YAML: {err}")], source) from err
    except RecursionError as err:
        raise SpecError([Problem("", "nested too deeply to be a spec")], source) from err
    if data is None:
        raise SpecError([Problem("", "the file is empty (expected a spec mapping)")], source)
    if _expanded_size(data, MAX_EXPANDED_NODES) > MAX_EXPANDED_NODES:
        raise SpecError(
            [
                Problem(
                    "",
                    f"the document expands to more than {MAX_EXPANDED_NODES} values "
                    "(through YAML aliases); a spec is far smaller",
                )
            ],
            source,
        )
    return data


def _expanded_size(data: Any, limit: int) -> int:
    """Number of values in ``data`` with aliases expanded, counting stops just past ``limit``."""
    count = 0
    stack = [data]
    while stack and count <= limit:
        item = stack.pop()
        count += 1
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return count


#: Largest spec file read (a spec is a few kB; this refuses devices and runaway files early).
MAX_SPEC_BYTES = 1 << 20


def read_text(path: Path) -> str:
    """Read an input file; unreadable files become a SpecError (exit code 2)."""
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_SPEC_BYTES + 1)
        if len(raw) > MAX_SPEC_BYTES:
            raise SpecError(
                [Problem("", f"larger than {MAX_SPEC_BYTES} bytes; not a spec")], str(path)
            )
        return raw.decode("utf-8")
    except FileNotFoundError as err:
        raise SpecError([Problem("", "file not found")], str(path)) from err
    except IsADirectoryError as err:
        raise SpecError([Problem("", "is a directory, expected a spec file")], str(path)) from err
    except UnicodeDecodeError as err:
        raise SpecError([Problem("", f"not UTF-8 text ({err.reason})")], str(path)) from err
    except OSError as err:
        raise SpecError([Problem("", f"cannot read: {err.strerror}")], str(path)) from err
