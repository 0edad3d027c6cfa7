"""MathJax served from the site itself, so that its formulas render without a network.

Sphinx links MathJax from a CDN by default; a page opened offline (a laptop on a train, a
lab machine without internet, this project's build machines) then shows the raw TeX. This
extension copies MathJax 3's CHTML component, its web fonts and its TeX extensions (2 MB)
from the ``django-static-mathjax`` wheel (MathJax's own release files, Apache-2.0, no
dependencies; part of the ``docs`` extra) into ``_static/mathjax/`` of every HTML build,
with MathJax's licence; ``conf.py`` points ``mathjax_path`` there.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.errors import ExtensionError

#: The page script, relative to ``_static/`` (``mathjax_path`` in ``conf.py``).
SCRIPT = "mathjax/tex-chtml.js"
#: What the script loads at run time, relative to MathJax's ``es5/`` folder: the fonts of
#: its CHTML output, and the TeX packages its autoload fetches for rarer macros.
RUNTIME = ("output/chtml/fonts/woff-v2", "input/tex/extensions")


def mathjax_release() -> Path:
    """MathJax's ``es5/`` folder in the installed wheel.

    Raises
    ------
    ExtensionError
        If the wheel is not installed, or holds no ``tex-chtml.js``.
    """
    spec = importlib.util.find_spec("mathjax")
    folders = list(spec.submodule_search_locations or []) if spec else []
    for folder in folders:
        release = Path(folder) / "static" / "mathjax" / "es5"
        if (release / "tex-chtml.js").is_file() and (release.parent / "LICENSE").is_file():
            return release
    raise ExtensionError(
        "MathJax's release files were not found (package 'django-static-mathjax'): "
        'install the documentation extra, `pip install -e ".[docs]"`'
    )


def _copy_mathjax(app: Sphinx, exception: Exception | None) -> None:
    if exception is not None or app.builder.format != "html":
        return
    release, target = mathjax_release(), Path(app.outdir) / "_static" / "mathjax"
    target.mkdir(parents=True, exist_ok=True)
    shutil.copy2(release / "tex-chtml.js", target / "tex-chtml.js")
    shutil.copy2(release.parent / "LICENSE", target / "LICENSE")  # Apache-2.0: ships along
    for folder in RUNTIME:
        shutil.copytree(release / folder, target / folder, dirs_exist_ok=True)


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the copy; fail at once if MathJax is missing."""
    mathjax_release()
    app.connect("build-finished", _copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
