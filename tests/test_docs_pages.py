"""The site's pages and the docs/_ext extensions that build their numbers.

- the "Choosing a controller" table is the comparison study's output, row for row and
  number for number, and its numbers are the physics of the thesis's mass change;
- the reproduction page shows every figure the study writes, and its table and notes;
- text from result files is escaped on its way into HTML;
- the pages cross-reference only public names, and the architecture page's tables are read
  from the code (the test's LAYERS, the registries).

The slow test runs the very comparison the docs build runs (same call, same network cache
keys), so that in CI, where the site is built after the tests, the build reads its
networks from the cache instead of training them.
"""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path
from typing import Any

import pytest
from docutils import nodes
from docutils.core import publish_from_doctree
from docutils.utils import new_document

import fbl_pin as fp
from fbl_pin.controllers import LAWS
from fbl_pin.studies.compare import RETRAINED, ComparisonRow
from fbl_pin.studies.reproduction import Reproduction, Row

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
choosing = importlib.import_module("fbl_choosing")
reproduction = importlib.import_module("fbl_reproduction")
registries = importlib.import_module("fbl_registries")

#: The pages this test covers (docs/notebooks.md and docs/api.rst are docsbuild's).
PAGES = [
    DOCS / "index.md",
    DOCS / "getting-started.md",
    DOCS / "choosing.md",
    DOCS / "reproduction.md",
    DOCS / "architecture.md",
    *sorted((DOCS / "guide").glob("*.md")),
]


def _cells(table: nodes.table) -> list[list[str]]:
    """The body rows of a docutils table, as text."""
    body = next(iter(table.findall(nodes.tbody)))
    return [[entry.astext() for entry in row.findall(nodes.entry)] for row in body.children]


def _html(*children: nodes.Node) -> str:
    document = new_document("<test>")
    for child in children:
        document += child
    return publish_from_doctree(document, writer="html5").decode()


# -- the choosing page -------------------------------------------------------------------------
def _table_of(scenario: str) -> tuple[fp.Comparison, dict[str, Any]]:
    """The docs build's comparison of ``scenario``, checked row for row against its table."""
    comparison = choosing.comparison_for(choosing.QUICK_ITERATIONS, scenario)
    rows = choosing.choices(comparison, scenario)
    # one row per controller of the study, in its order: every joint-space law the study
    # trains for, then the network laws retrained on the scenario's true arm
    assert [row.controller for row in rows] == choosing.entries()
    assert {row.law for row in rows} == {
        name for name, law in LAWS.items() if not law.task_space and law.network != "nfl-literal"
    }
    cells = _cells(choosing.table_node(rows, "caption"))
    for choice, cell, study in zip(rows, cells, comparison.rows, strict=True):
        assert study.controller == choice.controller == cell[0]
        assert choice.max_error == study.worst_error
        assert choice.final_error == study.worst_final_error
        assert choice.compute_us == pytest.approx(study.compute_time * 1e6, rel=1e-12)
        assert cell[3:6] == [
            format(study.worst_error, ".3g"),
            format(study.worst_final_error, ".3g"),
            format(study.compute_time * 1e6, ".3g"),
        ]
        assert cell[6] == ("yes" if LAWS[choice.law].casadi_form else "no")
        assert choosing.value(rows, f"{choice.controller}/max") == cell[3]
        named, target = choosing.role_target(f"{scenario}:{choice.controller}/final")
        assert named == scenario and choosing.value(rows, target) == cell[4]
    # the networks were trained as the page states
    assert comparison.settings["training_samples"] == choosing.SAMPLES
    assert comparison.settings["training_iterations"] == choosing.QUICK_ITERATIONS
    return comparison, {row.controller: row for row in rows}


