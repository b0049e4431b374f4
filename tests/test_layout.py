"""The package layout stays true to the pipeline: each stage imports only the stages before it,
the shared top-level modules import no stage, and no module outgrows one concern."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "seadesign"

#: The pipeline's order. A module of stage k may import stages 0..k; stage 0 is what every
#: stage shares (the top-level modules cache, cores, errors, outputs, results).
STAGES = ("spec", "plants", "design", "sim", "embedded", "verification", "api", "cli")
SHARED = ("cache", "cores", "errors", "outputs", "results")

#: Longest module, in lines, before it is split along its concerns.
MAX_MODULE_LINES = 400
#: Longest function, in lines (decorators and docstring included), before it is split into steps.
MAX_FUNCTION_LINES = 80
#: Functions allowed to be longer, each with the reason its docstring gives.
LONG_FUNCTIONS: dict[str, str] = {}


def stage_of(module: str) -> int:
    """Rank of a dotted module name inside the package (0 for the shared modules)."""
    parts = module.split(".")
    assert parts[0] == "seadesign", module
    if len(parts) == 1 or parts[1] in SHARED:
        return 0
    if parts[1] not in STAGES:
        raise AssertionError(f"{module}: not in a stage package nor a shared module")
    return 1 + STAGES.index(parts[1])


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """Every ``seadesign`` module a source imports, with its line, inside functions included
    (a lazy import is still a dependency). Relative imports are resolved against ``module``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.startswith("seadesign")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                drop = node.level - 1 if is_package else node.level
                base = base[: len(base) - drop]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            if target.startswith("seadesign"):
                found.append((node.lineno, target))
    return found


#: The package itself re-exports the API (loaded on first use, PEP 562): its one import of a
#: stage, so that ``seadesign.synthesize`` works without naming the stage.
FACADE = ("seadesign", "seadesign.api")


def upward_imports(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports of ``source`` that reach a later stage than ``module``'s own."""
    own = stage_of(module)
    return [
        f"{module}:{line} imports {target} (stage {STAGES[stage_of(target) - 1]})"
        for line, target in imported(source, module, is_package)
        if stage_of(target) > own and (module, target) != FACADE
    ]


def modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_no_module_imports_a_later_stage() -> None:
    problems = []
    for path in modules():
        problems += upward_imports(
            path.read_text(), module_name(path), is_package=path.name == "__init__.py"
        )
    assert not problems, "\n".join(problems)


def test_the_check_sees_an_upward_import() -> None:
    # The check above can fail: a design module that reaches into simulation, a lazy import
    # inside a function and a relative import are all caught; an import of an earlier stage is
    # not.
    src = "from seadesign.sim.simulate import simulate\n"
    assert upward_imports(src, "seadesign.design.pipeline")
    lazy = "def f():\n    import seadesign.verification.gate\n"
    assert upward_imports(lazy, "seadesign.embedded.sil")
    relative = "from ..embedded.codegen import emit\n"
    assert upward_imports(relative, "seadesign.sim.runs")
    assert upward_imports("from seadesign.spec import spec\n", "seadesign.errors")
    assert not upward_imports("from seadesign.spec.spec import Spec\n", "seadesign.sim.runs")


#: Stages that share a rank in the pipeline although the order above is a line: neither imports
#: the other (the exported C is printed from the design, not from a simulation).
SIBLINGS = (("embedded", "sim"),)


def sibling_imports(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports of ``source`` that reach a sibling stage of ``module``'s own."""
    own = module.split(".")[1] if "." in module else ""
    banned = {b for a, b in SIBLINGS if a == own} | {a for a, b in SIBLINGS if b == own}
    return [
        f"{module}:{line} imports {target} (sibling stage {target.split('.')[1]})"
        for line, target in imported(source, module, is_package)
        if len(target.split(".")) > 1 and target.split(".")[1] in banned
    ]


def test_sibling_stages_do_not_import_each_other() -> None:
    problems = []
    for path in modules():
        problems += sibling_imports(
            path.read_text(), module_name(path), is_package=path.name == "__init__.py"
        )
    assert not problems, "\n".join(problems)
    # ... and the check can fail.
    assert sibling_imports("from seadesign.sim.runs import Run\n", "seadesign.embedded.sil")


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (lazy and ``TYPE_CHECKING`` imports included);
    ``from package import submodule`` is an edge to the submodule, not to the package."""
    paths = {module_name(p): p for p in modules()}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names if a.name in paths}
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module in paths:
                subs = {f"{node.module}.{a.name}" for a in node.names} & paths.keys()
                edges |= subs or {node.module}
                if len(subs) < len(node.names):
                    edges.add(node.module)
        graph[name] = edges - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph`` (its strongly connected components of two or more)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles() -> None:
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)
    # ... and the check can fail.
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_belongs_to_a_stage() -> None:
    for path in modules():
        stage_of(module_name(path))


@pytest.mark.parametrize("stage", STAGES)
def test_each_stage_says_what_it_owns_and_may_import(stage: str) -> None:
    doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text()))
    assert doc, f"seadesign/{stage}/__init__.py has no docstring"
    assert "May import" in doc, f"seadesign/{stage}: the docstring does not say what it may import"


def test_no_module_over_the_line_limit() -> None:
    long = [
        f"{path.relative_to(PACKAGE.parent)}: {n} lines"
        for path in modules()
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    ]
    assert not long, f"split along their concerns (limit {MAX_MODULE_LINES}): {long}"


def function_lengths(source: str) -> list[tuple[str, int]]:
    """Every function of ``source`` (nested ones too, methods as ``Class.name``) and its length
    in lines, decorators included."""
    out = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([child.lineno] + [d.lineno for d in child.decorator_list])
                assert child.end_lineno is not None
                out.append((prefix + child.name, child.end_lineno - first + 1))
                walk(child, prefix + child.name + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, prefix + child.name + ".")
            else:
                walk(child, prefix)

    walk(ast.parse(source), "")
    return out


def test_no_function_outgrows_one_screen() -> None:
    long = []
    for path in modules():
        rel = str(path.relative_to(PACKAGE))
        for name, n in function_lengths(path.read_text()):
            if n > MAX_FUNCTION_LINES and f"{rel}:{name}" not in LONG_FUNCTIONS:
                long.append(f"{rel}:{name} ({n} lines)")
    assert not long, f"split into steps (limit {MAX_FUNCTION_LINES} lines): {long}"
    # ... and the check can fail.
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    assert function_lengths(f"def f():\n{body}\n") == [("f", MAX_FUNCTION_LINES + 1)]
