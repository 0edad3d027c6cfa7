"""Hostile input: runs too large to allocate, contradictory options, negative lists, bad paths.

Each refusal comes before any work: the library's :class:`InvalidArgument` (exit status 2
on the command line, with a message naming the options at fault), quickly and without
allocating the run.
"""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fbl_pin
from fbl_pin import ComputedTorque, InvalidArgument, Quintic, Results, Robot
from fbl_pin.cli import build_parser, main, prepare_argv
from fbl_pin.cli.simulate import envelope_warning
from fbl_pin.learning import collect_plant_data, nctc_data, nfl_data, train_nctc, train_nfl
from fbl_pin.learning.experiment import MAX_TRAINING_SAMPLES
from fbl_pin.neural import load_model
from fbl_pin.sim.setup import MAX_HISTORY_BYTES, MAX_SAMPLES, MAX_SUBSTEPS, check_run_size
from fbl_pin.viz import export_html

#: Most memory a refusal may allocate [bytes]: a refusal comes before any allocation of the
#: run (no timing is asserted: these machines are noisy; memory is the reliable witness).
SMALL = 50 * 1024**2


@contextmanager
def quick_and_small() -> Iterator[None]:
    """Assert that the block allocates under :data:`SMALL` bytes (Python's tracemalloc)."""
    tracemalloc.start()
    try:
        yield
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak < SMALL, peak


def refused(call: Callable[[], Any], match: str) -> None:
    """``call()`` raises InvalidArgument matching ``match``, quickly and without allocating."""
    with quick_and_small(), pytest.raises(InvalidArgument, match=match):
        call()