@pytest.mark.slow
def test_choosing_table_is_the_comparison_and_the_physics():
    """The docs build's comparison: every row, every number, and what physics says of them."""
    _, by_name = _table_of("mass-change-0")
    # CTC with the nominal model after the thesis's mass change: 0.0277 / 0.1048 rad
    # (tests/test_compare.py; thesis Fig. 5.5-5.6 read 0.027 / 0.09), worst joint 0.1048
    assert by_name["ctc"].max_error == pytest.approx(0.1048, rel=0.01)
    # fl (feed-forward) is computed torque written in Lie derivatives: the same law, the same
    # run to rounding
    assert by_name["fl"].max_error == pytest.approx(by_name["ctc"].max_error, rel=1e-6)
    # Slotine-Li converges whatever the masses: within the literature's 2.28e-4 rad over
    # the last 0.5 s (tests/test_compare.py measures 3.8e-6)
    assert by_name["adaptive"].final_error <= 2.3e-4
    # networks trained on the changed arm remove the model error: >= 10x below the same
    # law trained on the nominal arm, over the last 0.5 s (measured 77x and 320x)
    for law in ("nctc", "nfl-ff"):
        assert 10 * by_name[f"{law}-retrained"].final_error <= by_name[law].final_error
    # ... but the thesis's NFL outer loop (no feed-forward, eq. 4.42) keeps its lag: the
    # retrained NFL sits on fl-thesis's floor with the exact model on the ideal plant
    # (q̈_d / K_p, 1.3e-2 rad), within 25 % as in tests/test_compare.py
    arm = fp.load_robot("two_link")
    ideal = fp.simulate(arm, fp.make_controller("fl-thesis", arm), fp.Quintic([0, 0], [1, 1], 2))
    assert by_name["nfl-retrained"].max_error == pytest.approx(
        max(ideal.metrics.max_abs_error), rel=0.25
    )


@pytest.mark.slow
def test_choosing_drive_table_is_the_comparison_and_the_physics():
    """The page's second table: the arm with the geared drives its URDF does not state."""
    _, by_name = _table_of("drive-full")
    # CTC with the URDF model misses ~1 N m of friction and 1 kg m² of rotor inertia per
    # joint: 1.68e-2 rad, deterministic (tests/test_compare.py runs the same scenario)
    assert by_name["ctc"].max_error == pytest.approx(0.0168, rel=0.02)
    assert by_name["fl"].max_error == pytest.approx(by_name["ctc"].max_error, rel=1e-6)
    # networks trained on this arm's measured (smoothed encoder) data learn the drives:
    # the page's seed-0 networks lie in the range it states for training seeds 0-19,
    # 8-20x below the model-based law with the same outer loop (recorded in the
    # fbl_pin.studies.compare docstring: 8.1-19.9x and 8.7-19.5x; seed 0 at 200
    # iterations 15.4x and 16.4x). Outside it, the page's range is out of date.
    for network, model_based in (("nctc-retrained", "ctc"), ("nfl-ff-retrained", "fl")):
        ratio = by_name[model_based].max_error / by_name[network].max_error
        assert 8 <= ratio <= 20, (network, ratio)
    # the online correction, from causal differences of the counts, gains little or
    # nothing, as the page says (measured 0.016 against CTC's 0.0168 rad)
    assert by_name["nctc-online-retrained"].max_error > 0.5 * by_name["ctc"].max_error
    assert by_name["nctc-retrained"].data == "10,000 samples, arm with its drives"
    assert by_name["nctc"].data == "10,000 samples, nominal arm"


def _row(controller: str, error: float | None = 0.01) -> ComparisonRow:
    if error is None:
        return ComparisonRow(
            "mass-change-0", "pinocchio", controller, None, None, None, None, "at t = 1 s"
        )
    return ComparisonRow(
        "mass-change-0", "pinocchio", controller, [error, error / 2], [error / 10, 0.0],
        [50.0, 20.0], 2e-5,
    )  # fmt: skip


