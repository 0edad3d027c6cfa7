"""Sphinx extension: the "Choosing a controller" table, built from the comparison study.

The page ``choosing.md`` holds no number typed by hand. At build time this extension runs
the comparison study (:func:`fbl_pin.compare`) once, on a reduced, stated subset, and the
page's directive and role read its rows:

- ``{fbl-choosing-table} [scenario]``: one row per controller: the model and the data it
  needs, its error in the scenario, its compute time per sample and whether it generates C
  (the registry's ``casadi_form``);
- ``{fbl-choosing-figure} [scenario]``: the comparison's figure of that run (worst-joint
  error);
- ``{fbl-choosing-command} [scenario]``: the command that produced the numbers;
- the role ``fbl-compare``, written ``{fbl-compare}`ctc/max``` or
  ``{fbl-compare}`drive-full:ctc/max``` in MyST: one number of a table in the prose
  (``max``: max error over the run [rad], ``final``: over the last 0.5 s [rad],
  ``compute``: compute time per sample [µs], ``torque``: peak torque [N m]).

The scenario is one of :data:`CASES` (``mass-change-0`` when none is named).

What runs (and why this subset)
-------------------------------
Two scenarios, each with every joint-space law of the registry and each network law's
``-retrained`` twin (16 runs of 2 s):

- ``mass-change-0`` (the thesis's two-link arm and quintic, masses 2/3 → 2.5/1 kg from
  t = 0, controllers keeping the nominal model) on the Pinocchio plant: the thesis's
  question, the error under a mass change;
- ``drive-full`` (the same arm and move on MuJoCo with the geared drives a URDF does not
  state: friction, rotor inertia, encoder quantisation, a one-sample delay): the arm as
  it is built, where the ``-retrained`` networks learn from its measured data.

The other scenarios (the change at 1 s, the UR5 payload, back-and-forth, drive-friction)
are in ``benchmarks/README.md`` and ``fbl-pin compare``.
The networks are trained with 10,000 measured samples and 200 Levenberg-Marquardt
iterations (``fbl-pin compare --quick``), not the recipes' 500 / 300, to bound the cost on
a cold network cache: six networks (NCTC and NFL, on the nominal arm, the changed arm and
the arm with drives; the nominal two serve both tables) train in about 100 CPU-s
(measured 2026-12-15: the mass change's four 51 CPU-s; the drives' two with the drive
table's 16 runs 45 s wall; the recipes' defaults: 88 CPU-s for the first four). They are
kept in the network cache (``~/.cache/fbl_pin/networks``), and
``tests/test_docs_pages.py`` runs these very comparisons (and checks the tables against
them), so in CI, where the docs are built after the tests, the build reads them back: the
comparisons then take a few seconds each (measured: 3.7 s for the mass change).
``-D fbl_pin_compare_iterations=0`` uses the recipes' defaults.

Nothing is computed when ``fbl_pin_studies`` is ``"skip"`` (``-D fbl_pin_studies=skip``):
the directives then say so on the page.

Everything from the study reaches the page as docutils text nodes (escaped by the writer),
never as raw HTML.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from _text_tables import text_table
from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective, SphinxRole

import fbl_pin as fp
from fbl_pin.controllers import LAWS
from fbl_pin.studies.compare import FINAL_WINDOW, RETRAINED, SCENARIOS

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Case:
    """One table of the page: a scenario of the comparison on one plant.

    Attributes
    ----------
    plant : str
        The plant it runs on.
    trained_on : str
        What the ``-retrained`` networks are trained on (the "data needed" column).
    """

    plant: str
    trained_on: str


#: The page's tables, by scenario: the thesis's mass change on Pinocchio, and the geared
#: drives a URDF does not state (friction, rotor inertia, encoder, delay) on MuJoCo.
CASES: dict[str, Case] = {
    "mass-change-0": Case("pinocchio", "changed arm"),
    "drive-full": Case("mujoco", "arm with its drives"),
}
#: The scenario of a directive or role that names none.
SCENARIO = "mass-change-0"
#: Training samples per network (the study's default, the thesis's 10,000).
SAMPLES = 10_000
#: Levenberg-Marquardt iterations per network (``fbl-pin compare --quick``).
QUICK_ITERATIONS = 200

#: What each law needs of the arm's model (the registry says which laws use a network).
MODEL_NEEDED: dict[str, str] = {
    "pd": "none",
    "pd-gravity": "gravity G(q)",
    "ctc": "full: M, h",
    "fl": "full: Lie derivatives of f, g",
    "fl-thesis": "full: Lie derivatives of f, g",
    "nctc": "none (network)",
    "nctc-online": "none (network)",
    "nfl": "none (networks α, β)",
    "nfl-ff": "none (networks α, β)",
    "adaptive": "kinematics, parameter bounds",
    "robust": "nominal + error bound",
    "nn-adaptive": "inertia scale only",
}


@dataclass(frozen=True)
class Choice:
    """One row of the choosing table.

    Attributes
    ----------
    controller : str
        The comparison's entry (a registry law, or a network law with ``-retrained``).
    law : str
        The registry name.
    model : str
        What the law needs of the model.
    data : str
        What measured data it needs before the run.
    max_error : float or None
        Max error over the run, worst joint [rad]; ``None`` if it diverged.
    final_error : float or None
        Max error over the last 0.5 s, worst joint [rad].
    compute_us : float or None
        Mean compute time of one sample [µs].
    peak_torque : float or None
        Largest commanded |τ| [N m].
    generates_c : bool
        The law has a fixed CasADi form: ``fbl-pin codegen`` exports it as C99.
    """

    controller: str
    law: str
    model: str
    data: str
    max_error: float | None
    final_error: float | None
    compute_us: float | None
    peak_torque: float | None
    generates_c: bool


def entries() -> list[str]:
    """Every joint-space law the comparison trains for, then the network laws retrained."""
    names = [
        name
        for name, law in LAWS.items()
        if not law.task_space and law.network in (None, "nctc", "nfl")
    ]
    return names + [name + RETRAINED for name in names if LAWS[name].network is not None]


def _data_needed(law_name: str, retrained: bool, samples: int, trained_on: str) -> str:
    law = LAWS[law_name]
    where = trained_on if retrained else "nominal arm"
    offline = f"{samples:,} samples, {where}" if law.network else "none"
    if law.needs_sample_time:
        return f"{offline}; online" if law.network else "none (online)"
    return offline


def choices(comparison: fp.Comparison, scenario: str = SCENARIO) -> list[Choice]:
    """The table's rows: one per controller of ``comparison`` in ``scenario`` (a case)."""
    samples = int(comparison.settings.get("training_samples") or SAMPLES)
    case = CASES[scenario]
    rows = []
    for row in comparison.rows:
        if (row.scenario, row.plant) != (scenario, case.plant):
            continue
        retrained = row.controller.endswith(RETRAINED) and row.controller not in LAWS
        law = row.controller[: -len(RETRAINED)] if retrained else row.controller
        rows.append(
            Choice(
                controller=row.controller,
                law=law,
                model=MODEL_NEEDED.get(law, "see the law's page"),
                data=_data_needed(law, retrained, samples, case.trained_on),
                max_error=None if row.diverged else row.worst_error,
                final_error=None if row.diverged else row.worst_final_error,
                compute_us=None if row.compute_time is None else row.compute_time * 1e6,
                peak_torque=None if row.peak_torque is None else max(row.peak_torque),
                generates_c=LAWS[law].casadi_form,
            )
        )
    return rows


