"""Sweeps on Dask into Parquet: deterministic, resumable, fault-tolerant, checked input."""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from fbl_pin import InvalidArgument, load_robot, make_controller, simulate_compiled
from fbl_pin.cli import main
from fbl_pin.gains import Gains
from fbl_pin.studies import (
    DaskExecutor,
    SchedulerUnreachable,
    Sweep,
    ThreadExecutor,
    TrajectorySpec,
    read_sweep,
    run_sweep,
    sweep_summary,
)
from fbl_pin.studies.sweep_runs import plant_of, sweep_trajectory

pytestmark = pytest.mark.codegen

SPEC = """
runs = 20
seed = 7
dt = 0.001
controllers = ["ctc", "pd"]
robots = ["two_link"]
natural_frequency = 10.0
mass_error = 0.5
velocity_noise = [0.0]

[trajectory]
duration = 0.5
"""


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Sweep:
    path = tmp_path_factory.mktemp("spec") / "sweep.toml"
    path.write_text(SPEC)
    return Sweep.from_toml(path)


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory):
    """The in-process table: one thread, chunks of 5."""
    out = tmp_path_factory.mktemp("reference")
    run_sweep(spec, out, executor=ThreadExecutor(1), chunk_size=5, progress=False)
    return read_sweep(out).to_pylist()


def test_the_reference_table(spec, reference):
    assert spec.total_runs == 40
    assert [row["run"] for row in reference] == list(range(40))
    assert {row["controller"] for row in reference} == {"ctc", "pd"}
    ctc = [row for row in reference if row["controller"] == "ctc"]
    pd = [row for row in reference if row["controller"] == "pd"]
    # Common random numbers: draw k is the same plant for every controller.
    assert [r["mass_error_1"] for r in ctc] == [r["mass_error_1"] for r in pd]
    assert all(abs(r["mass_error_1"]) <= 0.5 and abs(r["mass_error_2"]) <= 0.5 for r in ctc)
    assert not any(row["diverged"] for row in reference)
    # CTC with its model's masses off by up to 50 % tracks far better than PD.
    assert max(r["worst"] for r in ctc) < 0.5 < min(r["worst"] for r in pd)


def test_local_cluster_gives_the_same_table(spec, reference, tmp_path):
    with DaskExecutor(workers=2) as executor:
        assert len(executor.client.scheduler_info()["workers"]) == 2
        pids = set(executor.client.run(os.getpid).values())
        assert os.getpid() not in pids and len(pids) == 2  # real worker processes
        report = run_sweep(spec, tmp_path, executor=executor, chunk_size=7, progress=False)
    assert (report.chunks, report.written, report.skipped) == (6, 6, 0)
    assert read_sweep(tmp_path).to_pylist() == reference


@pytest.mark.parametrize(("workers", "chunk_size"), [(1, 7), (2, 5), (2, 7), (2, 40)])
def test_workers_and_chunk_size_do_not_change_the_table(
    spec, reference, tmp_path, workers, chunk_size
):
    run_sweep(
        spec, tmp_path, executor=ThreadExecutor(workers), chunk_size=chunk_size, progress=False
    )
    assert read_sweep(tmp_path).to_pylist() == reference


def test_interrupted_and_resumed(spec, reference, tmp_path):
    first = run_sweep(spec, tmp_path, chunk_size=5, max_chunks=3, progress=False)
    assert first.written == 3
    assert len(read_sweep(tmp_path)) == 15
    with pytest.raises(InvalidArgument, match="--resume"):
        run_sweep(spec, tmp_path, chunk_size=5, progress=False)
    second = run_sweep(spec, tmp_path, chunk_size=5, resume=True, progress=False)
    assert (second.skipped, second.written) == (3, 5)
    assert read_sweep(tmp_path).to_pylist() == reference
    again = run_sweep(spec, tmp_path, chunk_size=5, resume=True, progress=False)
    assert again.written == 0
    assert read_sweep(tmp_path).to_pylist() == reference