def test_choosing_rows_say_what_each_law_needs():
    # every law the page can list says what model it needs (a new law fails here until
    # docs/_ext/fbl_choosing.py's MODEL_NEEDED names it)
    laws = {name.removesuffix(RETRAINED) for name in choosing.entries()}
    assert laws <= set(choosing.MODEL_NEEDED)
    comparison = fp.Comparison(
        [_row("ctc"), _row("nctc"), _row("nctc-retrained"), _row("adaptive"), _row("nfl", None)],
        {},
        settings={"training_samples": 1234},
    )
    rows = {row.controller: row for row in choosing.choices(comparison)}
    assert rows["ctc"].data == "none"
    assert rows["nctc"].data == "1,234 samples, nominal arm"
    assert rows["nctc-retrained"].data == "1,234 samples, changed arm"
    assert rows["nctc-retrained"].law == "nctc"
    assert rows["adaptive"].data == "none (online)"
    assert rows["ctc"].max_error == 0.01 and rows["ctc"].final_error == 0.001
    assert rows["ctc"].compute_us == pytest.approx(20.0)
    # a diverged run is said so, not shown as a number
    assert rows["nfl"].max_error is None
    assert _cells(choosing.table_node([rows["nfl"]], "c"))[0][3] == "diverged"
    with pytest.raises(ValueError, match="no controller 'lqr'"):
        choosing.value(list(rows.values()), "lqr/max")
    with pytest.raises(ValueError, match="field must be one of"):
        choosing.value(list(rows.values()), "ctc/median")
    # a role names its scenario, or reads the thesis's mass change
    assert choosing.role_target("ctc/max") == ("mass-change-0", "ctc/max")
    assert choosing.role_target("drive-full:ctc/max") == ("drive-full", "ctc/max")
    with pytest.raises(ValueError, match="scenario must be one of"):
        choosing.role_target("payload-ur5:ctc/max")
    # the command on the page is the CLI's spelling of the same comparison
    command = choosing.command(choosing.QUICK_ITERATIONS)
    assert "--scenarios mass-change-0 --plants pinocchio --quick --samples 10000" in command
    assert command.split("--controllers ")[1].split()[0] == ",".join(choosing.entries())


def test_untrusted_text_is_escaped_in_the_html():
    script = "<script>alert(1)</script>"
    row = Row(script, 1e-5, 2e-5, "rad&<b>", measurement=f"max_error({script})", why=script)
    page = _html(reproduction.table_node([row]), reproduction.notes_node([row]))
    assert "<script>" not in page and "<b>" not in page
    assert page.count("&lt;script&gt;alert(1)&lt;/script&gt;") == 3  # quantity, measurement, note
    assert "rad&amp;&lt;b&gt;" in page
    choice = choosing.Choice(script, "ctc", script, "none", 1.0, 0.5, 3.0, 90.0, True)
    page = _html(choosing.table_node([choice], script))
    assert "<script>" not in page and page.count("&lt;script&gt;") == 3


# -- the reproduction page ---------------------------------------------------------------------
def _study_figure_keys() -> list[str]:
    """The figure keys ``fbl_pin.studies.thesis`` saves, read from its source."""
    source = (ROOT / "src" / "fbl_pin" / "studies" / "thesis.py").read_text()
    return re.findall(r'\bsave\(\s*"([^"]+)"', source)


def _fake_reproduction(folder: Path, keys: list[str]) -> Reproduction:
    figures = {}
    for key in keys:
        path = folder / f"fig_{key}.png"
        path.write_bytes(b"\x89PNG fake")
        figures[key] = path
    rows = [
        Row("CTC nominal (Fig. 5.1)", 1e-5, 2.59e-5, "rad", 2.59e-5, 2.59e-5, "max_error(ctc)"),
        Row("NCTC (Fig. 5.1)", 4.5e-3, 3e-4, "rad", 3e-4, 0.029, "max_error(nctc)", "odd net"),
        Row("NFL (Fig. 5.15)", 0.008, 0.013, "rad", None, 1.47, "max_error(nfl)", "literal"),
        Row("NCTC again (Fig. 5.2)", 4.5e-3, 4e-4, "rad", 4e-4, 0.1, "max_error(nctc)", "odd net"),
    ]
    settings = {
        "quick": True,
        "seed": 0,
        "training_samples": 10_000,
        "default_recipe": {"nctc_lm_iterations": 250, "nfl_lm_iterations": 150},
        "thesis_recipe": {"max_epochs": 30},
        "networks_from_cache": {"nctc": True, "nctc-thesis": False},
    }
    return Reproduction(rows, {}, figures, {}, folder, settings)