def number(value: float | None) -> str:
    """A table cell: three significant digits; "diverged" for no value."""
    return "diverged" if value is None else format(value, ".3g")


#: Columns: heading, width, cell of a Choice.
COLUMNS: list[tuple[str, int, Any]] = [
    ("controller", 12, lambda c: nodes.literal(text=c.controller)),
    ("model needed", 14, lambda c: nodes.Text(c.model)),
    ("data needed", 14, lambda c: nodes.Text(c.data)),
    ("max error [rad]", 8, lambda c: nodes.Text(number(c.max_error))),
    (f"last {FINAL_WINDOW:g} s [rad]", 8, lambda c: nodes.Text(number(c.final_error))),
    ("µs per sample", 7, lambda c: nodes.Text(number(c.compute_us))),
    ("C", 4, lambda c: nodes.Text("yes" if c.generates_c else "no")),
]


def table_node(rows: list[Choice], caption: str) -> nodes.table:
    """A docutils table of ``rows`` (text nodes only: the writer escapes them)."""
    return text_table(
        [heading for heading, _, _ in COLUMNS],
        [[cell(choice) for _, _, cell in COLUMNS] for choice in rows],
        [width for _, width, _ in COLUMNS],
        classes=["fbl-choosing"],
        caption=caption,
    )