def cli_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The error ``fbl-pin ARGV`` prints; it must exit with 2, quickly and without allocating."""
    with quick_and_small():
        status = main(argv)
    captured = capsys.readouterr()
    assert status == 2, captured
    assert captured.err.startswith("fbl-pin: error: "), captured.err
    return captured.err


# -- 1. Resources without limits --------------------------------------------------------------
def test_the_limits_are_stated() -> None:
    assert MAX_SAMPLES == 10_000_000 and MAX_SUBSTEPS == 10_000
    assert MAX_HISTORY_BYTES == 2 * 1024**3
    assert MAX_TRAINING_SAMPLES * 10 + 1000 + 2 <= MAX_SAMPLES  # the recipes' stride fits


def test_simulate_refuses_a_nanosecond_sample_time(
    two_link: Robot, thesis_quintic: Quintic
) -> None:
    ctc = ComputedTorque(two_link)
    refused(
        lambda: fbl_pin.simulate(two_link, ctc, thesis_quintic, dt=1e-9),
        r"2,000,000,000 samples; a run holds at most 10,000,000.*raise dt",
    )


def test_simulate_refuses_a_million_seconds(two_link: Robot, thesis_quintic: Quintic) -> None:
    ctc = ComputedTorque(two_link)
    refused(
        lambda: fbl_pin.simulate(two_link, ctc, thesis_quintic, duration=1e6),
        r"1,000,000,000 samples.*shorten the duration",
    )


def test_simulate_refuses_an_overflowing_sample_count(
    two_link: Robot, thesis_quintic: Quintic
) -> None:
    ctc = ComputedTorque(two_link)
    refused(
        lambda: fbl_pin.simulate(two_link, ctc, thesis_quintic, duration=1e300, dt=1e-300),
        "a run holds at most",
    )


def test_simulate_refuses_a_billion_substeps(two_link: Robot, thesis_quintic: Quintic) -> None:
    ctc = ComputedTorque(two_link)
    refused(
        lambda: fbl_pin.simulate(two_link, ctc, thesis_quintic, substeps=10**9),
        r"substeps = 1,000,000,000 .* limit of 10,000",
    )


def test_simulate_compiled_refuses_before_compiling(
    two_link: Robot, thesis_quintic: Quintic
) -> None:
    ctc = ComputedTorque(two_link)
    refused(
        lambda: fbl_pin.simulate_compiled(two_link, ctc, thesis_quintic, dt=1e-9),
        "a run holds at most",
    )


def test_simulate_refuses_histories_too_large_for_the_memory(ur5: Robot) -> None:
    # 9e6 samples (below MAX_SAMPLES) of the six-joint arm: about 3 GB of histories.
    ctc = ComputedTorque(ur5)
    reference = Quintic(np.zeros(6), np.full(6, 0.1), 9000.0)
    refused(
        lambda: fbl_pin.simulate(ur5, ctc, reference),
        r"for 6 joints would take about 3\.1 GB; a run may take at most 2\.1 GB",
    )


def test_the_memory_estimate_counts_the_continuous_reference() -> None:
    assert check_run_size(2.0, 1e-3, 10_000, 2, 2) == 2000  # sampled: small
    with pytest.raises(InvalidArgument, match="10,000 substeps, continuous evaluation"):
        check_run_size(3.0, 1e-3, 10_000, 2, 2, evaluation="continuous")  # 2.9 GB


def test_training_refuses_a_billion_samples(two_link: Robot) -> None:
    refused(lambda: train_nctc(two_link, samples=10**9), "exceeds the limit of 500,000")
    refused(lambda: train_nfl(two_link, samples=10**9), "exceeds the limit of 500,000")
    refused(lambda: nctc_data(two_link, samples=10**9), "training samples per experiment")
    refused(lambda: nfl_data(two_link, samples=10**9), "training samples per experiment")


def test_training_refuses_a_stride_too_long_for_one_run(two_link: Robot) -> None:
    reference = Quintic([0.0, 0.0], [1.0, 1.0], 1.0)
    refused(
        lambda: collect_plant_data(two_link, reference, 400_000, stride=100),
        r"40,000,002 sample periods; one run holds at most 10,000,000: lower samples or stride",
    )
    refused(lambda: nctc_data(two_link, samples=400_000, stride=1000), "lower samples or stride")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--dt", "1e-9"], "2,000,000,000 samples"),
        (["simulate", "--duration", "1e6"], "1,000,000,000 samples"),
        (["simulate", "--substeps", "1e9"], "limit of 10,000"),
        (["simulate", "--controller", "fl", "--dt", "1e-9"], "a run holds at most"),
        (["train", "--samples", "1e9", "--out", "net.npz"], "--samples 1,000,000,000 exceeds"),
    ],
)
def test_cli_refuses_runs_too_large(
    argv: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert message in cli_error(argv, capsys)
    assert not list(tmp_path.iterdir())


# -- 2. Contradictory or unused options --------------------------------------------------------
@pytest.mark.parametrize(
    ("argv", "options"),
    [
        (
            ["--natural-frequency", "5", "--kp", "100", "--kv", "20"],
            ["--natural-frequency", "--kp"],
        ),
        (["--damping", "0.7", "--kp", "100", "--kv", "20"], ["--damping", "--kp/--kv"]),
        (["--frame", "link2"], ["--frame", "--controller ctc"]),
        (["--frame", "no_such_frame"], ["--frame", "--controller ctc"]),
        (["--controller", "fl", "--frame", "x"], ["--frame", "--controller fl"]),
        (["--controller", "pd", "--compiled"], ["--compiled", "--controller pd"]),
        (["--controller", "pd-gravity", "--no-compiled"], ["--no-compiled", "--controller"]),
        (["--controller", "nctc", "--compiled"], ["--compiled", "--controller nctc"]),
        (["--integrator", "rk45", "--substeps", "4"], ["--substeps", "--integrator rk45"]),
        (["--no-compiled", "--engine", "compiled"], ["--no-compiled", "--engine compiled"]),
        (["--centre", "0.5,0.5"], ["--centre", "--trajectory quintic"]),
        (["--radius", "0.3"], ["--radius", "--trajectory quintic"]),
        (["--amplitude", "0.2"], ["--amplitude", "--trajectory quintic"]),
        (["--trajectory", "cubic", "--frequency", "2"], ["--frequency", "--trajectory cubic"]),
        (["--trajectory", "sinusoid", "--goal", "1"], ["--goal", "--trajectory sinusoid"]),
        (["--trajectory", "circle", "--goal", "1"], ["--goal", "--trajectory circle"]),
        (["--trajectory", "circle", "--amplitude", "1"], ["--amplitude", "--trajectory circle"]),
        (["--trajectory", "sinusoid", "--radius", "1"], ["--radius", "--trajectory sinusoid"]),
        (["--mass-change-time", "1"], ["--mass-change-time", "--mass-change"]),
        (["--payload-frame", "link2"], ["--payload-frame", "--payload"]),
        (["--payload-time", "0.5"], ["--payload-time", "--payload"]),
        (["--seed", "3"], ["--seed", "--velocity-noise"]),
        (["--seed", "3", "--velocity-noise", "0"], ["--seed", "--velocity-noise"]),
        (["--velocity-noise", "0.01"], ["--velocity-noise", "--seed"]),
        (["--network", "net.npz"], ["--network", "--controller ctc"]),
        (["--controller", "pd", "--estimate-masses", "2,1"], ["--estimate-masses", "pd"]),
    ],
)
def test_simulate_refuses_options_that_cannot_go_together(
    argv: list[str], options: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    error = cli_error(["simulate", *argv], capsys)
    for option in options:
        assert option in error, (option, error)


def test_train_refuses_backprop_for_nfl(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    argv = ["train", "--role", "nfl", "--method", "backprop", "--out", str(tmp_path / "n.npz")]
    error = cli_error(argv, capsys)
    assert "--method backprop" in error and "--role nfl" in error


def test_robustness_refuses_quick_without_a_neural_controller(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = ["robustness", "--controllers", "pd,ctc", "--quick", "--out", str(tmp_path)]
    error = cli_error(argv, capsys)
    assert "--quick" in error and "--controllers pd,ctc" in error


def test_the_documented_defaults_still_apply(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--duration", "0.5"]) == 0  # 10 rad/s, damping 1, goal 1
    default = capsys.readouterr().out
    argv = ["--natural-frequency", "10", "--damping", "1", "--goal", "1", "--substeps", "1"]
    assert main(["simulate", "--duration", "0.5", *argv]) == 0
    assert capsys.readouterr().out == default


# -- 3. Negative number lists ------------------------------------------------------------------
def test_a_negative_list_needs_no_equals_sign(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--duration", "0.5", "--goal", "-0.5,1.5"]) == 0
    spaced = capsys.readouterr().out
    assert main(["simulate", "--duration", "0.5", "--goal=-0.5,1.5"]) == 0
    assert capsys.readouterr().out == spaced
    assert main(["simulate", "--duration", "0.5", "--goal", "0.5,1.5"]) == 0
    assert capsys.readouterr().out != spaced  # the sign was read


@pytest.mark.parametrize(
    ("argv", "attribute", "value"),
    [
        (["--goal", "-0.5,1.5"], "goal", [-0.5, 1.5]),
        (["--goal", "-1"], "goal", [-1.0]),
        (["--go", "-1e-3,2"], "goal", [-1e-3, 2.0]),  # an abbreviation, as argparse allows
        (["--start", "-.5, -1"], "start", [-0.5, -1.0]),
        (["--q0", "-0.1,0.2,"], "q0", [-0.1, 0.2]),
        (["--kp", "-1", "--kv", "-2"], "kv", [-2.0]),
        (["--radius", "-1e-2"], "radius", -1e-2),
        (["--torque-limit", "-inf"], "torque_limit", [-np.inf]),
        (["--frame", "-tool"], "frame", None),  # not a number: left to argparse
    ],
)
def test_negative_values_reach_their_option(argv: list[str], attribute: str, value: Any) -> None:
    parser = build_parser()
    if value is None:
        with pytest.raises(SystemExit):
            parser.parse_args(prepare_argv(parser, ["simulate", *argv]))
        return
    args = parser.parse_args(prepare_argv(parser, ["simulate", *argv]))
    assert getattr(args, attribute) == value


def test_arguments_after_a_double_dash_are_left_alone() -> None:
    parser = build_parser()
    assert prepare_argv(parser, ["simulate", "--", "--goal", "-1"]) == [
        "simulate",
        "--",
        "--goal",
        "-1",
    ]


# -- 4. Output paths ---------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["simulate", "robustness", "reproduce"])
def test_an_output_folder_that_is_a_file_is_refused_first(
    command: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    existing = tmp_path / "taken"
    existing.write_text("mine")
    error = cli_error([command, "--out", str(existing)], capsys)
    assert f"--out {existing} is an existing file" in error
    assert existing.read_text() == "mine"
    error = cli_error([command, "--out", str(existing / "below")], capsys)
    assert f"{existing} is a file" in error


def test_simulate_refuses_an_output_file_name_taken_by_a_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "metrics.json").mkdir()
    assert "metrics.json is a folder" in cli_error(["simulate", "--out", str(tmp_path)], capsys)


def test_train_refuses_a_folder_as_its_output(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    error = cli_error(["train", "--samples", "400", "--out", str(tmp_path)], capsys)
    assert f"--out {tmp_path} is a folder" in error and "nctc.npz" in error
    blocker = tmp_path / "file"
    blocker.write_text("")
    error = cli_error(["train", "--out", str(blocker / "net.npz")], capsys)
    assert f"{blocker} is a file" in error


def test_simulate_creates_a_missing_output_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "new" / "run"
    assert main(["simulate", "--duration", "0.2", "--out", str(out)]) == 0
    assert (out / "metrics.json").is_file()
    capsys.readouterr()


# -- 5. The training envelope ------------------------------------------------------------------
def _results(info: dict[str, Any]) -> Results:
    histories = {
        name: np.zeros((3, 1))
        for name in ("q", "v", "tau", "y", "y_desired", "dy_desired", "ddy_desired")
    }
    return Results(time=np.linspace(0.0, 1.0, 3), **histories, info=info)


def test_simulate_warns_when_the_network_left_its_envelope(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        ComputedTorque, "run_report", lambda self: {"out_of_envelope_fraction": 0.123}
    )
    assert main(["simulate", "--duration", "0.2"]) == 0
    assert (
        "fbl-pin: warning: the network's inputs left its training envelope in 12.3 % of the "
        "samples" in capsys.readouterr().err
    )


def test_no_warning_inside_the_envelope(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        ComputedTorque, "run_report", lambda self: {"out_of_envelope_fraction": 0.0}
    )
    assert main(["simulate", "--duration", "0.2"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_envelope_warning_reads_only_a_positive_fraction() -> None:
    assert envelope_warning(_results({})) is None
    assert envelope_warning(_results({"out_of_envelope_fraction": None})) is None
    assert envelope_warning(_results({"out_of_envelope_fraction": True})) is None
    warning = envelope_warning(_results({"out_of_envelope_fraction": 1.0}))
    assert warning is not None and "100.0 %" in warning


def test_train_covers_an_operating_envelope(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "new" / "net.npz"  # the missing folder is created
    argv = ["train", "--samples", "400", "--iterations", "3", "--no-progress", "--out", str(out)]
    envelope = ["--envelope-q", "-0.5,1.5", "--envelope-dq", "-2,2", "--envelope-ddq", "-5,5,-4,4"]
    assert main([*argv, *envelope]) == 0
    assert "wrote" in capsys.readouterr().out
    model = load_model(out, expected_robot="two_link", expected_role="nctc")
    box = model.training_info["envelope"]["box"]
    assert box == {
        "q": [[-0.5, -0.5], [1.5, 1.5]],
        "dq": [[-2.0, -2.0], [2.0, 2.0]],
        "ddq": [[-5.0, -4.0], [5.0, 4.0]],
    }


@pytest.mark.parametrize(
    ("argv", "options"),
    [
        # an incomplete envelope, or one for a role that has none
        (["--envelope-q", "-0.5,1.5"], ["--envelope-q", "--envelope-dq and --envelope-ddq"]),
        (["--role", "nfl", "--envelope-dq", "-2,2"], ["--envelope-dq", "--role nfl"]),
        # an input selection where none applies
        (["--role", "nfl", "--inputs", "all"], ["--inputs all", "--role nfl"]),
        (["--recipe", "thesis", "--inputs", "all"], ["--inputs all", "--recipe thesis"]),
    ],
)
def test_train_refuses_options_where_they_do_not_apply(
    argv: list[str], options: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    error = cli_error(["train", *argv, "--out", str(tmp_path / "net.npz")], capsys)
    for option in options:
        assert option in error, (option, error)


def test_a_folder_where_a_file_goes_and_a_file_where_a_folder_goes(tmp_path, capsys):
    # --html DIR used to give IsADirectoryError, codegen --out FILE FileExistsError:
    # the library's writers (atomic_write, output_folder) refuse both with its own error.
    run = tmp_path / "run"
    assert main(["simulate", "--duration", "0.01", "--out", str(run)]) == 0
    page = tmp_path / "page.html"
    page.mkdir()
    assert main(["animate", str(run), "--html", str(page)]) == 2
    assert f"{page} is a folder" in capsys.readouterr().err
    assert main(["codegen", "--out", str(run / "metrics.json")]) == 2
    err = capsys.readouterr().err
    assert "is a file, not a folder" in err and "Traceback" not in err
    with pytest.raises(InvalidArgument, match="is a folder"):
        export_html(fbl_pin.load_robot("two_link"), np.array([0.0, 0.1]), np.zeros((2, 2)), page)