def test_process_killed_mid_sweep_then_resumed(tmp_path):
    """SIGKILL of the CLI mid-sweep, then --resume: every run once, as an uncut sweep."""
    spec_file = tmp_path / "big.toml"
    spec_file.write_text(SPEC.replace("runs = 20", "runs = 600"))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "fbl_pin.cli", "sweep", str(spec_file), "--out", str(out)]
    options = ["--executor", "threads", "--workers", "1", "--chunk-size", "5", "--no-progress"]
    process = subprocess.Popen([*command, *options], stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while len(list((out / "_done").glob("chunk-*"))) < 3:
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.01)
        process.send_signal(signal.SIGKILL)
        process.wait()
    finally:
        process.kill()
    written = len(list((out / "_done").glob("chunk-*")))
    assert 3 <= written < 240  # killed mid-way
    subprocess.run([*command, *options, "--resume"], check=True, stdout=subprocess.DEVNULL)
    table = read_sweep(out).to_pylist()
    uncut = tmp_path / "uncut"
    run_sweep(Sweep.from_toml(spec_file), uncut, chunk_size=100, progress=False)
    assert [row["run"] for row in table] == list(range(1200))
    assert table == read_sweep(uncut).to_pylist()


def test_worker_killed_mid_sweep(spec, tmp_path):
    big = Sweep(controllers=("ctc", "pd"), runs=200, seed=7, trajectory=spec.trajectory, dt=spec.dt)
    killed: list[int] = []
    with DaskExecutor(workers=2) as executor:
        client = executor.client

        def kill_a_busy_worker(chunk: int) -> None:
            if killed:
                return
            busy = [address for address, keys in client.processing().items() if keys]
            if not busy:
                return
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

        report = run_sweep(
            big,
            tmp_path,
            executor=executor,
            chunk_size=4,
            on_chunk=kill_a_busy_worker,
            progress=False,
        )
        assert killed  # a worker holding a task died mid-sweep
        deadline = time.monotonic() + 20  # the nanny restarts it
        while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert killed[0] not in client.run(os.getpid).values()
    assert report.written == report.chunks == 100
    table = read_sweep(tmp_path).to_pylist()
    assert [row["run"] for row in table] == list(range(400))  # none lost, none twice
    uncut = tmp_path / "uncut"
    run_sweep(big, uncut, executor=ThreadExecutor(2), chunk_size=50, progress=False)
    assert table == read_sweep(uncut).to_pylist()


def test_a_row_is_simulate_compiled(tmp_path):
    spec = Sweep(
        controllers=("ctc", "fl-thesis"),
        runs=3,
        seed=11,
        natural_frequency=(8.0,),
        payload=(0.0, 0.3),
        velocity_noise=(0.02,),
        mass_error=0.4,
        trajectory=(
            TrajectorySpec(start=0.1, goal=0.9, duration=0.5),
            TrajectorySpec(start=0.0, goal=-0.5, duration=0.3),
        ),
    )
    run_sweep(spec, tmp_path, executor=ThreadExecutor(2), chunk_size=4, progress=False)
    rows = read_sweep(tmp_path).to_pylist()
    assert len(rows) == spec.total_runs == 24
    assert {(r["trajectory_goal"], r["trajectory_duration"]) for r in rows} == {
        (0.9, 0.5),
        (-0.5, 0.3),
    }
    robot = load_robot("two_link")
    for row in rows:
        params = spec.run(row["run"])
        assert (row["controller"], row["payload"]) == (params.controller, params.payload)
        controller = make_controller(
            row["controller"], robot, Gains.from_natural_frequency(2, row["natural_frequency"])
        )
        results = simulate_compiled(
            plant_of(spec, robot, params),
            controller,
            sweep_trajectory(spec, 2, params.trajectory),
            dt=spec.dt,
            velocity_noise=row["velocity_noise"],
            seed=row["noise_seed"],
        )
        expected = np.abs(results.y_desired - results.y).max(axis=0)
        got = np.array([row["max_error_1"], row["max_error_2"]])
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert row["worst"] == got.max()


