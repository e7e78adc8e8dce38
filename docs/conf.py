"""Sphinx configuration: the Markdown pages (MyST) and the API reference (numpydoc).

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (``tests/test_docs_build.py``).
"""

import contband

project = "contband"
author = "the contband developers"
copyright = "2026, the contband developers"  # noqa: A001 - Sphinx's name
version = release = contband.__version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]

# Markdown: $...$ and $$...$$ math, heading anchors for the [text](page.md#anchor) links
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# API reference: numpydoc sections, members in source order, no class-member tables
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "undoc-members": False}

html_theme = "alabaster"
html_title = f"contband {release}"
html_static_path = []
