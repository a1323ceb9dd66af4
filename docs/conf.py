"""Sphinx configuration of skinlod's reference docs: the API from the docstrings (autodoc, numpy-style
docstrings through napoleon), the command line from its argparse parsers (_ext/skinlod_cli.py), the
guides in Markdown (MyST). Built by `scripts/dev docs` and by tests/test_docs.py with warnings as errors."""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

from skinlod import __version__  # noqa: E402  (the installed package the docs describe)

project = "skinlod"
author = "skinlod contributors"
copyright = "skinlod contributors, MIT licence"
version = release = __version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser", "skinlod_cli"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
root_doc = "index"
html_theme = "alabaster"
html_title = f"skinlod {__version__}"
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False}
napoleon_numpy_docstring = True
napoleon_google_docstring = False
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]
