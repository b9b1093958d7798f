"""Sphinx configuration of the hfcosim reference docs.

Build (CI runs this with warnings as errors, ``tests/test_docs.py``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The Markdown pages of docs/ are read by myst-parser; the API pages under docs/api/ are
generated from the numpydoc docstrings by autodoc.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))          # document this checkout, installed or not

import hfcosim  # noqa: E402

project = "hfcosim"
author = "hfcosim developers"
copyright = "hfcosim developers"
release = hfcosim.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"

# Not pages: build output, editor and notebook checkpoints.  Add a Markdown file of
# docs/ here if it is notes rather than a page of the docs.
exclude_patterns = [
    "_build",
    "**/.ipynb_checkpoints",
    "Thumbs.db",
    ".DS_Store",
]

# -- autodoc and numpydoc ------------------------------------------------------------

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"             # the numpydoc sections carry types and units
autodoc_mock_imports = []
numpydoc_show_class_members = False    # autodoc lists the members; no autosummary tables
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- Markdown -------------------------------------------------------------------------

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# -- HTML -----------------------------------------------------------------------------

html_theme = "alabaster"
html_title = f"hfcosim {release}"
html_static_path = []
