"""Sphinx extension: the thesis reproduction page, its table and figures made at build time.

``reproduction.md`` holds no number typed by hand. The directive
``{fbl-reproduction}`` with ``:part:`` one of

- ``how``: the command behind the numbers, the settings, which networks came from the
  cache and how long the run took;
- ``table``: every number the thesis reports beside ours (thesis | ours, thesis recipe |
  ours, library default | MuJoCo plant | unit | measurement | why);
- ``notes``: the numbered "why ours differs" notes the table's rows point to;
- ``figures``: every figure the study wrote (thesis Fig. 5.1-5.19), each with its caption;

reads one run of :func:`fbl_pin.studies.reproduce` (the body of ``fbl-pin reproduce``),
made once per build into ``<doctrees>/fbl_pin_studies/reproduce/``.

Design: which networks, and the first run
-----------------------------------------
The study trains its networks (NCTC and NFL, thesis recipe and library recipe) or reads
them from the network cache (``~/.cache/fbl_pin/networks``, or ``$XDG_CACHE_HOME``). The
full study's thesis recipe (pattern back-propagation) trains for 10-20 min on a cold
cache; its ``quick`` form (``fbl-pin reproduce --quick``: fewer training iterations, the
same data and runs) is what the test suite runs (``tests/test_studies.py``), so in CI,
where the docs are built after the tests, its networks are in the cache and the study
takes about 15 s. The site therefore shows the quick study by default and says so on the
page (``how``); ``-D fbl_pin_reproduce_quick=0`` shows the full study, whose numbers are
the README's.

A user who builds the docs alone, on a cold cache, would otherwise wait minutes without
knowing why. Three things prevent the surprise: the build logs, before it starts, that the
study is running and that a cold cache trains networks (several minutes); the study's own
progress bar runs on the terminal; and ``-D fbl_pin_studies=skip`` builds every page
without running any study (the study parts then say that they were skipped). The page's
``how`` part lists the networks the build had to train.

Everything from the study (quantities, notes, captions) reaches the page as docutils text
nodes (escaped by the writer), never as raw HTML.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, ClassVar

from _text_tables import text_table
from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

from fbl_pin.studies import reproduce
from fbl_pin.studies.reproduction import Reproduction, Row, format_value

logger = logging.getLogger(__name__)

#: The parts of the page the directive renders.
PARTS = ("how", "table", "notes", "figures")

#: Caption of each figure, by the study's figure key (the thesis's figure numbers).
CAPTIONS: dict[str, str] = {
    "5.1-5.2": "Thesis Fig. 5.1-5.2. Position errors of CTC and NCTC on the nominal plant.",
    "5.3": "Thesis Fig. 5.3. Positions of CTC and NCTC against the reference.",
    "5.4-5.6": "Thesis Fig. 5.4-5.6. CTC keeping the nominal model after the mass change "
    "m = (2.5, 1) kg.",
    "5.7-5.9": "Thesis Fig. 5.7-5.9. NCTC retrained on the changed plant's data (both recipes).",
    "5.10-5.12": "Thesis Fig. 5.10-5.12. The thesis's feedback-linearized law (outer loop "
    "K_D ė + K_p e).",
    "5.13-5.14": "Thesis Fig. 5.13-5.14. The measured positions NFL is trained on.",
    "4.5-literal": "Thesis §4.5, read literally: the black-box NFL (q, q̇, v) → τ beside "
    "the structured NFL α̂ + β̂ v (no thesis figure).",
    "5.15-5.19": "Thesis Fig. 5.15-5.19. Neuro feedback linearization: errors, positions "
    "and velocities.",
}


def caption_of(key: str) -> str:
    """The figure's caption; a figure the page does not know yet is named by its key."""
    return CAPTIONS.get(key, f"Thesis Fig. {key}.")


#: Table columns: heading and the Row attribute (``None``: the measurement or why mark).
COLUMNS: list[tuple[str, str]] = [
    ("quantity", "quantity"),
    ("thesis", "thesis"),
    ("ours, thesis recipe", "thesis_recipe"),
    ("ours, library default", "ours"),
    ("MuJoCo plant", "mujoco"),
    ("unit", "unit"),
    ("measurement", "measurement"),
    ("why", "why"),
]


def notes_of(rows: list[Row]) -> list[str]:
    """The distinct "why" notes, in the order the rows first cite them."""
    notes: list[str] = []
    for row in rows:
        if row.why and row.why not in notes:
            notes.append(row.why)
    return notes


def _cell(row: Row, attribute: str, notes: list[str]) -> nodes.Node:
    if attribute == "measurement":
        return nodes.literal(text=row.measurement)
    if attribute == "why":
        return nodes.Text(f"[{notes.index(row.why) + 1}]" if row.why else "")
    value = getattr(row, attribute)
    return nodes.Text(value if isinstance(value, str) else format_value(value))


def table_node(rows: list[Row]) -> nodes.table:
    """The reproduction table (text nodes only: the writer escapes them)."""
    notes = notes_of(rows)
    return text_table(
        [heading for heading, _ in COLUMNS],
        [[_cell(row, attribute, notes) for _, attribute in COLUMNS] for row in rows],
        [30 if heading == "quantity" else 8 for heading, _ in COLUMNS],
        classes=["fbl-reproduction"],
    )


def notes_node(rows: list[Row]) -> nodes.enumerated_list:
    """The "why" notes as a numbered list (number k is the table's [k])."""
    listing = nodes.enumerated_list(enumtype="arabic", prefix="[", suffix="]")
    for note in notes_of(rows):
        item = nodes.list_item()
        item += nodes.paragraph(text=note)
        listing += item
    return listing


