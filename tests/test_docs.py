"""The documentation: the README's size, every relative link of README.md and docs/**/*.md,
verify's check names against their page, and the generated references against what they are
generated from. (The site's build itself, warnings as errors, runs in scripts/test.sh and
``nox -s docs``.)"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from urllib.parse import unquote

import pytest
from markdown_it import MarkdownIt
from myst_parser.slugs import github_slugify

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: The README is the front page, not the manual (issue 21): what seadesign is, set-up, a tour,
#: exit codes, one table and links into the site.
README_MAX_BYTES = 10 * 1024
PAGES = sorted([ROOT / "README.md", *DOCS.rglob("*.md")])

_MD = MarkdownIt("commonmark").enable("table")


def _inline_text(token: object) -> str:
    """A heading's text as MyST slugs it: its text and inline-code children, markup dropped."""
    children = getattr(token, "children", None) or []
    return "".join(c.content for c in children if c.type in ("text", "code_inline"))


def anchors(path: Path) -> set[str]:
    """The heading anchors of a Markdown page (GitHub's and MyST's slugs, with their ``-1``,
    ``-2`` suffixes for repeated titles) and its explicit ``(label)=`` targets."""
    tokens = _MD.parse(path.read_text())
    seen: dict[str, int] = {}
    out = set(re.findall(r"^\(([\w-]+)\)=\s*$", path.read_text(), flags=re.MULTILINE))
    for i, tok in enumerate(tokens):
        if tok.type == "heading_open":
            slug = github_slugify(_inline_text(tokens[i + 1]))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def relative_links(path: Path) -> list[str]:
    """Every link and image target of a page that is neither absolute (a scheme) nor a
    same-page-only reference resolved elsewhere."""
    out = []
    for tok in _MD.parse(path.read_text()):
        for child in tok.children or []:
            target = child.attrGet("href") if child.type == "link_open" else None
            if child.type == "image":
                target = child.attrGet("src")
            if target and not re.match(r"^[a-z][a-z0-9+.-]*:", str(target)):
                out.append(str(target))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    """Each relative link points at a file of the checkout, and at a heading or label of it
    when it names an anchor (on GitHub, in a checkout and in the built site alike)."""
    broken = []
    for link in relative_links(page):
        target, _, anchor = unquote(link).partition("#")
        dest = (page.parent / target).resolve() if target else page
        if not dest.exists():
            broken.append(f"{link}: no file {dest.relative_to(ROOT)}")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{link}: no heading or label #{anchor} in {dest.name}")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def test_links_are_checked() -> None:
    """The link check sees the README's links into the site (so it cannot pass vacuously)."""
    links = relative_links(ROOT / "README.md")
    assert any(link.startswith("docs/") for link in links), links


def test_readme_is_small() -> None:
    size = (ROOT / "README.md").stat().st_size
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes, over {README_MAX_BYTES}"


def test_readme_reaches_every_page() -> None:
    """Every page of the site is reachable from the README: linked from it, or from a page it
    links to (the README's dropped sections live in those pages)."""
    reached: set[Path] = set()
    todo = [ROOT / "README.md"]
    while todo:
        page = todo.pop()
        for link in relative_links(page):
            dest = (page.parent / unquote(link).partition("#")[0]).resolve()
            if dest.suffix == ".md" and dest.exists() and dest not in reached:
                reached.add(dest)
                todo.append(dest)
    orphans = {DOCS / "engineering-notes.md"}  # the pointer left where the notes were
    missing = [str(p.relative_to(ROOT)) for p in PAGES if p not in reached | orphans]
    assert not missing or missing == ["README.md"], missing


# --- verify's check names -------------------------------------------------------------------

#: How a check's name is given to each constructor: the positional argument it is.
_NAME_ARGUMENT = {"Check": 0, "timed": 0, "_renamed": 1}


