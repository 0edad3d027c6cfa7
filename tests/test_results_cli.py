"""Results on disk, metrics, plots and the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fbl_pin import ComputedTorque, InvalidArgument, Metrics, Results, make_controller, simulate
from fbl_pin.cli import main
from fbl_pin.plotting import plot_comparison, plot_results


def test_metrics_of_a_known_signal():
    time = np.linspace(0.0, 1.0, 1001)
    error = np.column_stack([np.sin(2 * np.pi * time), 0.5 * np.ones_like(time)])
    metrics = Metrics.from_error(time, error)
    np.testing.assert_allclose(metrics.max_abs_error, [1.0, 0.5], atol=1e-5)
    np.testing.assert_allclose(metrics.rms_error, [np.sqrt(0.5), 0.5], rtol=1e-3)
    np.testing.assert_allclose(metrics.peak_time, [0.25, 0.0], atol=1e-3)


def test_save_load_round_trip(tmp_path, two_link, thesis_quintic):
    results = simulate(two_link, ComputedTorque(two_link), thesis_quintic, 0.2)
    results.save(tmp_path / "run")
    loaded = Results.load(tmp_path / "run")
    np.testing.assert_array_equal(loaded.q, results.q)
    np.testing.assert_array_equal(loaded.tau, results.tau)
    assert loaded.metrics == results.metrics
    assert loaded.info["controller"] == "ctc"
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["metrics.json", "results.npz"]


def test_load_errors(tmp_path):
    with pytest.raises(InvalidArgument, match="does not exist"):
        Results.load(tmp_path)
    (tmp_path / "results.npz").write_bytes(b"garbage")
    (tmp_path / "metrics.json").write_text("{}")
    with pytest.raises(InvalidArgument, match="unreadable"):
        Results.load(tmp_path)


def test_plots(tmp_path, two_link, thesis_quintic):
    results = simulate(two_link, ComputedTorque(two_link), thesis_quintic, 0.2)
    figure = plot_results(results, path=tmp_path / "plot.png")
    assert len(figure.axes) == 8  # 4 quantities x 2 joints
    assert (tmp_path / "plot.png").stat().st_size > 10_000
    assert len(plot_comparison([results, results], labels=["a", "b"]).axes) == 2
    with pytest.raises(InvalidArgument, match="quantities must be among"):
        plot_results(results, quantities=["speed"])  # type: ignore[list-item]


def test_cli_simulate_writes_stable_metrics_file(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path), "--duration", "2"]) == 0
    printed = capsys.readouterr().out
    assert "joint1" in printed and "max |e|" in printed
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("max_abs_error", "rms_error", "controller", "robot", "dt", "duration"):
        assert key in metrics
    assert metrics["controller"] == "ctc" and metrics["robot"] == "two_link"
    assert len(metrics["max_abs_error"]) == 2
    assert max(metrics["max_abs_error"]) < 2e-4  # the sampled CTC number of test_simulate
    assert (tmp_path / "plots.png").is_file()


def test_cli_mass_change(capsys):
    assert main(["simulate", "--mass-change", "2.5,1"]) == 0
    assert "joint2" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--dt", "0"], "dt must be positive"),
        (["simulate", "--robot", "/nowhere/arm.urdf"], "does not exist"),
        (["simulate", "--goal", "1,2,3"], "--goal needs 1 or 2 values"),
        (["simulate", "--kp", "100"], "give both --kp and --kv"),
    ],
)
def test_cli_errors(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_rejects_unknown_controller(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["simulate", "--controller", "magic"])
    assert caught.value.code == 2
    assert "invalid choice: 'magic'" in capsys.readouterr().err


def test_make_controller_unknown(two_link):
    with pytest.raises(InvalidArgument, match="choose one of"):
        make_controller("nope", two_link)


def test_cli_animate_exports_offline_html(tmp_path, capsys):
    assert main(["simulate", "--duration", "0.5", "--out", str(tmp_path / "run")]) == 0
    page = tmp_path / "run" / "animation.html"
    assert main(["animate", str(tmp_path / "run"), "--html", str(page)]) == 0
    text = page.read_text()
    # The whole meshcat viewer is inlined (~0.9 MB) and nothing is fetched from the network.
    assert page.stat().st_size > 500_000
    assert '<script src="http' not in text
    assert "wrote" in capsys.readouterr().out


def test_cli_animate_needs_a_results_folder(tmp_path, capsys):
    assert main(["animate", str(tmp_path), "--html", str(tmp_path / "a.html")]) == 2
    assert "results folder" in capsys.readouterr().err
