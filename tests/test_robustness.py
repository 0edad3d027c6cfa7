"""Monte Carlo of mass errors: seeded, consistent with the Python loop, a ranking."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fbl_pin import PD, ComputedTorque, InvalidArgument, simulate
from fbl_pin.cli import main
from fbl_pin.controllers import FeedbackLinearization
from fbl_pin.studies import mass_error_sweep

pytestmark = pytest.mark.codegen


@pytest.fixture(scope="module")
def sweep(two_link):
    controllers = {
        "pd": PD(two_link),
        "ctc": ComputedTorque(two_link),
        "fl-thesis": FeedbackLinearization(two_link, feedforward=False),
    }
    return mass_error_sweep(two_link, controllers, runs=60, grid_points=5, seed=3, progress=False)


def test_same_seed_same_numbers(two_link, sweep):
    again = mass_error_sweep(
        two_link, {"ctc": ComputedTorque(two_link)}, runs=60, grid_points=5, seed=3, progress=False
    )
    np.testing.assert_array_equal(again.max_errors["ctc"], sweep.max_errors["ctc"])
    other = mass_error_sweep(
        two_link, {"ctc": ComputedTorque(two_link)}, runs=60, grid_points=0, seed=4, progress=False
    )
    assert not np.array_equal(other.mass_errors, sweep.mass_errors)
    assert np.all(np.abs(sweep.mass_errors) <= 0.5)


def test_runs_agree_with_the_python_loop(two_link, thesis_quintic, sweep):
    # Run 0's plant simulated by fbl_pin.simulate: the compiled loop is the same RK4/ZOH
    # arithmetic, so the max errors agree to round-off.
    plant = two_link.with_mass_scale(1.0 + sweep.mass_errors[0])
    python = simulate(plant, ComputedTorque(two_link), thesis_quintic)
    np.testing.assert_allclose(sweep.max_errors["ctc"][0], python.metrics.max_abs_error, rtol=1e-9)
    # The grid's centre is the exact model: CTC's sampling error only (1.1e-4 rad).
    centre = sweep.heatmaps["ctc"][2, 2]
    exact = simulate(two_link, ComputedTorque(two_link), thesis_quintic)
    assert centre == pytest.approx(max(exact.metrics.max_abs_error), rel=1e-9)


def test_ranking_follows_the_model_knowledge(sweep):
    ranking = [row["controller"] for row in sweep.table()]
    # Inverse dynamics with a wrong model still beats PD alone by an order of magnitude.
    assert ranking.index("ctc") < ranking.index("pd")
    rows = {row["controller"]: row for row in sweep.table()}
    assert rows["ctc"]["p95"] < 0.2 < rows["pd"]["p95"]
    assert all(row["diverged"] == 0 for row in rows.values())
    assert sweep.markdown().count("\n") == 2 + 2  # header, rule, 3 rows


def test_cli_writes_table_and_heatmap(tmp_path, capsys):
    out = tmp_path / "robustness"
    assert (
        main(
            [
                "robustness",
                "--controllers",
                "pd,ctc",
                "--runs",
                "20",
                "--grid",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    document = json.loads((out / "robustness.json").read_text())
    assert [row["rank"] for row in document["ranking"]] == [1, 2]
    assert (out / "robustness.png").stat().st_size > 10_000
    assert "| 1 | ctc |" in capsys.readouterr().out


def test_bad_sweeps(two_link):
    ctc = {"ctc": ComputedTorque(two_link)}
    with pytest.raises(InvalidArgument, match="runs must be a positive integer"):
        mass_error_sweep(two_link, ctc, runs=0)
    with pytest.raises(InvalidArgument, match="below 1"):
        mass_error_sweep(two_link, ctc, max_relative_error=1.2)
    with pytest.raises(InvalidArgument, match="at least one controller"):
        mass_error_sweep(two_link, {})