def test_every_figure_of_the_study_is_on_the_page(tmp_path):
    keys = _study_figure_keys()
    assert "5.1-5.2" in keys and "5.15-5.19" in keys  # the parse finds the figures
    # every figure the study writes has its caption on the page
    assert set(keys) == set(reproduction.CAPTIONS)
    (tmp_path / "study").mkdir()
    fake = _fake_reproduction(tmp_path / "study", [*keys, "6.1"])
    document_folder = tmp_path / "docs"
    document_folder.mkdir()
    figures = reproduction.figure_nodes(fake, document_folder)
    assert len(figures) == len(keys) + 1  # one figure per figure of the study, in order
    for figure, (key, path) in zip(figures, fake.figures.items(), strict=True):
        (image,) = figure.findall(nodes.image)
        assert (document_folder / image["uri"]).resolve() == path.resolve()
        assert figure.next_node(nodes.caption).astext() == reproduction.caption_of(key)
    assert figures[-1].next_node(nodes.caption).astext() == "Thesis Fig. 6.1."
    # the page asks for every part, once
    page = (DOCS / "reproduction.md").read_text()
    parts = re.findall(r"```\{fbl-reproduction\}\n:part: (\w+)\n```", page)
    assert parts == list(reproduction.PARTS)


def test_reproduction_table_notes_and_settings(tmp_path):
    fake = _fake_reproduction(tmp_path, [])
    cells = _cells(reproduction.table_node(fake.rows))
    assert [cell[0] for cell in cells] == [row.quantity for row in fake.rows]
    assert cells[0][1:6] == ["1e-05", "2.59e-05", "2.59e-05", "2.59e-05", "rad"]
    assert cells[2][4] == "—"  # no MuJoCo value
    # notes are numbered by first citation; a note cited twice keeps its number
    assert [cell[7] for cell in cells] == ["", "[1]", "[2]", "[1]"]
    notes = reproduction.notes_node(fake.rows)
    assert [item.astext() for item in notes.children] == ["odd net", "literal"]
    how = nodes.container("", *reproduction.how_nodes(fake, 8.4)).astext()
    assert "fbl-pin reproduce --quick --seed 0 --out DIR" in how
    assert "250 Levenberg-Marquardt iterations for NCTC and 150 for NFL" in how
    assert "thesis recipe 30 epochs" in how
    assert "1 of 2 read from the network cache; trained in this build: nctc-thesis" in how
    assert "The study took 8.4 s." in how


def test_a_sphinx_build_renders_the_study_pages(tmp_path):
    """A real Sphinx build of the directives and the role, on studies made beforehand.

    The module-level caches of the extensions are filled first (a small comparison without
    networks, a fake reproduction), so the build runs no training; it is -W: any warning
    (an unresolved reference, an unreadable image) fails it.
    """
    from sphinx.cmd.build import build_main

    source, out = tmp_path / "src", tmp_path / "out"
    source.mkdir()
    (source / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(DOCS / '_ext')!r})\n"
        "extensions = ['myst_parser', 'fbl_choosing', 'fbl_reproduction', 'fbl_registries']\n"
        "nitpicky = True\n"
    )
    (source / "index.md").write_text(
        "# Test\n\nCTC reaches {fbl-compare}`ctc/max` rad.\n\n"
        "```{fbl-choosing-table}\n```\n\n```{fbl-choosing-figure}\n```\n\n"
        + "".join(f"```{{fbl-reproduction}}\n:part: {part}\n```\n\n" for part in reproduction.PARTS)
        + "```{fbl-layers}\n```\n\n```{fbl-laws}\n```\n\n```{fbl-plants}\n```\n"
    )
    comparison = fp.compare(
        ["mass-change-0"], ["pd", "ctc"], plants=["pinocchio"], samples=1000, progress=False
    )
    study = out / ".doctrees" / "fbl_pin_studies" / "reproduce"
    study.mkdir(parents=True)
    fake = _fake_reproduction(study, _study_figure_keys())
    choosing._COMPARISONS[choosing.QUICK_ITERATIONS] = comparison
    reproduction._REPRODUCTIONS[(study, True)] = fake
    try:
        code = build_main(
            ["-W", "-q", "-b", "html", "-d", str(out / ".doctrees"), str(source), str(out)]
        )
    finally:
        del choosing._COMPARISONS[choosing.QUICK_ITERATIONS]
        del reproduction._REPRODUCTIONS[(study, True)]
    assert code == 0
    page = (out / "index.html").read_text()
    ctc = comparison.row("mass-change-0", "pinocchio", "ctc")
    assert f"CTC reaches {ctc.worst_error:.3g} rad." in page
    assert page.count('<img alt="thesis Fig.') == len(fake.figures)
    assert len(list((out / "_images").glob("fig_*.png"))) == len(fake.figures)
    assert "max_error(nctc)" in page and "odd net" in page
    for name in LAWS:  # the registry table
        assert f'<span class="pre">{name}</span>' in page


