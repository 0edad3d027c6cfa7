"""Training envelopes of the neural controllers (issue: hostile input).

A network knows the range of its training inputs (its min-max input scaling); the neural
controllers count the samples whose inputs leave it by more than 5 % of each input's range
and report them in ``Results.info``. ``train_nctc(envelope=...)`` builds the excitation to
cover a requested box of (q, q̇, q̈) and records the coverage.

Two networks are trained once (session fixtures, ~13 s and ~18 s on one core): the library
default and one whose envelope covers the issue's sinusoid (and the thesis quintic). The
tracking error "after the start-up transient" is max |e| over t > 1.5 s: from rest onto
the sinusoid (q̇_d(0) = 2.5 rad/s) the error of exact computed torque decays as
2.5 t e^(−10 t) rad (K_p = 100, K_v = 20), 1e-6 rad at 1.5 s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from fbl_pin import Quintic, Robot, Sinusoid, simulate
from fbl_pin.controllers import (
    ComputedTorque,
    Controller,
    NeuralComputedTorque,
    NeuroFeedbackLinearization,
    OnlineNeuralComputedTorque,
)
from fbl_pin.exceptions import InvalidArgument
from fbl_pin.learning import QuinticMoves, nctc_data, train_nctc, train_nfl
from fbl_pin.learning.envelope import OperatingEnvelope, envelope_excitation
from fbl_pin.neural import NeuralModel
from fbl_pin.neural.model import ENVELOPE_MARGIN, EnvelopeMonitor
from fbl_pin.results import Results

#: The issue's sinusoid: 0.8 rad at 0.5 Hz on both joints (peaks 2.51 rad/s, 7.90 rad/s²).
SINUSOID = Sinusoid([0.0, 0.0], [0.8, 0.8], [0.5, 0.5], duration=4.0)
THESIS_QUINTIC = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
#: End of the start-up transient [s] (module docstring).
SETTLED = 1.5


@pytest.fixture(scope="session")
def default_nctc(two_link: Robot) -> NeuralModel:
    return train_nctc(two_link, seed=0)[0]


@pytest.fixture(scope="session")
def envelope_nctc(two_link: Robot) -> NeuralModel:
    envelope = OperatingEnvelope.covering([THESIS_QUINTIC, SINUSOID])
    return train_nctc(two_link, seed=0, envelope=envelope)[0]


def settled_error(results: Results) -> float:
    """max |e| over both joints for t > SETTLED [rad]."""
    error = np.abs(results.q - results.y_desired)[results.time > SETTLED]
    return float(error.max())


def on_reference(plant: Robot, controller: Controller) -> Results:
    """The sinusoid started on the reference (q0, v0 = q_d(0), q̇_d(0)): no transient."""
    start = SINUSOID.sample(0.0)
    return simulate(plant, controller, SINUSOID, q0=start.position, v0=start.velocity)


# -- the run-time check ---------------------------------------------------------------------
def test_monitor_counts_the_samples_beyond_the_margin_across_blocks() -> None:
    low, high = np.array([0.0, -1.0, 10.0]), np.array([1.0, 1.0, 10.0])  # last: constant
    monitor = EnvelopeMonitor(low, high, ["a", "b", "c"], margin=0.1, block_size=7)
    lower, upper = monitor.bounds
    np.testing.assert_allclose(lower, [-0.1, -1.2, 10.0])
    np.testing.assert_allclose(upper, [1.1, 1.2, 10.0])
    rng = np.random.default_rng(3)
    samples = rng.uniform([-0.3, -1.5, 10.0], [1.3, 1.5, 10.0], (50, 3))
    samples[5, 2] = 10.5  # a constant input has no margin: any other value is outside
    samples[9] = [1.1, 1.2, 10.0]  # exactly on the thresholds: inside
    samples[20, 1] = np.nan  # NaN is never inside
    for k, x in enumerate(samples):  # both ways of recording, across block boundaries
        if k % 2:
            monitor.record(x)
        else:
            monitor.slot()[:] = x
    outside = ~((samples >= lower) & (samples <= upper))
    report = monitor.report()
    rows = np.flatnonzero(outside.any(axis=1))
    assert report["out_of_envelope_samples"] == rows.size
    assert report["envelope_samples"] == 50
    assert report["out_of_envelope_fraction"] == pytest.approx(rows.size / 50)
    assert report["out_of_envelope_first_sample"] == rows[0]
    assert report["out_of_envelope_last_sample"] == rows[-1]
    assert report["out_of_envelope_inputs"] == ["a", "b", "c"]
    by_input = report["out_of_envelope_by_input"]
    assert [by_input[name]["samples"] for name in "abc"] == outside.sum(axis=0).tolist()
    assert by_input["c"]["run_max"] == 10.5 and by_input["c"]["training_high"] == 10.0
    assert by_input["b"]["run_min"] == pytest.approx(np.nanmin(samples[:, 1]))  # NaN ignored
    assert report["envelope_margin"] == 0.1
    json.dumps(report, allow_nan=False)  # strict JSON for metrics.json
    monitor.reset()
    empty = monitor.report()
    assert empty["out_of_envelope_fraction"] == 0.0 and empty["envelope_samples"] == 0
    assert empty["out_of_envelope_first_sample"] is None and empty["out_of_envelope_inputs"] == []
    with pytest.raises(InvalidArgument, match="margin"):
        EnvelopeMonitor(low, high, ["a", "b", "c"], margin=-0.1)
    with pytest.raises(InvalidArgument, match="names"):
        EnvelopeMonitor(low, high, ["a", "b"])


def test_default_nctc_is_silent_on_the_quintic_and_flags_the_sinusoid(
    two_link: Robot, default_nctc: NeuralModel
) -> None:
    controller = NeuralComputedTorque(default_nctc)
    assert controller.envelope.margin == ENVELOPE_MARGIN == 0.05
    quintic = simulate(two_link, controller, THESIS_QUINTIC)
    # measured 3.2e-4 / 4.3e-4 rad (seed 0; over seeds 0-7, 1.5e-4 to 1.6e-3: README),
    # every sample inside the training ranges
    assert float(np.max(quintic.metrics.max_abs_error)) <= 1e-3
    assert quintic.info["out_of_envelope_fraction"] == 0.0
    assert quintic.info["out_of_envelope_samples"] == 0
    assert quintic.info["envelope_samples"] == 2001  # one per sample, t = 0 .. 2 s
    # The run, from rest: measured fraction 0.487. The data's joint-2 range is
    # q2 ∈ [-0.65, 1.63] rad, q̇2 ∈ [-1.67, 2.31] rad/s: the sinusoid's q2 = -0.8 rad and
    # q̇2 = ±2.5 rad/s leave it, and so do the commanded accelerations of the start-up
    # transient (u(0) = K_v q̇_d(0) = 50 rad/s²).
    sinusoid = simulate(two_link, controller, SINUSOID)
    assert sinusoid.info["out_of_envelope_fraction"] > 0.1
    assert {"q2", "dq2"} <= set(sinusoid.info["out_of_envelope_inputs"])
    dq2 = sinusoid.info["out_of_envelope_by_input"]["dq2"]
    assert dq2["run_min"] < -2.4 and dq2["training_low"] > -1.8
    # started on the reference (no transient) the state itself leaves: measured 0.429
    steady = on_reference(two_link, controller)
    assert steady.info["out_of_envelope_fraction"] > 0.1
    assert steady.info["out_of_envelope_inputs"] == ["q2", "dq2", "ddq2"]
    # ... and the tracking is poor: measured 1.33e-2 rad after the transient (CTC: 7.6e-4,
    # the 1 ms zero-order-hold error, proportional to dt), 30x the quintic's
    assert settled_error(sinusoid) > 5e-3
    json.dumps(sinusoid.info, allow_nan=False)


def test_envelope_trained_nctc_covers_and_tracks_the_sinusoid(
    two_link: Robot, default_nctc: NeuralModel, envelope_nctc: NeuralModel
) -> None:
    envelope = envelope_nctc.training_info["envelope"]
    assert envelope["min_coverage"] == 1.0 and envelope["uncovered"] == []
    np.testing.assert_allclose(envelope["box"]["q"], [[-0.89, -0.89], [1.09, 1.09]])  # ±5 %
    assert envelope["inputs"]["dq2"]["high"] == pytest.approx(0.8 * np.pi * 1.1)
    assert envelope_nctc.training_info["data"]["excitation"] == "envelope"
    controller = NeuralComputedTorque(envelope_nctc)
    quintic = simulate(two_link, controller, THESIS_QUINTIC)
    assert quintic.info["out_of_envelope_fraction"] == 0.0
    sinusoid = on_reference(two_link, controller)
    assert sinusoid.info["out_of_envelope_fraction"] == 0.0
    quintic_error = float(np.max(quintic.metrics.max_abs_error))
    sinusoid_error = settled_error(sinusoid)
    # measured: quintic 9.8e-4 / 1.36e-3 rad, sinusoid 1.44e-3 / 2.18e-3 rad (ratio 1.6);
    # the default network: 1.33e-2 rad on the sinusoid. Note the floor: exact CTC sampled at
    # 1 ms has 1.1e-4 rad on the quintic and 7.6e-4 rad on the sinusoid.
    assert sinusoid_error <= 3.0 * quintic_error, (sinusoid_error, quintic_error)
    default = simulate(two_link, NeuralComputedTorque(default_nctc), SINUSOID)
    assert sinusoid_error < settled_error(default) / 3.0
    # From rest, only the start-up transient leaves the envelope, through the commanded
    # accelerations (u(0) = 50 rad/s²): measured fraction 0.024, samples 0 .. 94 (94 ms).
    from_rest = simulate(two_link, controller, SINUSOID)
    assert 0.0 < from_rest.info["out_of_envelope_fraction"] < 0.05
    assert set(from_rest.info["out_of_envelope_inputs"]) <= {"ddq1", "ddq2"}
    assert from_rest.info["out_of_envelope_first_sample"] == 0
    assert from_rest.info["out_of_envelope_last_sample"] * 1e-3 < 0.2
    assert settled_error(from_rest) == pytest.approx(sinusoid_error, rel=0.05)
    # exact CTC for reference: ZOH floor 7.6e-4 rad
    ctc = on_reference(two_link, ComputedTorque(two_link))
    assert settled_error(ctc) < sinusoid_error


# -- the envelope and its excitation ----------------------------------------------------------
def test_operating_envelope_from_bounds_and_from_trajectories() -> None:
    box = OperatingEnvelope.covering(SINUSOID, margin=0.0)
    np.testing.assert_allclose(box.q, [[-0.8, -0.8], [0.8, 0.8]], atol=1e-6)
    np.testing.assert_allclose(box.max_velocity, 0.8 * np.pi, rtol=1e-9)  # peak at t = 0
    np.testing.assert_allclose(box.max_acceleration, 0.8 * np.pi**2, rtol=1e-6)
    assert box.names == ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2")
    wide = box.widened(0.05)
    np.testing.assert_allclose(wide.q[1], 0.8 + 0.05 * 1.6, atol=1e-6)
    explicit = OperatingEnvelope(q=(-0.9, [1.1, 1.0]), dq=(-3.0, 3.0), ddq=(-9.0, 9.0))
    assert explicit.n_joints == 2
    np.testing.assert_array_equal(explicit.high, [1.1, 1.0, 3.0, 3.0, 9.0, 9.0])
    assert OperatingEnvelope.from_dict(explicit.to_dict()).to_dict() == explicit.to_dict()
    json.dumps(explicit.to_dict(), allow_nan=False)
    data = np.array([[-1.0, 0.0, -3.0, 0.0, -9.0, -9.0], [1.2, 0.5, 3.0, 1.5, 9.0, 9.0]])
    coverage = explicit.coverage(data)
    assert coverage["inputs"]["q1"]["coverage"] == 1.0
    assert coverage["inputs"]["q2"]["coverage"] == pytest.approx(0.5 / 1.9)
    assert coverage["inputs"]["dq2"]["coverage"] == pytest.approx(1.5 / 6.0)
    assert coverage["uncovered"] == ["q2", "dq2"]
    assert coverage["min_coverage"] == pytest.approx(0.25)
    for bad, match in (
        (lambda: OperatingEnvelope((1.0, 0.0), (-1, 1), (-1, 1), n_joints=2), "high"),
        (lambda: OperatingEnvelope((0.0, 1.0), (-1, 1), (-1, 1)), "n_joints"),
        (lambda: OperatingEnvelope(([0, 0], [1, 1]), ([-1] * 3, 1), (-1, 1)), "joint counts"),
        (lambda: OperatingEnvelope(0.5, (-1, 1), (-1, 1), n_joints=2), "pair"),  # type: ignore[arg-type]
        (lambda: OperatingEnvelope.covering([]), "Trajectory"),
    ):
        with pytest.raises(InvalidArgument, match=match):
            bad()


def test_excitation_takes_per_joint_bounds_and_fast_moves_reach_them() -> None:
    vmax, amax = np.array([1.0, 3.0]), np.array([4.0, 9.0])
    grid = np.arange(0.0, 60.0, 1e-3)
    for fast, reached in ((0.0, 0.0), (1.0, 0.97)):
        moves = QuinticMoves.random(
            2,
            seed=4,
            duration=60.0,
            max_velocity=vmax,
            max_acceleration=amax,
            fast_probability=fast,
        )
        peaks = moves.sample(grid)
        velocity = np.abs(peaks.velocity).max(axis=0)
        acceleration = np.abs(peaks.acceleration).max(axis=0)
        assert np.all(velocity <= vmax * (1 + 1e-9)) and np.all(acceleration <= amax * 1.001)
        assert np.all(np.maximum(velocity / vmax, acceleration / amax) >= reached)
    # the default draws no extra random number: the same seed gives the same moves as before
    plain = QuinticMoves.random(2, seed=4, duration=60.0)
    same = QuinticMoves.random(2, seed=4, duration=60.0, fast_probability=0.0)
    for a, b in zip(plain.knots, same.knots, strict=True):
        np.testing.assert_array_equal(a, b)
    box = OperatingEnvelope(q=(-0.5, 0.5), dq=(-2.0, 2.0), ddq=(-6.0, 6.0), n_joints=2)
    moves, multisine = envelope_excitation(box, seed=1, duration=30.0)
    assert np.all(np.concatenate(moves.goals) >= -0.55 - 1e-12)
    assert np.all(np.concatenate(moves.goals) <= 0.55 + 1e-12)
    np.testing.assert_allclose(multisine.offset, 0.0)
    with pytest.raises(InvalidArgument, match="fast_probability"):
        QuinticMoves.random(2, seed=0, duration=5.0, fast_probability=1.5)


def test_train_nctc_reports_the_coverage_of_given_data_and_checks_the_joints(
    two_link: Robot,
) -> None:
    data = nctc_data(two_link, seed=2, samples=600)
    wide = OperatingEnvelope(q=(-3.0, 3.0), dq=(-0.5, 0.5), ddq=(-1.0, 1.0), n_joints=2)
    model, _ = train_nctc(two_link, seed=2, iterations=2, data=data, envelope=wide)
    info = model.training_info["envelope"]
    assert info["uncovered"] == ["q1", "q2"]  # the default excitation spans < 2.3 rad of 6
    for joint in range(2):
        low, high = data.q[:, joint].min(), data.q[:, joint].max()
        entry = info["inputs"][f"q{joint + 1}"]
        assert (entry["data_low"], entry["data_high"]) == (low, high)
        assert entry["coverage"] == pytest.approx((high - low) / 6.0)
    assert info["inputs"]["dq1"]["coverage"] == 1.0
    json.dumps(model.training_info, allow_nan=False)  # saved with the model
    three = OperatingEnvelope(q=(-1.0, 1.0), dq=(-1.0, 1.0), ddq=(-1.0, 1.0), n_joints=3)
    with pytest.raises(InvalidArgument, match="3 joints"):
        train_nctc(two_link, envelope=three)
    with pytest.raises(InvalidArgument, match="envelope must be"):
        train_nctc(two_link, envelope=42)  # type: ignore[arg-type]


# -- NFL and online NCTC --------------------------------------------------------------------------
def test_nfl_and_online_nctc_report_their_envelope(
    two_link: Robot, default_nctc: NeuralModel
) -> None:
    nfl_model = train_nfl(two_link, seed=0, samples=500, iterations=3)[0]
    controller = NeuroFeedbackLinearization(nfl_model)
    low, high = nfl_model.training_envelope
    assert controller.envelope.names == ("q1", "q2", "dq1", "dq2", "v1", "v2")
    assert nfl_model.input_scaler is not None and nfl_model.state_scaler is not None
    np.testing.assert_array_equal(low[4:], nfl_model.input_scaler.low)
    np.testing.assert_array_equal(high[:4], nfl_model.state_scaler.high)
    # what is checked is what the network is handed: [q, q̇, v], v = K_D ė + K_p e here
    q, dq = 0.5 * (low[:2] + high[:2]), 0.5 * (low[2:4] + high[2:4])
    v = 0.5 * (low[4:] + high[4:])
    controller.compute(q, dq, q + v / controller.gains.kp, dq, np.zeros(2))  # v inside
    assert controller.run_report()["out_of_envelope_samples"] == 0
    tau = controller.compute(np.full(2, 50.0), dq, np.full(2, 50.0), dq, np.zeros(2))
    assert np.all(np.isfinite(tau))  # q far outside, v = 0 (inside)
    report = controller.run_report()
    assert report["out_of_envelope_samples"] == 1 and report["envelope_samples"] == 2
    assert report["out_of_envelope_inputs"] == ["q1", "q2"]
    assert report["out_of_envelope_first_sample"] == 1
    controller.reset()
    assert controller.run_report()["envelope_samples"] == 0
    # the online controller checks the offline network's inputs, and its reset clears them
    online = OnlineNeuralComputedTorque(default_nctc)
    first = simulate(two_link, online, SINUSOID)
    second = simulate(two_link, online, SINUSOID)
    assert first.info["out_of_envelope_fraction"] > 0.1  # the default network's ranges
    assert second.info["envelope_samples"] == first.info["envelope_samples"] == 4001
    assert second.info["out_of_envelope_samples"] == first.info["out_of_envelope_samples"]
    with pytest.raises(InvalidArgument, match="margin"):
        NeuralComputedTorque(default_nctc, envelope_margin=-1.0)
