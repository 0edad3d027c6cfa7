"""Sphinx configuration of the fbl_pin documentation site.

Build it with ``PYTHONPATH=src .venv/bin/sphinx-build -W --keep-going -b html docs
docs/_build/html`` (the README's "Documentation" section; ``.ci/run`` does the same).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import re
import shutil
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import fbl_pin

DOCS = Path(__file__).resolve().parent
SOURCE = Path(fbl_pin.__file__).resolve().parent

project = "fbl_pin"
author = "the fbl_pin engineers"
copyright = "2026, the fbl_pin engineers"  # Sphinx's name for it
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

# Every module in docs/_ext/ is an extension of this site, loaded without listing it here:
# a page that needs a directive brings its extension as one file.
sys.path.insert(0, str(DOCS / "_ext"))
extensions += sorted(path.stem for path in (DOCS / "_ext").glob("*.py") if path.stem[0] != "_")

templates_path = ["_templates"]

# MathJax from the site itself (docs/_ext/fbl_offline_math.py copies it), not from a CDN:
# formulas render offline. Relative paths are relative to _static/.
mathjax_path = "mathjax/tex-chtml.js"

# Every cross-reference must resolve: warnings are errors in CI (-W --keep-going).
nitpicky = True
# The build machine has no internet, so intersphinx cannot fetch the inventories of NumPy,
# CasADi, Pinocchio, MuJoCo, Matplotlib or Python itself. References to THEIR types (from
# the numpydoc type fields) are therefore ignored, by name, here; references to fbl_pin's
# own names are never ignored and must resolve.
_EXTERNAL = (
    r"(numpy|np|casadi|ca|pinocchio|pin|mujoco|matplotlib|scipy|sympy|pyarrow|dask|"
    r"distributed|meshcat|yourdfpy|tqdm|pathlib|os|collections|typing|abc|"
    r"collections\.abc|numpy\.typing|concurrent\.futures)(\.\w+)*"
)
nitpick_ignore_regex = [
    (r"py:.*", _EXTERNAL),
]

autosummary_generate = True
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
# The type of a parameter ("plant : Robot or Plant") links the public classes it names, and
# only those: every other word of a type ("float, optional", "array_like, shape (n,)",
# "numpy.ndarray") stays text, so a type field can never make a reference that does not
# resolve (numpydoc's default would link every word and need hundreds of ignores). numpydoc
# also adds its own aliases into the Python and NumPy manuals (float -> python:float, ...),
# which cannot resolve without intersphinx; _only_our_type_links drops them.
numpydoc_xref_param_type = True
numpydoc_xref_ignore = "all"
numpydoc_xref_aliases = {
    name: f"fbl_pin.{name}"
    for name in fbl_pin.__all__
    if name[0].isupper() and isinstance(getattr(fbl_pin, name), type)
}

# The studies: notebooks/*.ipynb (stripped in git) are run when the site is built, and
# docs/notebooks/ (ignored by git; the page notebooks.md lists it) receives the executed
# copies, which myst-nb renders as they are (nb_execution_mode "off": it executes nothing
# itself). They are run here rather than by myst-nb because myst-nb runs them one after the
# other inside one read batch (4-5 min measured on the shared 2-core machine); run two at a
# time they take about half (about 80 CPU-s in all, on a warm kernel and network cache: CI
# builds the site after the tests). An executed copy is kept in docs/_build/.notebooks/
# under a key of the notebook's bytes and of every source file of the package, so a local
# rebuild reruns only what changed; CI starts without docs/_build and runs them all. A
# cell that raises, or runs longer than NOTEBOOK_CELL_TIMEOUT_S, fails the build with the
# cell and its error.
NOTEBOOKS = DOCS.parent / "notebooks"
STUDIES = DOCS / "notebooks"
EXECUTED = DOCS / "_build" / ".notebooks"
NOTEBOOK_CELL_TIMEOUT_S = 600
NOTEBOOK_WORKERS = 2


#: Installed distributions a notebook's outputs also depend on (their versions are keyed).
NOTEBOOK_DEPENDENCIES = ("pin", "casadi", "mujoco", "numpy", "scipy", "matplotlib")


def _package_digest() -> str:
    """SHA-256 of every source file of the package and the versions of its dependencies."""
    from importlib.metadata import PackageNotFoundError, version

    digest = hashlib.sha256()
    for path in sorted(SOURCE.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            digest.update(str(path.relative_to(SOURCE)).encode() + b"\0" + path.read_bytes())
    for name in NOTEBOOK_DEPENDENCIES:
        try:
            digest.update(f"{name}=={version(name)}\0".encode())
        except PackageNotFoundError:
            digest.update(f"{name} absent\0".encode())
    return digest.hexdigest()


def _execute_notebook(source: Path, executed: Path) -> float:
    """Run ``source`` in a fresh kernel (cwd: notebooks/, as the tests run it) into ``executed``."""
    import nbclient
    import nbformat

    start = time.perf_counter()
    notebook = nbformat.read(source, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=NOTEBOOK_CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()
    executed.parent.mkdir(parents=True, exist_ok=True)
    partial = executed.with_suffix(".partial")
    nbformat.write(notebook, partial)
    partial.replace(executed)
    return time.perf_counter() - start


def execute_notebooks() -> dict[str, float]:
    """Put an executed copy of every notebook into docs/notebooks/; seconds spent per notebook.

    Notebooks whose executed copy for the current key is in docs/_build/.notebooks/ are not
    run again (they appear with 0 s).
    """
    from sphinx.util import logging

    logger = logging.getLogger("fbl_pin.docs")
    STUDIES.mkdir(exist_ok=True)
    sources = sorted(NOTEBOOKS.glob("*.ipynb"))
    for stale in STUDIES.glob("*.ipynb"):
        if stale.name not in {source.name for source in sources}:
            stale.unlink()
    package = _package_digest()
    wanted = {}
    for source in sources:
        key = hashlib.sha256(source.read_bytes() + package.encode()).hexdigest()[:16]
        wanted[source] = EXECUTED / f"{source.stem}-{key}.ipynb"
    missing = [source for source, executed in wanted.items() if not executed.is_file()]
    seconds = dict.fromkeys((source.name for source in sources), 0.0)
    if missing:
        logger.info("running %d notebooks, %d at a time", len(missing), NOTEBOOK_WORKERS)
        with ThreadPoolExecutor(NOTEBOOK_WORKERS) as pool:
            runs = {pool.submit(_execute_notebook, s, wanted[s]): s for s in missing}
            for run in as_completed(runs):
                seconds[runs[run].name] = run.result()  # a failed cell raises here
                logger.info("ran %s in %.1f s", runs[run].name, seconds[runs[run].name])
    for source, executed in wanted.items():
        copy = STUDIES / source.name
        if not copy.is_file() or copy.read_bytes() != executed.read_bytes():
            shutil.copyfile(executed, copy)
    return seconds


nb_execution_mode = "off"

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints"]

html_theme = "pydata_sphinx_theme"
html_title = "fbl_pin"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}


@functools.cache
def _sources() -> dict[str, str]:
    """Source text of every module of the package, by dotted module name."""
    modules = {}
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path.read_text(encoding="utf-8")
    return modules


def data_comment(name: str) -> str:
    """The ``#:`` comment above the assignment that defines the public data object ``name``.

    A public data object (``fbl_pin.LAWS``, ``fbl_pin.MAX_JOINTS``, ...) is documented, as
    Sphinx reads attributes, by a ``#:`` comment in the module that assigns it; ``fbl_pin``
    only re-exports it, so autodoc, reading ``fbl_pin/__init__.py``, finds no comment. This
    finds the module whose global ``name`` IS the public object (identity, not just the same
    name: ``codegen.laws.LAWS`` is another dict) and returns its comment, or ``""``.
    """
    from sphinx.pycode import ModuleAnalyzer

    public = getattr(fbl_pin, name)
    assignment = re.compile(rf"^\s*{re.escape(name)}\b[^=\n]*=", re.MULTILINE)
    for module_name, text in _sources().items():
        if not assignment.search(text):
            continue
        if getattr(importlib.import_module(module_name), name, None) is not public:
            continue
        comment = ModuleAnalyzer.for_module(module_name).find_attr_docs().get(("", name))
        if comment:
            return "\n".join(comment).strip()
    return ""


def _document_data(
    app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """Give a public data object its ``#:`` comment instead of its type's docstring."""
    if what != "data" or not name.startswith("fbl_pin.") or name.count(".") != 1:
        return
    lines[:] = data_comment(name.split(".", 1)[1]).splitlines()
    if isinstance(obj, int | float | str) and not isinstance(obj, bool):
        lines += ["", f"The value is ``{obj!r}``."]