# -- every page --------------------------------------------------------------------------------
def test_pages_reference_public_names_and_existing_pages():
    api = (DOCS / "api.rst").read_text()
    listed = set(re.findall(r"^   (\w+)$", api, flags=re.MULTILINE))
    for page in PAGES:
        text = page.read_text()
        for role, target in re.findall(r"\{py:(\w+)\}`([^`]+)`", text):
            name = target.removeprefix("fbl_pin.").split(".")[0]
            assert target.startswith("fbl_pin."), (page.name, target)
            assert name in fp.__all__ and name in listed, (page.name, role, target)
        for target in re.findall(r"\{doc\}`([^`<]+)`", text):
            resolved = (page.parent / target).resolve()
            assert (
                resolved.with_suffix(".md").exists()
                or target == "notebooks"
                or (resolved.with_suffix(".rst").exists())
            ), (page.name, target)
    toctree = re.search(r"```\{toctree\}\n(.*?)```", (DOCS / "index.md").read_text(), re.S)
    assert toctree is not None
    entries = [line for line in toctree.group(1).splitlines() if line and line[0] != ":"]
    assert entries == [
        "getting-started",
        "guide/index",
        "choosing",
        "reproduction",
        "notebooks",
        "architecture",
        "api",
    ]
    # the guide's toctree lists every guide page
    guide = (DOCS / "guide" / "index.md").read_text()
    assert {p.stem for p in (DOCS / "guide").glob("*.md")} - {"index"} == set(
        re.findall(r"^(\w+)$", guide, flags=re.MULTILINE)
    )


def test_getting_started_has_the_readme_commands():
    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- setup -->\n```\n", 1)[1].split("\n```", 1)[0]
    page = (DOCS / "getting-started.md").read_text()
    assert f"```console\n{block}\n```" in page  # the two set-up commands, exactly
    assert ".venv/bin/fbl-pin reproduce --out out/reproduce" in page


def test_architecture_tables_are_the_code(tmp_path):
    import test_layers

    assert registries.read_layers() == test_layers.LAYERS
    layers = registries.by_layer(test_layers.LAYERS)
    assert [layer for layer, _ in layers] == sorted(set(test_layers.LAYERS.values()))
    assert sorted(n for _, names in layers for n in names) == sorted(test_layers.LAYERS)
    other = tmp_path / "test_other.py"
    other.write_text("OTHER = {'robot': 3}\n")
    with pytest.raises(ValueError, match="assigns no LAYERS"):
        registries.read_layers(other)
    assert registries.plain("A :class:`~fbl_pin.sim.plants.mujoco.MuJoCoPlant` (``x``)") == (
        "A MuJoCoPlant (x)"
    )


def test_studies_can_be_skipped_without_running_anything(tmp_path):
    from sphinx.cmd.build import build_main

    source, out = tmp_path / "src", tmp_path / "out"
    source.mkdir()
    (source / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(DOCS / '_ext')!r})\n"
        "extensions = ['myst_parser', 'fbl_choosing', 'fbl_reproduction']\n"
        "fbl_pin_studies = 'skip'\n"
    )
    (source / "index.md").write_text(
        "# Test\n\nCTC: {fbl-compare}`ctc/max`.\n\n```{fbl-choosing-table}\n```\n\n"
        "```{fbl-reproduction}\n:part: table\n```\n"
    )
    assert build_main(["-W", "-q", "-b", "html", str(source), str(out)]) == 0
    page = (out / "index.html").read_text()
    assert page.count("This build skipped the studies") == 2
    assert not (out / ".doctrees" / "fbl_pin_studies").exists()
