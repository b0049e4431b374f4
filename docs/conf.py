"""Sphinx configuration of seadesign's documentation site.

Built by ``nox -s docs`` and ``scripts/test.sh``::

    sphinx-build -W --keep-going -b html docs build/docs/html
    sphinx-build -W --keep-going -b doctest docs build/docs/doctest

Pages are MyST Markdown, so they read the same on GitHub and in a checkout; the spec and CLI
references are generated at build time (``_ext/spec_reference.py``, ``_ext/cli_reference.py``).
Why Sphinx, MyST and furo: ``architecture.md``, "The documentation site"."""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "seadesign"
author = "the seadesign maintainers"
release = metadata.version("seadesign")
version = release
copyright = "seadesign's authors (MIT)"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "spec_reference",
    "cli_reference",
]

# MyST: $$ display math (with the paper's equation numbers as \tag), ::: fences, definition
# lists, and heading anchors down to H3, so [text](page.md#section) links resolve (checked on
# every build: warnings are errors).
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "_ext"]
root_doc = "index"
nitpicky = False

html_theme = "furo"
html_title = f"seadesign {release}"
html_show_sourcelink = False

# Every example a page or a docstring holds runs in `-b doctest`; they start from the
# repository's root, where the bundled specs are.
doctest_global_setup = f"""
import os
os.chdir({str(DOCS.parent)!r})
"""
