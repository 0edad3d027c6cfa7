"""Sphinx configuration of the fbl_pin documentation site.

Build it with ``.venv/bin/sphinx-build -W --keep-going -b html docs docs/_build/html``.
"""

from __future__ import annotations

import fbl_pin

project = "fbl_pin"
author = "the fbl_pin engineers"
copyright = "2026, the fbl_pin engineers"  # noqa: A001 (Sphinx's name)
release = fbl_pin.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]

# Every cross-reference must resolve: warnings are errors in CI (-W --keep-going).
nitpicky = True

autosummary_generate = True
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints"]

html_theme = "pydata_sphinx_theme"
html_title = "fbl_pin"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}
