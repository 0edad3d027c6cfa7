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


def test_the_study_is_a_sweep_read_back_from_parquet(two_link, sweep, tmp_path):
    from fbl_pin.studies import DaskExecutor, read_sweep

    controllers = {
        "pd": PD(two_link),
        "ctc": ComputedTorque(two_link),
        "fl-thesis": FeedbackLinearization(two_link, feedforward=False),
    }
    # The same study on a LocalCluster of 2 worker processes: the same numbers, bit for
    # bit (each run's draws depend on the seed and its index only).
    with DaskExecutor(workers=2) as executor:
        dask = mass_error_sweep(
            two_link,
            controllers,
            runs=60,
            grid_points=5,
            seed=3,
            progress=False,
            executor=executor,
            out=tmp_path,
        )
    np.testing.assert_array_equal(dask.mass_errors, sweep.mass_errors)
    for name in controllers:
        np.testing.assert_array_equal(dask.max_errors[name], sweep.max_errors[name])
        np.testing.assert_array_equal(dask.heatmaps[name], sweep.heatmaps[name])
    assert dask.table() == sweep.table()
    # The summary is the Parquet rows: one per run, every controller on the same draws.
    rows = read_sweep(tmp_path / "runs").to_pylist()
    assert len(rows) == 3 * 60
    ctc = [r for r in rows if r["controller"] == "ctc"]
    assert [r["worst"] for r in ctc] == list(sweep.max_errors["ctc"].max(axis=1))
    grid = read_sweep(tmp_path / "grid").to_pylist()
    assert len(grid) == 3 * 25
    np.testing.assert_array_equal(sweep.grid, np.linspace(-0.5, 0.5, 5))
    with pytest.raises(InvalidArgument, match="--resume"):
        mass_error_sweep(two_link, controllers, runs=60, grid_points=5, seed=3, out=tmp_path)


def test_a_neural_law_travels_as_its_network_file(two_link, thesis_quintic, tmp_path):
    from fbl_pin import make_controller
    from fbl_pin.learning import train_nctc

    network, _ = train_nctc(two_link, seed=0, samples=1000, iterations=30)
    nctc = make_controller("nctc", two_link, network=network)
    study = mass_error_sweep(two_link, {"nctc": nctc}, runs=3, grid_points=0, progress=False)
    plant = two_link.with_mass_scale(1.0 + study.mass_errors[1])
    python = simulate(plant, nctc, thesis_quintic)
    # The workers' network (rebuilt from the file bytes) is the trained one: the compiled
    # loop agrees with the Python loop of the in-memory network to round-off.
    np.testing.assert_allclose(study.max_errors["nctc"][1], python.metrics.max_abs_error, rtol=1e-9)
    # Its file, given, is what travels: the same numbers; a file of another network is
    # refused (a resume must ship the same bytes).
    from fbl_pin.neural import save_model

    save_model(network, tmp_path / "nctc.npz", robot="two_link", n_joints=2, role="nctc")
    files = {"nctc": tmp_path / "nctc.npz"}
    again = mass_error_sweep(
        two_link, {"nctc": nctc}, runs=3, grid_points=0, progress=False, network_files=files
    )
    np.testing.assert_array_equal(again.max_errors["nctc"], study.max_errors["nctc"])
    other, _ = train_nctc(two_link, seed=1, samples=1000, iterations=5)
    save_model(other, tmp_path / "nctc.npz", robot="two_link", n_joints=2, role="nctc")
    with pytest.raises(InvalidArgument, match="other weights"):
        mass_error_sweep(two_link, {"nctc": nctc}, runs=3, network_files=files)


def test_only_registry_laws_on_a_reloadable_robot(two_link):
    from fbl_pin import Gains, Quintic

    with pytest.raises(InvalidArgument, match="edited inertias"):
        mass_error_sweep(
            two_link.with_mass_scale([1.2, 1.0]), {"ctc": ComputedTorque(two_link)}, runs=2
        )
    wrong_model = ComputedTorque(two_link.with_mass_scale([1.2, 1.0]))
    with pytest.raises(InvalidArgument, match=r"controllers\['ctc'\]"):
        mass_error_sweep(two_link, {"ctc": wrong_model}, runs=2)
    stiff = ComputedTorque(two_link, Gains.from_natural_frequency(2, 20.0))
    with pytest.raises(InvalidArgument, match="default gains"):
        mass_error_sweep(two_link, {"ctc": stiff}, runs=2)
    with pytest.raises(InvalidArgument, match=r"controllers\['pd'\]"):
        mass_error_sweep(two_link, {"pd": ComputedTorque(two_link)}, runs=2)
    with pytest.raises(InvalidArgument, match="trajectory"):
        mass_error_sweep(
            two_link,
            {"ctc": ComputedTorque(two_link)},
            runs=2,
            trajectory=Quintic([0.0, 0.2], [1.0, 1.0], 2.0),
        )


def test_cli_resumes_the_same_study(tmp_path, capsys):
    out = tmp_path / "robustness"
    arguments = ["robustness", "--controllers", "ctc", "--runs", "10", "--grid", "0"]
    assert main([*arguments, "--out", str(out)]) == 0
    first = json.loads((out / "robustness.json").read_text())["ranking"]
    assert main([*arguments, "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main([*arguments, "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "robustness.json").read_text())["ranking"] == first
    # Another study (more runs) is refused, even with --resume.
    other = ["robustness", "--controllers", "ctc", "--runs", "12", "--grid", "0"]
    assert main([*other, "--out", str(out), "--resume"]) == 2
    assert "another sweep" in capsys.readouterr().err
