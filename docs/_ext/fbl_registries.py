"""Sphinx extension: the architecture page's tables, read from the code, not copied.

- ``{fbl-layers}``: the import layers of ``tests/test_layers.py`` (its ``LAYERS`` dict,
  read with :func:`ast.literal_eval`, so the page and the test cannot disagree): one row
  per layer, lowest first, with the modules in it;
- ``{fbl-laws}``: the law registry, :data:`fbl_pin.LAWS`: name, description, the network
  role it needs, whether it has a CasADi form (C code, compiled loop, sweeps) and whether
  it controls a frame;
- ``{fbl-plants}``: the plant registry, :data:`fbl_pin.PLANTS`.

Nothing here runs a study; the tables are built in milliseconds. Every cell is a docutils
text node (escaped by the writer).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

from _text_tables import text_table
from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

import fbl_pin as fp

#: The test that holds the layers.
LAYERS_TEST = Path(__file__).resolve().parents[2] / "tests" / "test_layers.py"


_ROLE = re.compile(r":[a-z]+:`~?([^`]*?)`")


def plain(text: str) -> str:
    """Docstring markup as plain text: roles to their last name, ````x```` to x."""
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1], text)
    return text.replace("``", "")


def read_layers(path: Path = LAYERS_TEST) -> dict[str, int]:
    """The ``LAYERS`` dict assigned in ``path`` (parsed, not imported).

    Raises
    ------
    ValueError
        If the file assigns no ``LAYERS`` literal.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    for node in tree.body:
        target: ast.expr
        value: ast.expr | None
        if isinstance(node, ast.AnnAssign):
            target, value = node.target, node.value
        elif isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        else:
            continue
        if isinstance(target, ast.Name) and target.id == "LAYERS" and value is not None:
            layers = ast.literal_eval(value)
            return {str(name): int(layer) for name, layer in layers.items()}
    raise ValueError(f"{path} assigns no LAYERS dict")


def by_layer(layers: dict[str, int]) -> list[tuple[int, list[str]]]:
    """``(layer, sorted module names)``, lowest layer first."""
    grouped: dict[int, list[str]] = {}
    for name, layer in layers.items():
        grouped.setdefault(layer, []).append(name)
    return [(layer, sorted(grouped[layer])) for layer in sorted(grouped)]


def _literals(names: list[str]) -> nodes.inline:
    inline = nodes.inline()
    for k, name in enumerate(names):
        if k:
            inline += nodes.Text(", ")
        inline += nodes.literal(text=name)
    return inline


class Layers(SphinxDirective):
    """``{fbl-layers}``: the layers of ``tests/test_layers.py``."""

    def run(self) -> list[nodes.Node]:
        """One row per layer."""
        self.env.note_dependency(str(LAYERS_TEST))
        rows: list[list[nodes.Node]] = [
            [nodes.Text(str(layer)), _literals(names)] for layer, names in by_layer(read_layers())
        ]
        return [text_table(["layer", "modules and packages of fbl_pin"], rows, [6, 60])]


class Laws(SphinxDirective):
    """``{fbl-laws}``: the law registry."""

    def run(self) -> list[nodes.Node]:
        """One row per registered law, in the registry's order."""
        rows: list[list[nodes.Node]] = [
            [
                nodes.literal(text=name),
                nodes.Text(law.description),
                nodes.Text(law.network or "—"),
                nodes.Text("yes" if law.casadi_form else "no"),
                nodes.Text("yes" if law.task_space else "no"),
            ]
            for name, law in fp.LAWS.items()
        ]
        headings = ["name", "description", "network role", "CasADi form (C)", "task space"]
        return [text_table(headings, rows, [10, 40, 8, 8, 6])]


class Plants(SphinxDirective):
    """``{fbl-plants}``: the plant registry."""

    def run(self) -> list[nodes.Node]:
        """One row per registered plant."""
        rows: list[list[nodes.Node]] = []
        for name, builder in fp.PLANTS.items():
            summary = (builder.__doc__ or "").strip().splitlines()
            rows.append(
                [nodes.literal(text=name), nodes.Text(plain(summary[0]) if summary else "")]
            )
        return [text_table(["name", "builder"], rows, [10, 60])]


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directives."""
    app.add_directive("fbl-layers", Layers)
    app.add_directive("fbl-laws", Laws)
    app.add_directive("fbl-plants", Plants)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