def iterations_of(config: Any) -> int | None:
    """LM iterations of the build's networks: ``None`` (the recipes' defaults) if 0."""
    value = int(config.fbl_pin_compare_iterations)
    return None if value == 0 else value


def command(iterations: int | None, scenario: str = SCENARIO) -> str:
    """The command line that makes the same numbers."""
    quick = " --quick" if iterations == QUICK_ITERATIONS else ""
    return (
        f"fbl-pin compare --scenarios {scenario} --plants {CASES[scenario].plant}{quick} "
        f"--samples {SAMPLES} --controllers {','.join(entries())} --out out/choosing"
    )


def python_call(iterations: int | None, scenario: str = SCENARIO) -> str:
    """The Python call the extension makes."""
    return (
        f'fp.compare(["{scenario}"], {entries()!r}, plants=["{CASES[scenario].plant}"], '
        f"samples={SAMPLES}, iterations={iterations})"
    )


#: One comparison per build process, by iterations and scenario.
_COMPARISONS: dict[tuple[int | None, str], fp.Comparison] = {}
#: Wall time of each comparison [s].
_SECONDS: dict[tuple[int | None, str], float] = {}


def comparison_for(iterations: int | None, scenario: str = SCENARIO) -> fp.Comparison:
    """The build's comparison of ``scenario`` (run once per process and setting)."""
    key = (iterations, scenario)
    if key not in _COMPARISONS:
        logger.info(
            "fbl_pin docs: running %s (networks missing from the network cache are trained "
            "first: 40-80 s cold per scenario)",
            python_call(iterations, scenario),
        )
        start = time.perf_counter()
        _COMPARISONS[key] = fp.compare(
            [scenario],
            entries(),
            plants=[CASES[scenario].plant],
            samples=SAMPLES,
            iterations=iterations,
            progress=True,
        )
        _SECONDS[key] = time.perf_counter() - start
        logger.info("fbl_pin docs: the comparison took %.1f s", _SECONDS[key])
    return _COMPARISONS[key]


def case_of(directive: SphinxDirective) -> str:
    """The scenario a directive names (its optional argument), checked against CASES.

    Raises
    ------
    docutils.parsers.rst.DirectiveError
        For a scenario the page has no case for (reported at the directive's line).
    """
    scenario = directive.arguments[0] if directive.arguments else SCENARIO
    if scenario not in CASES:
        raise directive.error(
            f"unknown scenario {scenario!r} for this page; choose one of {list(CASES)} "
            "(docs/_ext/fbl_choosing.py CASES)"
        )
    return scenario


def _skipped() -> list[nodes.Node]:
    note = nodes.note()
    text = nodes.paragraph()
    text += nodes.Text(
        "This build skipped the studies (fbl_pin_studies = 'skip'): no comparison was run, "
        "so the numbers are missing. Build without "
    )
    text += nodes.literal(text="-D fbl_pin_studies=skip")
    text += nodes.Text(".")
    note += text
    return [note]


def _studies_skipped(config: Any) -> bool:
    return str(config.fbl_pin_studies) == "skip"


class ChoosingTable(SphinxDirective):
    """``{fbl-choosing-table} [scenario]``: the table of the comparison's controllers."""

    has_content = False
    optional_arguments = 1

    def run(self) -> list[nodes.Node]:
        """The table, captioned with the scenario and the training settings."""
        if _studies_skipped(self.config):
            return _skipped()
        scenario = case_of(self)
        iterations = iterations_of(self.config)
        comparison = comparison_for(iterations, scenario)
        caption = (
            f"{SCENARIOS[scenario].name} on the {CASES[scenario].plant} plant; networks: "
            f"{SAMPLES:,} samples, {iterations or 'the recipes default'} LM iterations, seed "
            f"{comparison.settings.get('seed')}"
        )
        return [table_node(choices(comparison, scenario), caption)]