def figure_nodes(reproduction: Reproduction, document_folder: Path) -> list[nodes.Node]:
    """One figure node per figure of the study, in the study's order."""
    out: list[nodes.Node] = []
    for key, path in reproduction.figures.items():
        figure = nodes.figure(ids=[nodes.make_id(f"thesis-fig-{key}")])
        uri = Path(os.path.relpath(Path(path).resolve(), document_folder.resolve())).as_posix()
        figure += nodes.image(uri=uri, alt=f"thesis Fig. {key}")
        figure += nodes.caption(text=caption_of(key))
        out.append(figure)
    return out


def how_nodes(reproduction: Reproduction, seconds: float | None) -> list[nodes.Node]:
    """How the numbers were made: the command, the settings, the cache, the run time."""
    settings = reproduction.settings
    quick = bool(settings.get("quick"))
    command = f"fbl-pin reproduce{' --quick' if quick else ''} --seed {settings.get('seed')}"
    out: list[nodes.Node] = [
        nodes.paragraph(text="This build made the numbers and figures below with:"),
        nodes.literal_block(text=f"{command} --out DIR", language="console"),
    ]
    recipe = settings.get("default_recipe", {})
    thesis = settings.get("thesis_recipe", {})
    training = nodes.paragraph()
    training += nodes.Text(
        f"{'Quick' if quick else 'Full'} training: library default "
        f"{recipe.get('nctc_lm_iterations')} Levenberg-Marquardt iterations for NCTC and "
        f"{recipe.get('nfl_lm_iterations')} for NFL; thesis recipe "
        f"{thesis.get('max_epochs')} epochs of pattern back-propagation; "
        f"{settings.get('training_samples'):,} measured samples per network; seed "
        f"{settings.get('seed')}."
    )
    if quick:
        training += nodes.Text(" The README's table is the full study (")
        training += nodes.literal(text="fbl-pin reproduce")
        training += nodes.Text(" without ")
        training += nodes.literal(text="--quick")
        training += nodes.Text("): its network rows differ from these.")
    out.append(training)
    cached = settings.get("networks_from_cache", {})
    trained = [name for name, hit in cached.items() if not hit]
    summary = (
        f"Networks: {len(cached) - len(trained)} of {len(cached)} read from the network cache"
        + (f"; trained in this build: {', '.join(trained)}" if trained else "")
        + (f". The study took {seconds:.1f} s." if seconds is not None else ".")
    )
    out.append(nodes.paragraph(text=summary))
    diverged = settings.get("diverged_runs") or []
    if diverged:
        out.append(nodes.paragraph(text=f"Runs that diverged: {', '.join(diverged)}."))
    return out


def quick_of(config: Any) -> bool:
    """The build shows the quick study unless ``fbl_pin_reproduce_quick`` is 0."""
    return str(config.fbl_pin_reproduce_quick).lower() not in ("0", "false", "no")


#: One reproduction per build process, by (folder, quick).
_REPRODUCTIONS: dict[tuple[Path, bool], Reproduction] = {}
#: Wall time of each [s].
_SECONDS: dict[tuple[Path, bool], float] = {}


def reproduction_for(folder: Path, quick: bool) -> tuple[Reproduction, float | None]:
    """The build's reproduction (run once per process), and its wall time [s]."""
    key = (folder, quick)
    if key not in _REPRODUCTIONS:
        logger.info(
            "fbl_pin docs: running the thesis reproduction (fbl-pin reproduce%s) into %s. "
            "Networks missing from the network cache are trained first: on a cold cache "
            "that takes several minutes (10-20 min for the full study). "
            "-D fbl_pin_studies=skip builds the pages without it.",
            " --quick" if quick else "",
            folder,
        )
        start = time.perf_counter()
        _REPRODUCTIONS[key] = reproduce(folder, quick=quick, seed=0, animation=False)
        _SECONDS[key] = time.perf_counter() - start
        logger.info("fbl_pin docs: the reproduction took %.1f s", _SECONDS[key])
    return _REPRODUCTIONS[key], _SECONDS.get(key)


class ReproductionPart(SphinxDirective):
    """``{fbl-reproduction}`` with ``:part: how|table|notes|figures``."""

    has_content = False
    option_spec: ClassVar[dict[str, Any]] = {"part": lambda text: directives.choice(text, PARTS)}

    def run(self) -> list[nodes.Node]:
        """The part's nodes, or a note that the studies were skipped."""
        part = self.options.get("part", "table")
        if str(self.config.fbl_pin_studies) == "skip":
            note = nodes.note()
            text = nodes.paragraph()
            text += nodes.Text(
                f"This build skipped the studies (fbl_pin_studies = 'skip'): the "
                f"reproduction's {part} is missing. Build without "
            )
            text += nodes.literal(text="-D fbl_pin_studies=skip")
            text += nodes.Text(", or run ")
            text += nodes.literal(text="fbl-pin reproduce --out DIR")
            text += nodes.Text(" and open DIR/report.html.")
            note += text
            return [note]
        folder = Path(self.env.doctreedir) / "fbl_pin_studies" / "reproduce"
        reproduction, seconds = reproduction_for(folder, quick_of(self.config))
        if part == "how":
            return how_nodes(reproduction, seconds)
        if part == "table":
            return [table_node(reproduction.rows)]
        if part == "notes":
            return [notes_node(reproduction.rows)]
        document_folder = Path(self.env.doc2path(self.env.docname)).parent
        return figure_nodes(reproduction, document_folder)


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directive and the settings."""
    if "fbl_pin_studies" not in app.config:
        app.add_config_value("fbl_pin_studies", "run", "env", [str])
    app.add_config_value("fbl_pin_reproduce_quick", "1", "env", [str])
    app.add_directive("fbl-reproduction", ReproductionPart)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