def test_summary_from_the_dataset(spec, tmp_path):
    run_sweep(spec, tmp_path, chunk_size=8, progress=False)
    summary = sweep_summary(tmp_path, grid_points=4)
    table = {row["controller"]: row for row in summary.table()}
    rows = read_sweep(tmp_path).to_pylist()
    ctc = sorted(r["worst"] for r in rows if r["controller"] == "ctc")
    assert table["ctc"]["rank"] == 1 and table["pd"]["rank"] == 2
    assert table["ctc"]["max"] == ctc[-1]
    assert table["ctc"]["median"] == float(np.percentile(ctc, 50, method="higher"))
    assert summary.heatmaps["ctc"].shape == (4, 4)
    assert np.nanmax(summary.heatmaps["ctc"]) == ctc[-1]
    assert "| 1 | ctc |" in summary.markdown()


def test_cli(tmp_path, capsys):
    spec_file = tmp_path / "sweep.toml"
    spec_file.write_text(SPEC)
    out = tmp_path / "out"
    arguments = ["sweep", str(spec_file), "--out", str(out), "--executor", "threads"]
    assert main([*arguments, "--chunk-size", "9", "--no-progress"]) == 0
    assert "| 1 | ctc |" in capsys.readouterr().out
    assert (out / "summary" / "robustness.png").is_file()
    assert len(read_sweep(out)) == 40
    assert main([*arguments, "--no-progress"]) == 2  # the same sweep, no --resume
    assert "--resume" in capsys.readouterr().err
    assert main([*arguments, "--no-progress", "--resume"]) == 0
    capsys.readouterr()
    taken = tmp_path / "taken"
    taken.write_text("mine")
    start = time.monotonic()  # refused before a cluster starts
    assert main(["sweep", str(spec_file), "--out", str(taken)]) == 2
    assert f"--out {taken} is an existing file" in capsys.readouterr().err
    other = tmp_path / "other.toml"
    other.write_text(SPEC.replace("seed = 7", "seed = 8"))
    assert main(["sweep", str(other), "--out", str(out)]) == 2
    assert "another sweep" in capsys.readouterr().err
    assert time.monotonic() - start < 1.0


