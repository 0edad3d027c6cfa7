"""Sweeps of neural laws (networks shipped as file bytes) and grids of network trainings."""

from __future__ import annotations

import os

import numpy as np
import pytest

from fbl_pin import InvalidArgument, load_robot, make_controller, simulate
from fbl_pin.cli import main
from fbl_pin.learning import train_nctc, train_nfl
from fbl_pin.neural import load_network, save_affine_model, save_model
from fbl_pin.studies import (
    DaskExecutor,
    Sweep,
    ThreadExecutor,
    TrainingRun,
    TrainingSweep,
    TrajectorySpec,
    load_spec,
    read_sweep,
    run_sweep,
)
from fbl_pin.studies.sweep_runs import plant_of, sweep_trajectory
from fbl_pin.studies.sweep_training import weights_digest

pytestmark = pytest.mark.codegen

SPEC = """
runs = 3
seed = 5
controllers = ["nctc", "nfl-ff", "nctc-online", "ctc"]
mass_error = 0.2
velocity_noise = [0.0, 0.01]

[trajectory]
duration = 0.4

[networks]
nctc = "nets/nctc.npz"
nfl = "nets/nfl.npz"
"""


@pytest.fixture(scope="module")
def networks(tmp_path_factory):
    """Small NCTC and NFL networks of the two-link arm, as fbl-pin train writes them."""
    robot = load_robot("two_link")
    folder = tmp_path_factory.mktemp("spec")
    (folder / "nets").mkdir()
    nctc, _ = train_nctc(robot, seed=0, samples=1500, iterations=60)
    save_model(nctc, folder / "nets" / "nctc.npz", robot="two_link", n_joints=2, role="nctc")
    nfl, _ = train_nfl(robot, seed=0, samples=1500, iterations=40)
    save_affine_model(nfl, folder / "nets" / "nfl.npz", robot="two_link")
    other, _ = train_nfl(robot, seed=1, samples=1500, iterations=40)
    save_affine_model(other, folder / "nets" / "nfl-other.npz", robot="two_link")
    (folder / "sweep.toml").write_text(SPEC)
    return folder


@pytest.fixture(scope="module")
def neural_spec(networks) -> Sweep:
    return Sweep.from_toml(networks / "sweep.toml")


@pytest.fixture(scope="module")
def in_process(neural_spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("in-process")
    run_sweep(neural_spec, out, executor=ThreadExecutor(1), chunk_size=4, progress=False)
    return read_sweep(out).to_pylist()


def test_neural_laws_on_a_local_cluster_equal_the_in_process_run(neural_spec, in_process, tmp_path):
    assert neural_spec.total_runs == 4 * 2 * 3 == len(in_process)
    with DaskExecutor(workers=2) as executor:
        pids = set(executor.client.run(os.getpid).values())
        assert os.getpid() not in pids and len(pids) == 2  # real worker processes
        run_sweep(neural_spec, tmp_path, executor=executor, chunk_size=5, progress=False)
    assert read_sweep(tmp_path).to_pylist() == in_process  # row by row, bit for bit


def test_rows_are_the_shipped_networks_in_the_python_loop(networks, neural_spec, in_process):
    # Each row is fbl_pin.simulate of the law with the network loaded from its file: the
    # compiled loop (nctc, nfl-ff) runs the same RK4/ZOH arithmetic as the Python loop,
    # so the errors agree to round-off (1e-9 relative); nctc-online runs in the Python
    # loop itself, so it agrees exactly.
    robot = load_robot("two_link")
    files = {"nctc": networks / "nets" / "nctc.npz", "nfl": networks / "nets" / "nfl.npz"}
    for row in in_process[::5]:
        params = neural_spec.run(row["run"])
        role = {"nctc": "nctc", "nctc-online": "nctc", "nfl-ff": "nfl"}.get(row["controller"])
        controller = make_controller(
            row["controller"], robot, network=None if role is None else files[role]
        )
        results = simulate(
            plant_of(neural_spec, robot, params),
            controller,
            sweep_trajectory(neural_spec, 2),
            velocity_noise=row["velocity_noise"],
            seed=row["noise_seed"],
        )
        expected = np.abs(results.y_desired - results.y).max(axis=0)
        got = [row["max_error_1"], row["max_error_2"]]
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    # No silent NaN: a row is finite, or inf and flagged as diverged.
    assert all(np.isfinite(r["worst"]) != r["diverged"] for r in in_process)
    assert {r["controller"] for r in in_process} == {"nctc", "nfl-ff", "nctc-online", "ctc"}


def test_the_network_bytes_are_part_of_the_spec(networks, neural_spec, tmp_path):
    run_sweep(neural_spec, tmp_path, chunk_size=24, max_chunks=0, progress=False)
    text = (networks / "sweep.toml").read_text()
    other_file = networks / "other.toml"
    other_file.write_text(text.replace("nets/nfl.npz", "nets/nfl-other.npz"))
    other = Sweep.from_toml(other_file)
    assert other.digest() != neural_spec.digest()
    assert other.network("nfl").sha256 != neural_spec.network("nfl").sha256
    with pytest.raises(InvalidArgument, match="another sweep"):
        run_sweep(other, tmp_path, resume=True, progress=False)
    # The same bytes under another path are the same spec: the digest holds SHA-256s.
    (networks / "nets" / "copy.npz").write_bytes((networks / "nets" / "nfl.npz").read_bytes())
    same_file = networks / "same.toml"
    same_file.write_text(text.replace("nets/nfl.npz", "nets/copy.npz"))
    assert Sweep.from_toml(same_file).digest() == neural_spec.digest()
    manifest = (tmp_path / "_manifest.json").read_text()
    assert neural_spec.network("nctc").sha256 in manifest


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (("nets/nctc.npz", "nets/missing.npz"), ["networks.nctc", "missing.npz"]),
        (("nfl = ", "nfx = "), ["networks", "'nfx'"]),
        (('"nctc-online", ', '"pd", "nfl", '), []),  # still valid: nctc and nfl used
        (('"nfl-ff", ', ""), ["networks.nfl", "no controller"]),
    ],
)
def test_bad_networks_name_the_key(networks, change, words):
    path = networks / "bad.toml"
    path.write_text(SPEC.replace(*change))
    if not words:
        assert "pd" in Sweep.from_toml(path).controllers
        return
    with pytest.raises(InvalidArgument) as error:
        Sweep.from_toml(path)
    for word in words:
        assert word in str(error.value)