def setup(app: Any) -> None:
    """Connect the hooks of this configuration."""
    app.connect("autodoc-process-docstring", _document_data, priority=100)
    # ``-D fbl_pin_run_code=0`` builds the pages without running any code: no notebook is
    # run (one without an executed copy is rendered as its stripped source) and the study
    # extensions of docs/_ext/ are told to skip (their ``fbl_pin_studies = "skip"``). The
    # test suite's build uses it: it checks the API pages and the navigation, while the
    # test command runs the notebooks and the studies themselves.
    app.add_config_value("fbl_pin_run_code", True, "env", bool)
    app.connect("config-inited", _skip_studies)
    app.connect("config-inited", _only_our_type_links, priority=900)
    app.connect("builder-inited", _prepare_notebooks)


def _only_our_type_links(app: Any, config: Any) -> None:
    """After numpydoc's own config-inited handler: type fields link fbl_pin's classes only."""
    config.numpydoc_xref_aliases_complete = dict(numpydoc_xref_aliases)


def _skip_studies(app: Any, config: Any) -> None:
    if not config.fbl_pin_run_code and "fbl_pin_studies" in config:
        config.fbl_pin_studies = "skip"


def _prepare_notebooks(app: Any) -> None:
    if app.config.fbl_pin_run_code and app.builder.format == "html":
        execute_notebooks()
        return
    STUDIES.mkdir(exist_ok=True)
    for source in NOTEBOOKS.glob("*.ipynb"):
        copy = STUDIES / source.name
        if not copy.is_file() or copy.stat().st_mtime < source.stat().st_mtime:
            shutil.copyfile(source, copy)  # a changed notebook is shown as it now reads


# Top-level pages have no section to navigate: no empty left sidebar there.
html_sidebars = {
    page: []
    for page in ("index", "getting-started", "choosing", "reproduction", "architecture", "api")
}