def test_another_sweeps_folder_is_refused(spec, tmp_path):
    run_sweep(spec, tmp_path, chunk_size=20, progress=False)
    other = Sweep(controllers=("ctc",), runs=5, seed=8)
    for resume in (False, True):
        with pytest.raises(InvalidArgument, match="another sweep"):
            run_sweep(other, tmp_path, resume=resume, progress=False)
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    with pytest.raises(InvalidArgument, match="not empty"):
        run_sweep(other, stray, progress=False)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("runz = 3", ["'runz'", "3"]),
        ("runs = 0", ["runs", "0"]),
        ("runs = 2.5", ["runs", "2.5"]),
        ('controllers = ["ctc", "nctc"]', ["controllers", "'nctc'"]),
        ('controllers = ["cttc"]', ["controllers", "'cttc'"]),
        ("mass_error = 1.5", ["mass_error", "1.5"]),
        ("mass_error = {normal = 0.2}", ["mass_error", "normal"]),
        ("natural_frequency = [10.0, -2.0]", ["natural_frequency", "-2.0"]),
        ('natural_frequency = "fast"', ["natural_frequency", "'fast'"]),
        ("dt = 0.0", ["dt", "0.0"]),
        ("velocity_noise = -0.1", ["velocity_noise", "-0.1"]),
        ("[trajectory]\nduration = -1.0", ["trajectory.duration", "-1.0"]),
        ("[trajectory]\nkind = 'sine'", ["trajectory.kind", "'sine'"]),
        ("[trajectory]\nspeed = 2", ["'speed'", "2"]),
        ("runs = ", ["not valid TOML"]),
    ],
)
def test_bad_spec_names_key_and_value(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(InvalidArgument) as error:
        Sweep.from_toml(path)
    for word in words:
        assert word in str(error.value)


def test_a_grid_of_trajectories_from_toml(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(
        SPEC.replace("[trajectory]\nduration = 0.5", "[[trajectory]]\nduration = 0.5\n")
        + "[[trajectory]]\ngoal = 0.5\nduration = 1.0\n"
    )
    spec = Sweep.from_toml(path)
    assert spec.trajectories == (
        TrajectorySpec(duration=0.5),
        TrajectorySpec(goal=0.5, duration=1.0),
    )
    assert spec.total_runs == 2 * 2 * 20
    assert spec.run(20).trajectory == TrajectorySpec(goal=0.5, duration=1.0)  # ctc, 2nd ref
    assert spec.run(20).mass_error == spec.run(0).mass_error  # the same draws


def test_unreachable_scheduler_fails_fast():
    start = time.monotonic()
    with pytest.raises(SchedulerUnreachable, match=r"tcp://127\.0\.0\.1:9"):
        DaskExecutor("tcp://127.0.0.1:9")
    assert time.monotonic() - start < 10.0
    with pytest.raises(InvalidArgument, match="--scheduler"):
        DaskExecutor("localhost")


def test_a_scheduler_that_accepts_but_never_answers_fails_within_10_s():
    # A TCP server that accepts the connection and says nothing (a wrong port, a
    # firewall, a hung scheduler): distributed.Client alone would wait without end.
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        start = time.monotonic()
        with pytest.raises(SchedulerUnreachable, match="did not answer within 5 s"):
            DaskExecutor(address)
        assert time.monotonic() - start < 10.0


def test_a_running_scheduler_by_address(spec, reference, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with DaskExecutor(cluster.scheduler_address) as executor:
            assert executor.workers == 2
            run_sweep(spec, tmp_path, executor=executor, chunk_size=6, progress=False)
    assert read_sweep(tmp_path).to_pylist() == reference


def test_runs_depend_on_seed_and_index_only(spec):
    assert spec.run(27) == spec.runs_in(20, 30)[7]
    assert dataclasses.replace(spec).digest() == spec.digest()
    assert dataclasses.replace(spec, seed=8).digest() != spec.digest()
    assert Sweep(seed=1).run(3) != Sweep(seed=2).run(3)
    chunks = list(spec.iter_chunks(7))
    assert chunks[0] == (0, 0, 7) and chunks[-1] == (5, 35, 40)
    grid = Sweep(mass_grid=(-0.2, 0.0, 0.2), mass_error=0.0, runs=1)
    assert grid.total_runs == 9
    assert grid.run(5).mass_error[:3] == (0.0, 0.2, 0.0)


def test_unknown_robot_or_frame_fails_before_any_run(tmp_path):
    from fbl_pin import RobotNotFound

    with pytest.raises(RobotNotFound, match="no_such_arm"):
        run_sweep(Sweep(robots=("no_such_arm",), runs=2), tmp_path / "a", progress=False)
    with pytest.raises(InvalidArgument, match="'hand'"):
        run_sweep(
            Sweep(payload=(0.5,), payload_frame="hand", runs=2), tmp_path / "b", progress=False
        )
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_summary_of_a_mass_grid(tmp_path):
    grid = Sweep(controllers=("ctc",), runs=1, mass_grid=(-0.4, 0.0, 0.4), mass_error=0.0)
    run_sweep(grid, tmp_path, chunk_size=4, progress=False)
    summary = sweep_summary(tmp_path)
    np.testing.assert_array_equal(summary.grid, [-0.4, 0.0, 0.4])
    for row in read_sweep(tmp_path).to_pylist():
        i = [-0.4, 0.0, 0.4].index(row["mass_error_1"])
        j = [-0.4, 0.0, 0.4].index(row["mass_error_2"])
        assert summary.heatmaps["ctc"][i, j] == row["worst"]
    # The nominal plant: CTC's exact model tracks the quintic to ~1e-4 rad.
    assert summary.heatmaps["ctc"][1, 1] < 1e-3 < summary.heatmaps["ctc"].max()
