"""The documentation site (docs/): every public name documented, listed and linked; the site
builds with every cross-reference resolved and renders in a real browser; the docstring
examples are true (they run here, in the test command).

The site is built once per session, into a temporary folder, by ``sphinx-build -W
--keep-going`` with the repository's docs/conf.py (``nitpicky = True``): the test that the
build is clean and the browser tests share that build. The build here runs no code
(``-D fbl_pin_run_code=0``: no notebook, no study; the test command runs those itself, and
a build that ran them would repeat minutes of work): it takes about 20 s of one core.
``.ci/run`` builds the full site, notebooks and studies run, after the tests.
"""

from __future__ import annotations

import doctest
import importlib.util
import inspect
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import fbl_pin
from browser import dump_dom, read_png, screenshot

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API = DOCS / "api.rst"

#: Names of ``__all__`` that are not API pages: the version string (the site's title shows it).
NOT_PAGES = {"__version__"}

#: Public functions and classes whose docstrings carry an ``Examples`` section, and the
#: number of examples (``>>>`` lines) each must have run: a section deleted or emptied fails.
DOCTESTED = {
    "load_robot": 3,
    "Quintic": 5,
    "Gains.from_natural_frequency": 3,
    "make_controller": 5,
    "rotation_vector": 4,
}


def _load_conf() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fbl_pin_docs_conf", DOCS / "conf.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CONF = _load_conf()


def own_docstring(obj: Any) -> str:
    """The docstring written for ``obj`` itself (a class's is not inherited from a base)."""
    if inspect.isclass(obj):
        doc = obj.__dict__.get("__doc__")
    else:
        doc = getattr(obj, "__doc__", None)
    return inspect.cleandoc(doc) if isinstance(doc, str) else ""


def documentation(name: str) -> str:
    """What the site shows as the description of the public name ``name``."""
    obj = getattr(fbl_pin, name)
    if inspect.isclass(obj) or inspect.isroutine(obj) or inspect.ismodule(obj):
        return own_docstring(obj)
    return CONF.data_comment(name)  # a data object: its ``#:`` comment where it is assigned


def api_reference_names(text: str) -> list[str]:
    """The entries of the ``autosummary`` list of an api.rst text."""
    block = text.split(".. autosummary::", 1)[1]
    names = []
    for line in block.splitlines()[1:]:
        if line.strip().startswith(":") or not line.strip():
            continue
        if not line.startswith("   "):
            break
        names.append(line.strip())
    return names


# -- every public name is documented and listed -----------------------------------------------


def test_every_public_name_has_its_own_description() -> None:
    missing = [name for name in fbl_pin.__all__ if len(documentation(name).split()) < 3]
    assert not missing, f"public names without a docstring (or #: comment): {missing}"


def test_the_docstring_check_sees_a_missing_or_inherited_docstring() -> None:
    class Documented:
        """A documented base."""

    class Undocumented(Documented):
        pass

    def bare() -> None:
        pass

    assert own_docstring(Documented) == "A documented base."
    assert own_docstring(Undocumented) == ""  # inspect.getdoc would give the base's
    assert own_docstring(bare) == ""