class ChoosingFigure(SphinxDirective):
    """``{fbl-choosing-figure} [scenario]``: the comparison's error figure of the scenario."""

    has_content = False
    optional_arguments = 1

    def run(self) -> list[nodes.Node]:
        """An image node of the figure, written next to the doctrees."""
        if _studies_skipped(self.config):
            return _skipped()
        scenario = case_of(self)
        comparison = comparison_for(iterations_of(self.config), scenario)
        folder = Path(self.env.doctreedir) / "fbl_pin_studies" / "choosing"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{scenario}.png"
        comparison.figure(scenario).savefig(path, dpi=100)
        figure = nodes.figure()
        figure += nodes.image(uri=image_uri(path, self.env), alt=f"errors of {scenario}")
        figure += nodes.caption(
            text=f"Worst-joint tracking error of every controller in {scenario} (log scale)."
        )
        return [figure]


class ChoosingCommand(SphinxDirective):
    """``{fbl-choosing-command} [scenario]``: the command and Python call behind the numbers."""

    has_content = False
    optional_arguments = 1

    def run(self) -> list[nodes.Node]:
        """Two literal blocks and the build's run time."""
        scenario = case_of(self)
        iterations = iterations_of(self.config)
        shell = nodes.literal_block(text=command(iterations, scenario), language="console")
        python = nodes.literal_block(text=python_call(iterations, scenario), language="python")
        out: list[nodes.Node] = [shell, python]
        seconds = _SECONDS.get((iterations, scenario))
        if seconds is not None:
            out.append(
                nodes.paragraph(
                    text=f"This build ran it in {seconds:.1f} s (wall, including any training "
                    "of networks missing from the cache)."
                )
            )
        return out


#: The fields the ``{fbl-compare}`` role reads.
FIELDS = {
    "max": "max_error",
    "final": "final_error",
    "compute": "compute_us",
    "torque": "peak_torque",
}


def role_target(text: str) -> tuple[str, str]:
    """``"drive-full:ctc/max"`` → ``("drive-full", "ctc/max")``; no scenario: the default.

    Raises
    ------
    ValueError
        For a scenario the page has no case for.
    """
    scenario, _, rest = text.rpartition(":")
    scenario = scenario or SCENARIO
    if scenario not in CASES:
        raise ValueError(f"{text!r}: the scenario must be one of {list(CASES)}")
    return scenario, rest


def value(rows: list[Choice], text: str) -> str:
    """``"ctc/max"`` → the formatted number of that row and field.

    Raises
    ------
    ValueError
        For an unknown controller or field.
    """
    controller, _, field = text.partition("/")
    if field not in FIELDS:
        raise ValueError(f"{text!r}: the field must be one of {list(FIELDS)}")
    for choice in rows:
        if choice.controller == controller:
            return number(getattr(choice, FIELDS[field]))
    raise ValueError(f"{text!r}: no controller {controller!r} in the comparison")


class CompareValue(SphinxRole):
    """``{fbl-compare}`[scenario:]ctc/max```: one number of a table, in the prose."""

    def run(self) -> tuple[list[nodes.Node], list[nodes.system_message]]:
        """A text node with the number (``…`` when the studies are skipped)."""
        if _studies_skipped(self.config):
            return [nodes.Text("…")], []
        try:
            scenario, target = role_target(self.text)
            rows = choices(comparison_for(iterations_of(self.config), scenario), scenario)
            return [nodes.Text(value(rows, target))], []
        except ValueError as error:
            message = self.inliner.reporter.error(str(error), line=self.lineno)
            return [nodes.problematic(self.rawtext, self.rawtext)], [message]


def image_uri(path: Path, env: Any) -> str:
    """``path`` relative to the current document's folder (how Sphinx finds images)."""
    import os

    document_folder = Path(env.doc2path(env.docname)).parent
    return Path(os.path.relpath(path, document_folder)).as_posix()


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directives, the role and the settings."""
    if "fbl_pin_studies" not in app.config:
        app.add_config_value("fbl_pin_studies", "run", "env", [str])
    app.add_config_value("fbl_pin_compare_iterations", QUICK_ITERATIONS, "env", [int])
    app.add_directive("fbl-choosing-table", ChoosingTable)
    app.add_directive("fbl-choosing-figure", ChoosingFigure)
    app.add_directive("fbl-choosing-command", ChoosingCommand)
    app.add_role("fbl-compare", CompareValue())
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
