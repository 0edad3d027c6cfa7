"""Notebooks are kept in git as sources: no outputs, no execution counts."""

import json
from pathlib import Path

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 2


def test_notebooks_have_no_outputs():
    for path in NOTEBOOKS:
        cells = json.loads(path.read_text())["cells"]
        code = [cell for cell in cells if cell["cell_type"] == "code"]
        assert code, path.name
        for cell in code:
            assert cell["outputs"] == [], f"{path.name}: strip outputs before committing"
            assert cell["execution_count"] is None, path.name


def test_every_cell_has_a_unique_id():
    """nbformat 4.5 requires a cell id (a missing one is a warning now, an error later)."""
    for path in NOTEBOOKS:
        ids = [cell.get("id") for cell in json.loads(path.read_text())["cells"]]
        assert None not in ids, f"{path.name}: a cell has no id (run nbformat's normalize)"
        assert len(set(ids)) == len(ids), f"{path.name}: duplicate cell ids"