def test_a_data_object_is_described_by_the_comment_where_it_is_assigned(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # MAX_JOINTS is assigned in robot.py under a #: comment; codegen.laws has a LAWS of its
    # own (another dict): the public LAWS must get the registry's comment, not that one's.
    assert "joints" in CONF.data_comment("MAX_JOINTS")
    assert CONF.data_comment("LAWS").startswith("Every law, by name")
    assert CONF.data_comment("__version__").startswith("The version")  # inside a try:
    monkeypatch.setattr(fbl_pin, "UNDOCUMENTED", 3, raising=False)  # assigned nowhere
    assert documentation("UNDOCUMENTED") == ""


def test_api_reference_lists_every_public_name_once() -> None:
    listed = api_reference_names(API.read_text(encoding="utf-8"))
    assert len(listed) == len(set(listed)), "a name is listed twice in docs/api.rst"
    public = set(fbl_pin.__all__) - NOT_PAGES
    assert sorted(public - set(listed)) == [], "public names missing from docs/api.rst"
    assert sorted(set(listed) - public) == [], "docs/api.rst lists names that are not public"


def test_the_list_reader_sees_a_missing_name() -> None:
    text = API.read_text(encoding="utf-8")
    assert "simulate" in api_reference_names(text)
    without = re.sub(r"^   simulate\n", "", text, flags=re.MULTILINE)
    assert "simulate" not in api_reference_names(without)
    assert len(api_reference_names(without)) == len(api_reference_names(text)) - 1


def test_nitpick_ignores_only_foreign_names() -> None:
    # With no internet there is no intersphinx: the types of NumPy, CasADi, Pinocchio, ...
    # are ignored by name. None of fbl_pin's own names may be ignored.
    assert CONF.nitpicky is True
    own = [f"fbl_pin.{name}" for name in fbl_pin.__all__] + ["fbl_pin", "Robot", "simulate"]
    for role, pattern in CONF.nitpick_ignore_regex:
        for name in own:
            assert not re.fullmatch(pattern, name), (role, pattern, name)
    assert re.fullmatch(CONF.nitpick_ignore_regex[0][1], "numpy.ndarray")


# -- the docstring examples are true ----------------------------------------------------------


def _docstring_examples() -> list[tuple[str, doctest.DocTest]]:
    finder = doctest.DocTestFinder(recurse=False)
    found = []
    for dotted in DOCTESTED:
        obj: Any = fbl_pin
        for part in dotted.split("."):
            obj = getattr(obj, part)
        tests = finder.find(obj, name=f"fbl_pin.{dotted}", globs={})
        assert len(tests) == 1, dotted
        found.append((dotted, tests[0]))
    return found


@pytest.mark.parametrize(("dotted", "test"), _docstring_examples(), ids=list(DOCTESTED))
def test_docstring_examples_print_what_they_say(dotted: str, test: doctest.DocTest) -> None:
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report: list[str] = []
    result = runner.run(test, out=report.append)
    assert result.failed == 0, "".join(report)
    assert result.attempted == DOCTESTED[dotted], f"{dotted}: {result.attempted} examples ran"


def test_a_wrong_example_fails() -> None:
    # The runner above would catch a docstring whose printed value is wrong.
    parser = doctest.DocTestParser()
    wrong = parser.get_doctest(
        ">>> from fbl_pin import load_robot\n>>> load_robot('two_link').nv\n3\n",
        {},
        "wrong",
        None,
        0,
    )
    result = doctest.DocTestRunner().run(wrong, out=lambda _: None)
    assert result.failed == 1


# -- the site builds with every reference resolved ---------------------------------------------


@dataclass(frozen=True)
class Build:
    html: Path
    returncode: int
    warnings: list[str]
    seconds: float


def _build_site(out: Path) -> Build:
    environment = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    command = [
        sys.executable,
        "-m",
        "sphinx",
        "-E",
        "-W",
        "--keep-going",
        "-q",
        "-b",
        "html",
        "-D",
        "fbl_pin_run_code=0",
        "-d",
        str(out / "doctrees"),
        str(DOCS),
        str(out / "html"),
    ]
    start = time.perf_counter()
    done = subprocess.run(
        command, env=environment, capture_output=True, text=True, timeout=900, check=False
    )
    seconds = time.perf_counter() - start
    warnings = [
        line
        for line in done.stderr.splitlines()
        if re.search(r"\b(WARNING|ERROR|CRITICAL)\b", line) and "[IPKernelApp]" not in line
    ]
    return Build(out / "html", done.returncode, warnings, seconds)


@pytest.fixture(scope="session")
def site(tmp_path_factory: pytest.TempPathFactory) -> Build:
    """The site built once per test run (API reference, guide; no code run), in a temp folder.

    Under pytest-xdist every worker that runs one of these tests asks for it; the first
    builds under a file lock in the run's shared temporary folder and the others read its
    result, so the ~20 CPU-s build happens once (and two builds never write docs/generated/
    at the same time).
    """
    import fcntl

    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # the folder all workers of this run share
    out = shared / "docs-site"
    with open(shared / "docs-site.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        record = out / "build.json"
        if record.is_file():
            saved = json.loads(record.read_text())
            return Build(Path(saved["html"]), saved["returncode"], saved["warnings"], 0.0)
        out.mkdir(exist_ok=True)
        build = _build_site(out)
        saved = {"html": str(build.html), "returncode": build.returncode}
        record.write_text(json.dumps({**saved, "warnings": build.warnings}))
        return build


@pytest.mark.slow
def test_site_builds_with_every_reference_resolved(site: Build) -> None:
    assert site.warnings == [], "\n".join(site.warnings)
    assert site.returncode == 0
    # Every public name got its page, and the pages link to each other: the simulate page
    # links Robot-side names it mentions, resolved by nitpicky cross-referencing.
    for name in set(fbl_pin.__all__) - NOT_PAGES:
        assert (site.html / "generated" / f"fbl_pin.{name}.html").is_file(), name
    simulate = (site.html / "generated" / "fbl_pin.simulate.html").read_text(encoding="utf-8")
    assert 'href="fbl_pin.Plant.html' in simulate


@pytest.mark.slow
def test_a_class_page_documents_its_members(site: Build) -> None:
    # The autosummary class template documents members, so Controller.compute is a target.
    page = (site.html / "generated" / "fbl_pin.Controller.html").read_text(encoding="utf-8")
    assert 'id="fbl_pin.Controller.compute"' in page
    laws = (site.html / "generated" / "fbl_pin.LAWS.html").read_text(encoding="utf-8")
    assert "Every law, by name" in laws  # the #: comment, not dict's docstring
    assert "dict() -&gt; new empty dictionary" not in laws


# -- the site in a real browser ----------------------------------------------------------------

#: Width x height of the screenshots [px].
VIEW = (1280, 900)


def _ink(png: Path) -> float:
    """Fraction of the pixels that are not (near) white."""
    pixels = read_png(png).astype(int)
    assert pixels.shape == (VIEW[1], VIEW[0], 3)
    return float(np.mean(pixels.min(axis=2) < 235))


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.parametrize(
    ("page", "heading", "links"),
    [
        ("index.html", "fbl_pin", ["api.html", "getting-started.html", "guide/index.html"]),
        (
            "generated/fbl_pin.simulate.html",
            "fbl_pin.simulate",
            ["../api.html", "../index.html", "fbl_pin.Plant.html"],
        ),
    ],
    ids=["index", "api-simulate"],
)
def test_page_renders_with_its_navigation(
    site: Build, tmp_path: Path, page: str, heading: str, links: list[str]
) -> None:
    # (A build with warnings still writes every page: the rendering is checked either way.)
    path = site.html / page
    png = screenshot(path, tmp_path / "page.png", width=VIEW[0], height=VIEW[1], budget_ms=2000)
    # Measured at 1280 x 900: a blank page has 0 % ink, a heading and a line of text
    # without any style sheet (an error page, a theme that failed to load) 0.25 %, these
    # two pages with the pydata theme's header, side bars and text 5.7 %. 1 % lies between.
    ink = _ink(png)
    assert ink > 0.01, f"{png} is (nearly) blank: {ink:.2%} ink"
    dom = dump_dom(path, width=VIEW[0], height=VIEW[1], budget_ms=2000)
    assert f"<h1>{heading}" in dom
    navigation = dom.split('class="bd-header', 1)[1]
    assert "API reference" in navigation  # the header's navigation bar
    for link in links:
        assert f'href="{link}' in dom, link
    # The theme's script ran (it sets the colour mode on the root element).
    assert re.search(r'<html[^>]*data-mode="', dom), dom[:500]


@pytest.mark.browser
@pytest.mark.slow
def test_formulas_render_offline_from_the_sites_own_mathjax(site: Build) -> None:
    # The browser of these tests reaches no network (browser.BASE_FLAGS map every host to
    # nothing), as a reader offline: a MathJax linked from a CDN leaves every formula as
    # raw TeX and no <mjx-container> at all.
    pages = sorted(
        path
        for path in site.html.glob("guide/*.html")
        if 'class="math' in path.read_text(encoding="utf-8")
    )
    assert len(pages) >= 4  # controllers, robots, training, trajectories
    for page in pages:
        html = page.read_text(encoding="utf-8")
        assert re.search(r'<script[^>]*src="\.\./_static/mathjax/tex-chtml\.js"', html), page
        assert "cdn.jsdelivr" not in html and "mathjax@" not in html, page
        dom = dump_dom(page, width=VIEW[0], height=VIEW[1], budget_ms=5000)
        formulas = html.count('class="math')
        # every formula typeset (a display of aligned equations may add containers), none
        # left as TeX, none in MathJax's error box (an unknown macro, a missing extension)
        assert dom.count("<mjx-container") >= formulas, page
        assert "<mjx-merror" not in dom, page
        assert "\\(" not in dom and "\\[" not in dom, page
    # the fonts the CHTML output asks for are on the site
    fonts = site.html / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2"
    assert (fonts / "MathJax_Main-Regular.woff").is_file()
    # and MathJax's licence with the files it covers (Apache-2.0)
    assert "Apache License" in (site.html / "_static" / "mathjax" / "LICENSE").read_text()
