"""Sphinx configuration of the fahvctl documentation site.

Build (from the repository root, after ``pip install '.[docs]'``)::

    sphinx-build -W --keep-going -b html docs build/docs

Everything on the site comes from the repository: the API reference from the numpydoc
docstrings, the tutorials from ``notebooks/*.ipynb`` (executed during the build), the CLI
reference from ``fahvctl.cli.build_parser()``, the coefficient and file-format tables from the
parameter files and the loaders (``docs/_ext/fahvctl_site.py``), and the background pages
``docs/*.md`` as they are.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import fahvctl

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "fahvctl"
author = "the fahvctl authors"
copyright = "the fahvctl authors, BSD-3-Clause"  # noqa: A001 - Sphinx's own name
release = fahvctl.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "numpydoc",
    "myst_nb",
    "sphinxarg.ext",
    "fahvctl_site",
]

root_doc = "index"
# docs/README.md is the folder's index on a code host; the site's front page is index.rst.
exclude_patterns = ["README.md", "_build", "Thumbs.db", ".DS_Store"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
templates_path = []

# Broken cross-references fail the build (-W). The site is built without network access
# (no intersphinx inventories), so references into the standard library and the third-party
# packages cannot be resolved; fahvctl's own are all checked.
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|np|scipy|control|ct|pandas|pd|matplotlib|mpl|plt|numba|cvxpy|sympy)"
        r"(\..*)?",
    ),
    (
        r"py:.*",
        r"(typing|collections|collections\.abc|pathlib|fractions|types|argparse|"
        r"dataclasses|enum|os|io|concurrent\.futures)(\..*)?",
    ),
    (
        r"py:class",
        r"(str|int|float|bool|complex|bytes|dict|list|tuple|set|frozenset|object|"
        r"type|callable|Callable|None|NoneType|Path|ndarray|array_like|array-like|Mapping|"
        r"Sequence|Iterable|Iterator|Fraction|MappingProxyType|optional|default|or|of|shape|"
        r"function|Figure|Axes|DataFrame|StateSpace|NonlinearIOSystem|InterconnectedSystem|"
        r"TimeResponseData|OperatingPoint|Exception|ValueError|TypeError|KeyError|OSError|"
        r"RuntimeError)",
    ),
    (
        r"py:exc",
        r"(Exception|ValueError|TypeError|KeyError|OSError|RuntimeError|"
        r"FileNotFoundError|FileExistsError|NotImplementedError|ImportError|SystemExit)",
    ),
]

# --- autodoc / numpydoc ---------------------------------------------------------------------
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and units
autodoc_preserve_defaults = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# --- MyST and the notebooks -----------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 4
nb_execution_mode = "force"  # every build executes the notebooks: an unexecutable one fails it
nb_execution_timeout = 300  # the same per-cell limit as tests/test_notebooks.py
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
os.environ.setdefault("MPLBACKEND", "Agg")  # inherited by the notebooks' kernels

# --- HTML -----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"fahvctl {release}"
html_static_path = []
html_show_sourcelink = False
