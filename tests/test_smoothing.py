"""Measured-data experiments on encoders and delayed drives: smoothing and torque pairing.

An encoder of r rad per count makes second differences of the recorded positions noisy by
about r / dt² (15 rad/s² for the small arm's 1.53e-5 rad at 1 ms); a computation delay
makes each recorded command drive the arm one sample later than it was computed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fbl_pin as fp
from fbl_pin.learning import collect_plant_data, differentiate, nctc_data
from fbl_pin.learning.excitation import QuinticMoves
from fbl_pin.learning.smoothing import (
    ENCODER_SMOOTHING_WINDOW,
    check_smoothing_window,
    smooth_positions,
)

RESOLUTION = 2 * math.pi / (4096 * 100)  # the small arm's encoder through its 100:1 gear
DT = 1e-3


def test_a_cubic_motion_passes_unchanged_to_the_ends():
    t = np.arange(500) * DT
    q = np.column_stack([1 - 2 * t + 3 * t**2 - 4 * t**3, 0.5 * t**3])
    smoothed = smooth_positions(q, 41)
    # a least-squares cubic through samples of a cubic is that cubic: only rounding of
    # the weights (each O(1), 41 of them) remains, centred windows and end fits alike
    np.testing.assert_allclose(smoothed, q, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(smooth_positions(q, 1), q)


def test_smoothing_brings_encoder_accelerations_below_a_tenth_of_the_motion():
    # the NCTC excitation's moves, read in whole encoder counts
    moves = QuinticMoves.random(
        2, seed=0, duration=20.0, low=-0.6, high=1.6, max_velocity=2.5, max_acceleration=8.0
    )
    q = moves.sample(np.arange(20_001) * DT).position
    counts = np.round(q / RESOLUTION) * RESOLUTION
    _, _, exact = differentiate(q, DT)
    motion = np.sqrt(np.mean(exact**2))  # 1.1 rad/s² RMS

    def error(positions: np.ndarray) -> float:
        return float(np.sqrt(np.mean((differentiate(positions, DT)[2] - exact) ** 2)))

    # unsmoothed: the counts' second differences, of the order of r / dt² (measured 4.1)
    assert error(counts) > 2 * motion
    # the library's window: quantisation averaged out, the cubic's bias still small
    # (measured 0.067 rad/s², of which 0.060 is bias from the moves' higher derivatives)
    assert error(smooth_positions(counts, ENCODER_SMOOTHING_WINDOW)) < 0.1 * motion
    assert error(smooth_positions(q, ENCODER_SMOOTHING_WINDOW)) < 0.1 * motion


@pytest.mark.parametrize("window", [0, 2, 3, 40, True, 5.0, "41"])
def test_bad_windows_are_refused_with_what_is_expected(window):
    with pytest.raises(fp.InvalidArgument, match="smoothing_window must be"):
        check_smoothing_window(window)


def test_bad_positions_are_refused():
    with pytest.raises(fp.InvalidArgument, match=r"must not exceed the 10 recorded positions"):
        smooth_positions(np.zeros((10, 2)), 11)
    with pytest.raises(fp.InvalidArgument, match="finite"):
        smooth_positions(np.full((20, 2), np.nan), 11)
    with pytest.raises(fp.InvalidArgument, match=r"shape \(L, n\)"):
        smooth_positions(np.zeros(20), 11)
    with pytest.raises(fp.InvalidArgument, match=r"q must be an \(L, n\) array"):
        smooth_positions([["a", "b"]] * 20, 11)


def test_the_experiment_checks_its_options_before_it_runs(two_link, monkeypatch):
    def no_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("the experiment ran before its options were checked")

    monkeypatch.setattr(fp.learning.experiment, "simulate", no_run)
    monkeypatch.setattr(fp.learning.experiment.QuinticMoves, "random", no_run)
    with pytest.raises(fp.InvalidArgument, match="smoothing_window must be an odd number"):
        nctc_data(two_link, samples=100, smoothing_window=20)
    with pytest.raises(fp.InvalidArgument, match="torque_delay must be an integer >= 0"):
        nctc_data(two_link, samples=100, torque_delay=-1)
    with pytest.raises(fp.InvalidArgument, match="torque_delay must be an integer >= 0"):
        collect_plant_data(two_link, fp.Quintic([0, 0], [1, 1], 1.0), 100, torque_delay=-1)
    with pytest.raises(fp.InvalidArgument, match="20,000,000 for the smoothing"):
        collect_plant_data(
            two_link, fp.Quintic([0, 0], [1, 1], 1.0), 100, smoothing_window=20_000_001
        )


def test_smoothed_data_are_exact_to_their_ends(two_link):
    # On the exact plant with no encoder, smoothing must not spoil any row: each kept
    # position has its centred window (the experiment runs window // 2 samples more at
    # each end). An end fit instead cannot follow the start from rest: it put 18 N m of
    # label error into the first rows at 201 samples before the margin existed.
    data = nctc_data(two_link, seed=5, samples=1000, stride=1, smoothing_window=41)
    assert data.info["smoothing_window"] == 41 and type(data.info["smoothing_window"]) is int
    model = np.array(
        [
            two_link.inverse_dynamics(q, v, a)
            for q, v, a in zip(data.q, data.dq, data.ddq, strict=True)
        ]
    )
    # what is left is the cubic's bias over 41 ms, largest in the first rows, where the
    # PD loop is still catching the reference after its start from rest: measured
    # 0.047 N m at worst (1e-4 N m in the last rows), against torques of ~100 N m
    assert np.abs(model - data.tau).max() < 0.1
    # an integer of numpy's is taken and stored as an int (the network file is JSON)
    data = nctc_data(two_link, samples=50, stride=1, smoothing_window=np.int64(5))
    assert type(data.info["smoothing_window"]) is int


def test_each_motion_is_paired_with_the_torque_that_drove_it_through_a_delay(two_link):
    delayed = fp.ComputationDelay(fp.PinocchioPlant(two_link))
    assert fp.sim.command_delay(delayed) == 1
    assert fp.sim.command_delay(fp.QuantisedEncoder(delayed, RESOLUTION)) == 1
    assert fp.sim.command_delay(fp.PinocchioPlant(two_link)) == 0
    with pytest.raises(fp.InvalidArgument, match=r"plant must be a fbl_pin\.Plant"):
        fp.sim.command_delay(two_link)  # type: ignore[arg-type]

    def residual(data: fp.learning.PlantData) -> np.ndarray:
        # Row 0 is left out: its estimate reaches back to q_0, across the start, where the
        # delayed drive applies the first command twice; the quarter weight the interval
        # estimate puts on each neighbour turns that kink into 0.2 N m in that row alone.
        model = np.array(
            [
                two_link.inverse_dynamics(q, v, a)
                for q, v, a in zip(data.q[1:], data.dq[1:], data.ddq[1:], strict=True)
            ]
        )
        return np.sqrt(np.mean((model - data.tau[1:]) ** 2, axis=0))

    paired = nctc_data(delayed, seed=5, samples=3000, stride=1)
    assert paired.info["torque_delay"] == 1
    # the command of the sample before: then the residual against Pinocchio's inverse
    # dynamics is the undelayed plant's, ~7e-4 N m RMS (second order in dt; the bound of
    # tests/test_neural_control.py's pairing test)
    assert np.all(residual(paired) < 2e-3)
    # with stride 1 the rows are consecutive samples: each torque is the previous command
    np.testing.assert_array_equal(paired.tau[1:], paired.pd_output[:-1])
    # ignoring the delay pairs each motion with the next command: off by τ_k − τ_{k−1},
    # whose RMS on this excitation is 0.40 / 0.26 N m (measured 0.40 / 0.26 N m)
    unpaired = nctc_data(delayed, seed=5, samples=3000, stride=1, torque_delay=0)
    assert np.all(residual(unpaired) > 0.1)