def test_a_network_of_another_robot_is_refused_before_any_run(networks, tmp_path):
    spec = Sweep.from_toml(networks / "sweep.toml")
    wrong = Sweep(
        controllers=("nctc",),
        robots=("ur5",),
        runs=1,
        networks=(spec.network("nctc"),),
    )
    from fbl_pin import NetworkMismatch

    with pytest.raises(NetworkMismatch, match="two_link"):
        run_sweep(wrong, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


# -- training grids ------------------------------------------------------------------------

GRID = TrainingSweep(
    roles=("nctc", "nfl"),
    recipes=("default", "lm"),
    hidden=((4,), (6, 3)),
    samples=(500,),
    seeds=(0, 1),
    iterations=4,
    trajectory=TrajectorySpec(0.0, 1.0, 0.4),
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("trained")
    run_sweep(GRID, out, executor=ThreadExecutor(1), progress=False)
    return out, read_sweep(out).to_pylist()


def test_training_grid_on_a_local_cluster_equals_in_process(trained, tmp_path):
    out, rows = trained
    assert GRID.total_runs == 2 * 2 * 2 * 2 == len(rows)
    with DaskExecutor(workers=2) as executor:
        report = run_sweep(GRID, tmp_path, executor=executor, chunk_size=3, progress=False)
    assert report.chunks == 6
    assert read_sweep(tmp_path).to_pylist() == rows  # same metrics, same weights
    for row in rows:
        a = (out / row["network"]).read_bytes()
        b = (tmp_path / row["network"]).read_bytes()
        assert weights_digest(a) == weights_digest(b) == row["weights_sha256"]


def test_training_grid_on_two_threads_equals_one(trained, tmp_path):
    # Two trainings at once in one process: each still runs with one BLAS thread.
    _, rows = trained
    run_sweep(GRID, tmp_path, executor=ThreadExecutor(2), chunk_size=2, progress=False)
    assert read_sweep(tmp_path).to_pylist() == rows


def test_training_rows(trained):
    out, rows = trained
    assert {(r["role"], r["recipe"], r["hidden"], r["seed"]) for r in rows} == {
        (role, recipe, hidden, seed)
        for role in ("nctc", "nfl")
        for recipe in ("default", "lm")
        for hidden in ("4", "6-3")
        for seed in (0, 1)
    }
    by_cell = {(r["role"], r["recipe"], r["hidden"], r["seed"]): r for r in rows}
    for (role, recipe, hidden, seed), row in by_cell.items():
        # "default" is LM for both roles: the same training, to the bit.
        if recipe == "lm":
            assert (
                row["weights_sha256"] == by_cell[(role, "default", hidden, seed)]["weights_sha256"]
            )
        assert row["iterations"] <= 4
        assert row["train_loss"] > 0 and row["validation_rms"] > 0
    # Another seed is another network.
    assert (
        by_cell[("nctc", "lm", "4", 0)]["weights_sha256"]
        != by_cell[("nctc", "lm", "4", 1)]["weights_sha256"]
    )
    robot = load_robot("two_link")
    for row in rows[::3]:
        # The file is the network of the row: its closed loop gives the row's errors.
        path = out / row["network"]
        assert path.parent.name == "networks" and path.name.startswith(f"run{row['run']:05d}-")
        network = load_network(path, robot="two_link", n_joints=2, role=row["role"])
        results = simulate(
            robot,
            make_controller(row["role"], robot, network=network),
            sweep_trajectory(Sweep(trajectory=GRID.trajectory), 2),
        )
        errors = np.abs(results.y_desired - results.y).max(axis=0)
        np.testing.assert_allclose([row["max_error_1"], row["max_error_2"]], errors, rtol=1e-12)


def test_a_diverging_training_is_a_row_not_a_failed_grid(monkeypatch, tmp_path):
    # One training of the grid raises TrainingDiverged: the grid goes on, that row says so
    # (no network, no metrics, infinite errors) and the others equal a clean run's rows.
    from fbl_pin import TrainingDiverged
    from fbl_pin.studies import sweep_training

    grid = TrainingSweep(
        roles=("nctc",),
        recipes=("default",),
        hidden=((4,),),
        samples=(500,),
        seeds=(0, 1),
        iterations=4,
        trajectory=TrajectorySpec(0.0, 1.0, 0.4),
    )
    real = sweep_training._TRAINERS["nctc"]

    def diverging_on_seed_1(robot, *, seed, **kwargs):
        if seed == 1:
            raise TrainingDiverged("pattern back-propagation diverged at epoch 3")
        return real(robot, seed=seed, **kwargs)

    monkeypatch.setitem(sweep_training._TRAINERS, "nctc", diverging_on_seed_1)
    run_sweep(grid, tmp_path, executor=ThreadExecutor(1), progress=False)
    rows = {row["seed"]: row for row in read_sweep(tmp_path).to_pylist()}
    bad, good = rows[1], rows[0]
    assert bad["training_diverged"] and bad["diverged"]
    assert bad["network"] is None and bad["weights_sha256"] is None
    assert bad["train_loss"] is None and bad["iterations"] is None
    assert bad["worst"] == bad["max_error_1"] == bad["max_error_2"] == np.inf
    assert not good["training_diverged"] and np.isfinite(good["worst"])
    assert sorted(p.name for p in (tmp_path / "networks").iterdir()) == [
        good["network"].split("/")[-1]
    ]


def test_training_spec_from_toml_and_cli(tmp_path, capsys):
    path = tmp_path / "grid.toml"
    path.write_text(
        'kind = "training"\nroles = ["nctc"]\nrecipes = ["backprop"]\nhidden = [4]\n'
        "samples = 300\nseeds = {count = 2, first = 3}\niterations = 3\n"
        "[trajectory]\nduration = 0.2\n"
    )
    spec = load_spec(path)
    assert isinstance(spec, TrainingSweep)
    assert spec.seeds == (3, 4) and spec.hidden == ((4,),) and spec.recipes == ("backprop",)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--executor", "threads"]) == 0
    printed = capsys.readouterr().out
    assert "| backprop |" in printed and "networks/run00000-nctc-backprop-h4-n300-s3.npz" in printed
    assert sorted(p.name for p in (out / "networks").iterdir()) == [
        "run00000-nctc-backprop-h4-n300-s3.npz",
        "run00001-nctc-backprop-h4-n300-s4.npz",
    ]
    assert (out / "role=nctc").is_dir()


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('roles = ["ctc"]', ["roles", "'ctc'"]),
        ('roles = ["nfl"]\nrecipes = ["backprop"]', ["recipes", "'backprop'", "'nfl'"]),
        ('recipes = ["warp"]', ["recipes", "'warp'"]),
        ("hidden = [[10, 0]]", ["hidden", "[10, 0]"]),
        ("hidden = 5", ["hidden", "5"]),
        ("samples = 3", ["samples", "3"]),
        ("seeds = [-1]", ["seeds", "-1"]),
        ("seeds = {count = 0}", ["seeds.count", "0"]),
        ("iterations = 0", ["iterations", "0"]),
        ("epochs = 3", ["'epochs'", "3"]),
        ('kind = "lottery"', ["kind", "'lottery'"]),
    ],
)
def test_bad_training_spec_names_key_and_value(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    body = text if text.startswith("kind") else 'kind = "training"\n' + text
    path.write_text(body + "\n")
    with pytest.raises(InvalidArgument) as error:
        load_spec(path)
    for word in words:
        assert word in str(error.value)


def test_network_file_names_are_safe():
    run = TrainingRun(7, "nctc", "../../etc/pass wd;rm -rf", (10, 5), 2000, 3)
    name = run.file_name
    assert name == "run00007-nctc-_etc_pass_wd_rm_-rf-h10x5-n2000-s3.npz"
    assert "/" not in name and ".." not in name