def _pattern(node: ast.expr) -> str | None:
    """A check name's pattern: its literal text with every ``{...}`` field as ``*``."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        parts = [
            v.value if isinstance(v, ast.Constant) else "*"
            for v in node.values
            if isinstance(v, ast.Constant | ast.FormattedValue)
        ]
        return "".join(str(p) for p in parts)
    return None


def emitted_check_patterns() -> set[str]:
    """Every check name verify's code can emit, read from ``seadesign/verification/**/*.py``: the
    name argument of each ``Check(...)``, ``timed(...)`` and ``_renamed(...)`` call, a plain
    variable resolved to the string it was assigned in the module."""
    found: set[str] = set()
    for path in sorted((ROOT / "seadesign" / "verification").rglob("*.py")):
        tree = ast.parse(path.read_text())
        assigned = {
            t.id: _pattern(n.value)
            for n in ast.walk(tree)
            if isinstance(n, ast.Assign)
            for t in n.targets
            if isinstance(t, ast.Name) and _pattern(n.value) is not None
        }
        for n in ast.walk(tree):
            if not (isinstance(n, ast.Call) and isinstance(n.func, ast.Name)):
                continue
            index = _NAME_ARGUMENT.get(n.func.id)
            if index is None or len(n.args) <= index:
                continue
            arg = n.args[index]
            pattern = assigned.get(arg.id) if isinstance(arg, ast.Name) else _pattern(arg)
            if pattern is not None:
                found.add(pattern)
    return found


def _family(pattern: str) -> re.Pattern[str]:
    """The names a check pattern stands for: each ``*`` any non-empty text without brackets
    (``coupled[*]`` matches ``coupled[scenario]``; ``compile[arm/*]`` does not match
    ``compile[precision]``)."""
    return re.compile("".join(r"[^\[\]`]+" if c == "*" else re.escape(c) for c in pattern))


def documented_checks() -> list[str]:
    """The check entries of docs/checks.md: its H3 headings, each one check name in code."""
    text = (DOCS / "checks.md").read_text()
    return re.findall(r"^### `([^`]+)`\s*$", text, flags=re.MULTILINE)


def test_check_names_are_read_from_the_code() -> None:
    """The scan finds verify's families (so the coverage test below cannot pass vacuously)."""
    patterns = emitted_check_patterns()
    for expected in ("sampled[*]", "coupled[*]", "coupled_box[*]", "moving[*]", "yield[*.*]"):
        assert expected in patterns, sorted(patterns)


def test_every_check_verify_emits_is_documented() -> None:
    """A check family verify can emit without its entry on docs/checks.md fails here."""
    entries = documented_checks()
    families = {p: _family(p) for p in emitted_check_patterns()}
    missing = sorted(p for p, f in families.items() if not any(f.fullmatch(e) for e in entries))
    assert not missing, f"docs/checks.md has no entry for: {missing}"


def test_every_documented_check_exists() -> None:
    """An entry on docs/checks.md that no check of verify matches is stale."""
    families = [_family(p) for p in emitted_check_patterns()]
    stale = [e for e in documented_checks() if not any(f.fullmatch(e) for f in families)]
    assert not stale, f"docs/checks.md documents checks verify does not emit: {stale}"


# --- the generated references ---------------------------------------------------------------


@pytest.fixture(scope="module")
def extensions() -> object:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import cli_reference
        import spec_reference
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    return spec_reference, cli_reference


def _leaf_paths(node: dict[str, object], path: str = "") -> list[str]:
    out = []
    props = node.get("properties")
    if isinstance(props, dict):
        for name, child in props.items():
            out.append(f"{path}.{name}" if path else name)
            out += _leaf_paths(child, f"{path}.{name}" if path else name)
    for key in ("items", "additionalProperties"):
        child = node.get(key)
        if isinstance(child, dict):
            out += _leaf_paths(child, path + ("[]" if key == "items" else ".*"))
    for alt in node.get("oneOf", []) if isinstance(node.get("oneOf"), list) else []:
        out += _leaf_paths(alt, path)
    return out


def test_spec_reference_has_every_field(extensions: tuple[object, object]) -> None:
    """Every field of the JSON Schema appears in its object's section, with its default."""
    from seadesign.spec.spec_format import json_schema

    spec_reference = extensions[0]
    schema = json_schema()
    text = spec_reference.render(schema)
    sections = dict(spec_reference.objects(schema))
    missing = []
    for field in _leaf_paths(schema):
        parent, _, name = field.rpartition(".")
        if parent in sections and f"| `{name}` |" not in text:
            missing.append(field)
    assert not missing, missing
    assert len(sections) > 10
    for path in sections:
        assert f"### `{path}`" in text or path == ""


def test_cli_reference_has_every_visible_option(extensions: tuple[object, object]) -> None:
    """Every option of every command that ``--help`` shows is in the generated reference, in
    that command's section; a hidden one is not."""
    import typer

    from seadesign.cli.main import app

    cli_reference = extensions[1]
    text = cli_reference.render(app)
    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name="seadesign")
    commands = {"": (root, ctx)}
    for name in root.list_commands(ctx):
        cmd = root.get_command(ctx, name)
        commands[name] = (cmd, cmd.context_class(cmd, info_name=name, parent=ctx))
    sections = re.split(r"^\(cli-", text, flags=re.MULTILINE)
    by_name = {s.split(")=", 1)[0]: s for s in sections if ")=" in s}
    for name, (cmd, cctx) in commands.items():
        if getattr(cmd, "hidden", False):
            assert f"`seadesign {name}`" not in text
            continue
        section = by_name[name or "global"]
        for param in cmd.get_params(cctx):
            opts = [o for o in (*param.opts, *param.secondary_opts) if o.startswith("-")]
            for opt in opts:
                shown = param.get_help_record(cctx) is not None
                present = re.search(rf"(?<![\w-]){re.escape(opt)}(?![\w-])", section)
                assert bool(present) == shown, (name, opt, shown)
