"""`fbl-pin reproduce --quick`: every number the thesis reports, with ours beside it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fbl_pin.cli import main

pytestmark = pytest.mark.slow

#: (words in the quantity, thesis value, measurement): every number of thesis chapter 5.
THESIS_NUMBERS = [
    ("CTC nominal, max error link 1", 1e-5, "max_error(ctc, link 1)"),
    ("CTC nominal, max error link 2", 1e-5, "max_error(ctc, link 2)"),
    ("CTC nominal, error 'in the range of 1e-6' link 1", 1e-6, "rms_error(ctc, link 1)"),
    ("CTC nominal, error 'in the range of 1e-6' link 2", 1e-6, "rms_error(ctc, link 2)"),
    ("NCTC nominal, max error link 1", 4.5e-3, "max_error(nctc / nctc-thesis, link 1)"),
    ("NCTC nominal, max error link 2", 4.5e-3, "max_error(nctc / nctc-thesis, link 2)"),
    (
        "NCTC nominal, error 'in the range of 1e-3' link 1",
        1e-3,
        "rms_error(nctc / nctc-thesis, link 1)",
    ),
    (
        "NCTC nominal, error 'in the range of 1e-3' link 2",
        1e-3,
        "rms_error(nctc / nctc-thesis, link 2)",
    ),
    (
        "CTC mass change, peak error link 1 within the motion",
        0.027,
        "peak_within_motion(ctc-mass-change, link 1)",
    ),
    (
        "CTC mass change, time of link 1 peak",
        0.6,
        "peak_within_motion_time(ctc-mass-change, link 1)",
    ),
    (
        "CTC mass change, dip after the peak link 1",
        0.005,
        "dip_after_peak(ctc-mass-change, link 1)",
    ),
    ("CTC mass change, final error link 1", 0.01, "final_error(ctc-mass-change, link 1)"),
    (
        "CTC mass change, peak error link 2 within the motion",
        0.09,
        "peak_within_motion(ctc-mass-change, link 2)",
    ),
    (
        "CTC mass change, time of link 2 peak",
        0.6,
        "peak_within_motion_time(ctc-mass-change, link 2)",
    ),
    ("CTC mass change, final error link 2", 0.065, "final_error(ctc-mass-change, link 2)"),
    (
        "NCTC retrained, max error link 1",
        0.005,
        "max_error(nctc-retrained / nctc-thesis-retrained, link 1)",
    ),
    (
        "NCTC retrained, time of link 1 max",
        2.0,
        "peak_time(nctc-retrained / nctc-thesis-retrained, link 1)",
    ),
    (
        "NCTC retrained, final error link 2",
        0.045,
        "final_error(nctc-retrained / nctc-thesis-retrained, link 2)",
    ),
    ("FL thesis law, max error link 1", 0.015, "max_error(fl-thesis, link 1)"),
    ("FL thesis law, max error link 2", 0.015, "max_error(fl-thesis, link 2)"),
    ("FL thesis law, time link 1 meets", 1.25, "crossing_time(fl-thesis, link 1)"),
    ("FL thesis law, time link 2 meets", 1.20, "crossing_time(fl-thesis, link 2)"),
    ("NFL, peak error link 1", 0.008, "max_error(nfl / nfl-thesis, link 1)"),
    ("NFL, peak error link 2", 0.027, "max_error(nfl / nfl-thesis, link 2)"),
    ("NFL, link 1 error range, low end", -0.008, "error_low(nfl / nfl-thesis, link 1)"),
    ("NFL, link 1 error range, high end", -0.005, "error_high(nfl / nfl-thesis, link 1)"),
    (
        "NFL, literal reading (v = the PD output), peak error link 1",
        0.008,
        "max_error(nfl-literal / nfl-literal-thesis, link 1)",
    ),
    (
        "NFL, literal reading (v = the PD output), peak error link 2",
        0.027,
        "max_error(nfl-literal / nfl-literal-thesis, link 2)",
    ),
]

COLUMNS = {"quantity", "thesis", "ours", "unit", "mujoco", "thesis_recipe", "measurement", "why"}


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(folder)]) == 0
    return folder


def _rows(folder):
    return {row["quantity"]: row for row in json.loads((folder / "table.json").read_text())}


def _row(rows, words):
    matches = [row for quantity, row in rows.items() if quantity.startswith(words)]
    assert len(matches) == 1, words
    return matches[0]


def test_table_has_every_thesis_number(reproduction):
    rows = _rows(reproduction)
    assert all(set(row) == COLUMNS for row in rows.values())
    for words, thesis, measurement in THESIS_NUMBERS:
        row = _row(rows, words)
        assert row["thesis"] == thesis
        assert row["measurement"] == measurement  # the function of studies.reproduction
        assert row["ours"] is not None and np.isfinite(row["ours"])
        assert row["thesis_recipe"] is not None and np.isfinite(row["thesis_recipe"])
        # A "why" exactly where either recipe is more than 20 % off the thesis.
        off = any(abs(row[c] - thesis) > 0.2 * abs(thesis) for c in ("ours", "thesis_recipe"))
        assert bool(row["why"]) == off, words


def test_our_numbers_are_the_physics(reproduction):
    rows = _rows(reproduction)

    def ours(words):
        return _row(rows, words)["ours"]

    # CTC with ZOH: O(dt) error, 1e-5..1e-4 rad at K_p = 100 (test_simulate measures it).
    assert ours("CTC nominal, max error link 2") < 2e-4
    # The thesis FL law lacks q̈_d: e ≈ q̈_d / K_p, peak 0.0144 rad for this quintic.
    assert ours("FL thesis law, max error link 1") == pytest.approx(0.0144, rel=0.1)
    # ... and e changes sign a little after q̈_d does (t = 1 s): the loop's lag.
    assert 1.0 < ours("FL thesis law, time link 1 meets") < 1.3
    # Model error without adaptation: orders of magnitude above CTC, as in the thesis.
    assert 0.02 < ours("CTC mass change, peak error link 1 within the motion") < 0.04
    assert 0.07 < ours("CTC mass change, peak error link 2 within the motion") < 0.13
    # The at-rest error M̂⁻¹ΔG / K_p = (−0.0300, 0.0589) rad at q = (1, 1): at 2.0 s both
    # links are within 15 % of it (the loop, ω_n = 10 rad/s, is still settling).
    assert ours("CTC mass change, final error link 1") == pytest.approx(0.0300, rel=0.15)
    assert ours("CTC mass change, final error link 2") == pytest.approx(0.0589, rel=0.15)
    # Trained on measured data (quick training), the networks beat the thesis's errors.
    assert ours("NCTC nominal, max error link 2") < 4.5e-3
    assert ours("NCTC retrained, max error link 1") < 5e-3
    # NFL with the thesis's outer loop sits on the FL law's floor (no feedforward).
    assert ours("NFL, peak error link 1") < 2 * ours("FL thesis law, max error link 1")
    # The thesis's literal NFL, by either recipe, is the PD loop without gravity
    # compensation: 1.47 / 0.75 rad, plain PD's errors (test_neural_thesis checks it).
    for link in (1, 2):
        literal = _row(rows, f"NFL, literal reading (v = the PD output), peak error link {link}")
        assert literal["ours"] > 0.5 and literal["thesis_recipe"] > 0.5


def test_thesis_recipe_column(reproduction):
    """The quick run's thesis recipe: 30 epochs of pattern back-propagation, no biases.

    The bias-free network is odd (z(−x) = −z(x)) and cannot fit the torque map: its worse
    link stays several times the thesis's 4.5e-3 rad and an order of magnitude above LM
    with biases (recorded seed 0: 0.028 / 0.040 rad). Over seeds 0-7 of the quick run
    (``fbl-pin reproduce --quick --seed S``, 2026-12-25) the worse link is 7.5x to 25,000x
    the thesis's bound and 23x to 85,000x LM's worse link; one link alone can come close
    (seed 2's link 1: 1.4x the bound, 7x LM's), so the bounds are on the worse link.
    test_neural_thesis checks the full recipe and its smallest change against the bound.
    """
    rows = _rows(reproduction)
    thesis_recipe, ours = (
        max(_row(rows, f"NCTC nominal, max error link {link}")[column] for link in (1, 2))
        for column in ("thesis_recipe", "ours")
    )
    assert thesis_recipe > 3 * 4.5e-3
    assert thesis_recipe > 10 * ours  # LM with biases fits far better
    # NFL, the thesis's black box on v = q̈, bias-free, 30 epochs: an odd network misses
    # the FL floor (FL thesis law, ~0.0133 rad) by a factor of several on its worse link
    # (recorded seed 0: 2.2x / 5.6x; seeds 0-7: worse link 1.83x to 30x). Bound 1.5x.
    # With biases, the quick run's 90 epochs do not rank the recipes: over seeds 0-7 the
    # biased network is better on both links for 6 seeds, and on the floor on link 1 (below
    # 1.5x) for 4 (seed 0: 0.99x / 2.14x); the full recipe's ranking, better on both links
    # on all 8 seeds (README), is test_neural_thesis's.
    floors = [_row(rows, f"FL thesis law, max error link {link}")["ours"] for link in (1, 2)]
    stated = [_row(rows, f"NFL, peak error link {link}")["thesis_recipe"] for link in (1, 2)]
    assert max(error / floor for error, floor in zip(stated, floors, strict=True)) > 1.5
    for link in (1, 2):
        biased = _row(rows, f"NFL, thesis recipe + biases, 300 epochs, peak error link {link}")
        assert biased["ours"] is None  # a thesis-recipe-only row
    # Model-based rows have no network: the same run in both columns.
    ctc = _row(rows, "CTC nominal, max error link 1")
    assert ctc["thesis_recipe"] == ctc["ours"]


def test_at_rest_analysis_in_the_why_note(reproduction):
    """The final-error note computes M̂⁻¹ΔG / K_p and its link ratio (−0.51, i.e. −1.97)."""
    why = _row(_rows(reproduction), "CTC mass change, final error link 1")["why"]
    assert "(-0.0300, 0.0589)" in why
    assert "ratio of -0.51" in why and "= -1.97" in why


def test_mujoco_column_is_the_same_physics(reproduction):
    """Every row rerun on MuJoCo equals the Pinocchio plant's to 1 %.

    Both engines integrate the same rigid-body dynamics by classical RK4 with the same held
    torque (their mass matrices agree to 1e-13, tests/test_mujoco.py); the networks are the
    same objects. What remains is rounding, amplified at most by the closed loop: far below
    the 1 % bound, which is the plant issue's tolerance.
    """
    rows = json.loads((reproduction / "table.json").read_text())
    compared = [row for row in rows if row["mujoco"] is not None]
    assert len(compared) >= len(THESIS_NUMBERS)
    for row in compared:
        # Absolute floor 1e-7 rad: the literal NFL and PD agree to that, not to rounding.
        assert row["mujoco"] == pytest.approx(row["ours"], rel=0.01, abs=1e-7), row["quantity"]


def test_report_files(reproduction):
    markdown = (reproduction / "table.md").read_text()
    rows = json.loads((reproduction / "table.json").read_text())
    notes = {row["why"] for row in rows if row["why"]}
    # header, rule, one line per row, a blank line, one line per distinct note
    assert markdown.count("\n") == 2 + len(rows) + 1 + len(notes)
    page = (reproduction / "report.html").read_text()
    figures = sorted((reproduction / "figures").glob("*.png"))
    assert len(figures) == 8
    assert page.count("<img ") == len(figures)
    assert page.count("data:image/png;base64,") == len(figures)  # self-contained
    assert 'href="animation.html"' in page
    assert (reproduction / "animation.html").stat().st_size > 500_000


def test_retraining_curve():
    """Fine-tuning the nominal network vs training from scratch, on 500 and 2,000 samples.

    Recorded (seed 0, 100 LM iterations, max over both links after the mass change):
    fine-tuned 0.0121 / 1.43e-3 rad, from scratch 0.0909 / 1.57e-3 rad. With 500 samples
    the network from scratch has seen too little of the state space (7.5x the fine-tuned
    error); by 2,000 both are well below the thesis's retrained 0.045 rad. Bounds: a factor
    3 of separation at 500 samples and 4.5e-3 rad (the thesis's NCTC figure) at 2,000,
    each with more than 2x margin on the recorded values.
    """
    from fbl_pin.studies.thesis import retraining_curve

    curve = retraining_curve((500, 2000), seed=0, iterations=100)
    assert curve["samples"] == [500.0, 2000.0]
    assert curve["fine_tuned"][0] < curve["scratch"][0] / 3
    assert curve["fine_tuned"][0] < 0.045
    assert max(curve["fine_tuned"][1], curve["scratch"][1]) < 4.5e-3
