"""Neural controllers (NCTC, NFL, online retraining) and their data, on the thesis's arm.

Networks are trained once per role in session fixtures (~12-18 s each with the library's
defaults: 10,000 samples, LM); every tracking test runs the thesis's evaluation: quintic
0 -> 1 rad on both joints in 2 s, 1 ms, zero-order hold, K_p = 100, K_v = 20.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from fbl_pin import Quintic, Robot, Sinusoid, load_robot, make_controller, simulate
from fbl_pin.cli.train import add_command as add_train_command
from fbl_pin.cli.train import run as run_train
from fbl_pin.controllers import (
    ComputedTorque,
    Controller,
    FeedbackLinearization,
    NeuralComputedTorque,
    NeuroFeedbackLinearization,
    OnlineNeuralComputedTorque,
)
from fbl_pin.exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from fbl_pin.learning import (
    back_and_forth,
    collect_plant_data,
    differentiate,
    nctc_data,
    nfl_data,
    train_nctc,
    train_nfl,
)
from fbl_pin.neural import (
    AffineNeuralModel,
    NeuralModel,
    load_affine_model,
    load_model,
    nctc_input_indices,
    save_affine_model,
    save_model,
)
from fbl_pin.sim import MassChange

NEW_MASSES = [2.5, 1.0]  # thesis §5.1: m1 2 -> 2.5 kg, m2 3 -> 1 kg


@pytest.fixture(scope="session")
def nctc(two_link: Robot) -> NeuralModel:
    return train_nctc(two_link, seed=0)[0]


@pytest.fixture(scope="session")
def nctc_changed(two_link: Robot) -> NeuralModel:
    return train_nctc(two_link.with_masses(NEW_MASSES), seed=0)[0]


@pytest.fixture(scope="session")
def nfl(two_link: Robot) -> AffineNeuralModel:
    return train_nfl(two_link, seed=0)[0]


def max_error(plant: Robot, controller: Controller, trajectory: object) -> np.ndarray:
    return np.array(simulate(plant, controller, trajectory).metrics.max_abs_error)  # type: ignore[arg-type]


# -- data ---------------------------------------------------------------------------------------
def test_differences_pair_each_torque_with_the_acceleration_it_produced(two_link):
    data = nctc_data(two_link, seed=5, samples=3000, stride=1)
    model_torque = np.array(
        [
            two_link.inverse_dynamics(q, v, a)
            for q, v, a in zip(data.q, data.dq, data.ddq, strict=True)
        ]
    )
    residual = np.sqrt(np.mean((model_torque - data.tau) ** 2, axis=0))
    # The midpoint pairing is second-order in dt: measured ~5e-4 N m RMS against torques of
    # ~100 N m. Pairing the centred second difference at t_k with τ_k instead carries the
    # bias (τ_k − τ_{k−1})/2, 0.1-0.2 N m RMS on this excitation: 2e-3 separates the two.
    assert np.all(residual < 2e-3), residual


def test_train_nctc_chooses_what_each_joint_network_sees(two_link):
    data = nctc_data(two_link, seed=0, samples=300)
    thesis, _ = train_nctc(two_link, seed=0, iterations=2, data=data)
    every, _ = train_nctc(two_link, seed=0, iterations=2, data=data, inputs="all")
    # the thesis's selection (eq. 3.21-3.22): joint 2's network does not see q̇_2 (index 3)
    assert thesis.input_indices == ((0, 1, 2, 3, 4, 5), (0, 1, 2, 4, 5))
    # "all": for friction in q̇_2 (fbl_pin.studies.compare trains its drive networks so)
    assert every.input_indices == nctc_input_indices(2, "all") == ((0, 1, 2, 3, 4, 5),) * 2
    with pytest.raises(InvalidArgument, match=r"inputs must be one of \['thesis', 'all'\]"):
        train_nctc(two_link, data=data, inputs="some")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgument, match="recipe='thesis' fixes the inputs"):
        train_nctc(two_link, data=data, inputs="all", recipe="thesis")
    with pytest.raises(InvalidArgument, match="start_from keeps its own inputs"):
        train_nctc(two_link, data=data, inputs="all", start_from=thesis)


def test_differentiate_recovers_a_known_motion():
    dt = 1e-3
    t = np.arange(12) * dt
    q = np.column_stack([np.sin(3 * t), t**2])
    q_mid, dq, ddq = differentiate(q, dt)
    mid = t[1:-2] + dt / 2
    # second-order estimates: errors O(dt²) = 1e-6 times the derivatives' scale (≤ 27)
    np.testing.assert_allclose(q_mid[:, 0], np.sin(3 * mid), atol=1e-5)
    np.testing.assert_allclose(dq[:, 0], 3 * np.cos(3 * mid), atol=1e-5)
    np.testing.assert_allclose(ddq[:, 0], -9 * np.sin(3 * mid), atol=1e-4)
    np.testing.assert_allclose(ddq[:, 1], 2.0, atol=1e-8)  # exact for a quadratic
    with pytest.raises(InvalidArgument, match="finite"):
        differentiate(np.full((6, 2), np.nan), dt)


def test_excitation_covers_and_exceeds_the_evaluation_and_is_seeded(two_link):
    data = nctc_data(two_link, seed=0, samples=2000)
    ranges = data.ranges()
    low, high = map(np.array, ranges["q"])
    assert np.all(low < -0.2) and np.all(high > 1.2)  # evaluation needs [0, 1]
    # evaluation peaks: 0.94 rad/s and 1.44 rad/s² (quintic 1 rad in 2 s)
    assert np.all(np.max(np.abs(ranges["dq"]), axis=0) > 1.5)
    assert np.all(np.max(np.abs(ranges["ddq"]), axis=0) > 4.0)
    again = nctc_data(two_link, seed=0, samples=2000)
    np.testing.assert_array_equal(again.tau, data.tau)
    other = nctc_data(two_link, seed=1, samples=2000)
    assert not np.allclose(other.q, data.q)


def test_nfl_data_v_is_the_realised_acceleration(two_link):
    data = nfl_data(two_link, seed=0, samples=500)
    assert data.n_samples == 500
    np.testing.assert_array_equal(data.nfl_input(), data.ddq)
    with pytest.raises(InvalidArgument, match="seed"):
        nfl_data(two_link, samples=100, seed=None)  # type: ignore[arg-type]
    reference = back_and_forth([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(InvalidArgument, match="explicit seed"):
        collect_plant_data(two_link, reference, 100, position_noise=1e-6)
    noisy = collect_plant_data(two_link, reference, 100, position_noise=1e-6, seed=4)
    clean = collect_plant_data(two_link, reference, 100)
    # 1e-6 rad of position noise becomes ~1 rad/s² of acceleration noise (≈ 1/dt² gain)
    assert 0.3 < np.std(noisy.ddq - clean.ddq) < 3.0


# -- NCTC ---------------------------------------------------------------------------------------
def test_nctc_nominal_tracks_within_a_milliradian(two_link, nctc, thesis_quintic):
    # issue bound 1e-3 rad (thesis 4.5e-3); measured ~3e-4 / 4e-4 rad with seed 0. A
    # property of seed 0's network more than of the recipe: over seeds 0-7 of the full
    # reproduction 7 of 8 are within, seed 1 reaching 9.4e-4 / 1.6e-3 (README)
    error = max_error(two_link, NeuralComputedTorque(nctc), thesis_quintic)
    assert np.all(error <= 1e-3), error


def test_retrained_nctc_beats_ctc_with_the_nominal_model_after_the_mass_change(
    two_link, nctc_changed, thesis_quintic
):
    changed = two_link.with_masses(NEW_MASSES)
    retrained = max_error(changed, NeuralComputedTorque(nctc_changed), thesis_quintic)
    ctc = max_error(changed, ComputedTorque(two_link), thesis_quintic)
    # CTC keeping the nominal model: 0.0277 / 0.105 rad (thesis 0.027 / 0.09); retrained NCTC
    # must reach the 5e-3 (thesis 0.005 / 0.045); measured ~1e-4 / 4e-4 rad
    np.testing.assert_allclose(ctc, [0.0277, 0.105], rtol=0.02)
    assert np.all(retrained <= 5e-3) and np.all(retrained < ctc), (retrained, ctc)


def test_nctc_generalises_to_untrained_trajectories(two_link, nctc):
    for trajectory in (
        Quintic([0.0, 0.0], [1.4, -0.4], 1.5),
        Sinusoid([0.5, 0.5], [0.6, 0.6], 0.4, np.pi / 2, 4.0),
    ):
        error = max_error(two_link, NeuralComputedTorque(nctc), trajectory)
        # inside the excited region the network error stays of the nominal order: measured
        # < 2e-3 rad; 5e-3 is the mass-change bound, 5x below CTC-with-wrong-model
        assert np.all(error <= 5e-3), (trajectory, error)


def test_online_retraining_recovers_after_a_mass_change(two_link, nctc):
    reference = back_and_forth([0.0, 0.0], [1.0, 1.0], 2.0, 4)
    # the default network at t_c = 1 s (the case) and 3.3 s (change while
    # decelerating: the old fine-tuning peaked at 7x the fixed network there), and a weak
    # network (4000 samples, 150 LM iterations, ~2 s to train; the old controller diverged
    # with it) at t_c = 0.5 s, its worst case
    weak = train_nctc(two_link, seed=0, samples=4000, iterations=150)[0]
    for network, t_change in ((nctc, 1.0), (nctc, 3.3), (weak, 0.5)):
        events = [MassChange(t_change, NEW_MASSES)]
        fixed = simulate(two_link, NeuralComputedTorque(network), reference, 8.0, events=events)
        controller = OnlineNeuralComputedTorque(network)
        online = simulate(two_link, controller, reference, 8.0, events=events)
        last_fixed = np.array(fixed.metrics_between(7.5, 8.0).max_abs_error)
        last_online = np.array(online.metrics_between(7.5, 8.0).max_abs_error)
        peak_fixed = np.array(fixed.metrics.max_abs_error)
        peak_online = np.array(online.metrics.max_abs_error)
        # issue: the last 0.5 s within half of the fixed network's error (measured
        # 0.06-0.11x, e.g. 1.6e-3 / 3.7e-3 against 0.022 / 0.10 rad at t_c = 1 s)
        assert np.all(last_online <= 0.5 * last_fixed), (t_change, last_online, last_fixed)
        # adapting must not make the transient worse than not adapting (10 % allowed);
        # measured 0.16-0.55x the fixed network's peak
        assert np.all(peak_online <= 1.1 * peak_fixed), (t_change, peak_online, peak_fixed)
        assert controller.updates > 100  # one refit per 50 samples once 50 records are in
    # reset() clears the correction: a second run is identical, the input network untouched
    repeat = simulate(two_link, controller, reference, 8.0, events=events)
    np.testing.assert_array_equal(repeat.q, online.q)
    np.testing.assert_array_equal(
        simulate(two_link, NeuralComputedTorque(weak), reference, 8.0, events=events).q, fixed.q
    )
    with pytest.raises(InvalidArgument, match="min_samples"):
        OnlineNeuralComputedTorque(nctc, buffer_size=10, min_samples=20)


def test_same_seed_gives_identical_weights_for_both_trainers(two_link):
    data = nctc_data(two_link, seed=2, samples=600)
    for method in ("lm", "backprop"):
        first, report = train_nctc(two_link, seed=2, method=method, iterations=3, data=data)
        second, _ = train_nctc(two_link, seed=2, method=method, iterations=3, data=data)
        for a, b in zip(first.subnetworks, second.subnetworks, strict=True):
            np.testing.assert_array_equal(a.parameters, b.parameters)
        other, _ = train_nctc(two_link, seed=3, method=method, iterations=3, data=data)
        assert not np.array_equal(other.subnetworks[0].parameters, first.subnetworks[0].parameters)
        assert report.train_loss < report.train_history[0][0]  # training did something


# -- NFL ----------------------------------------------------------------------------------------
def test_nfl_with_the_thesis_outer_loop_sits_on_the_fl_floor(two_link, nfl, thesis_quintic):
    error = max_error(two_link, NeuroFeedbackLinearization(nfl), thesis_quintic)
    floor = max_error(two_link, FeedbackLinearization(two_link, feedforward=False), thesis_quintic)
    # without ÿ_d the exact law lags by ~ÿ_d / K_p: 0.0133 rad on both links (the thesis
    # reports 0.008 / 0.027 for NFL). The network adds ~1e-5 rad on top; 5 % is loose.
    np.testing.assert_allclose(floor, [0.0133, 0.0134], rtol=0.02)
    np.testing.assert_allclose(error, floor, rtol=0.05)


def test_nfl_with_feedforward_tracks_within_two_milliradians(two_link, nfl, thesis_quintic):
    error = max_error(two_link, NeuroFeedbackLinearization(nfl, feedforward=True), thesis_quintic)
    assert np.all(error <= 2e-3), error  # issue bound; measured ~3e-4 / 6e-4 rad


def test_nfl_beta_is_the_mass_matrix(two_link, nfl):
    for q in ([0.5, 0.5], [0.0, 1.0], [1.2, -0.3]):
        alpha, beta = nfl.alpha_beta(np.array(q), np.zeros(2))
        mass = two_link.mass_matrix(np.array(q))
        # β(x) = L_gL_fh⁻¹ = M(q) for the joint output; learned from data only, within 2 %
        np.testing.assert_allclose(beta, mass, rtol=0.02, atol=0.02 * np.abs(mass).max())
        gravity = two_link.gravity_torque(np.array(q))
        np.testing.assert_allclose(alpha, gravity, atol=0.02 * np.abs(gravity).max() + 0.5)


# -- UR5 ----------------------------------------------------------------------------------------
def test_ur5_nctc_reduced_training_fits_held_out_torques(ur5):
    from fbl_pin.learning import default_excitation_gains

    # the default excitation gains scale with each joint's inertia on the UR5 (wrist
    # 0.017 kg m²: unit gains at ω_n = 30 rad/s diverge), so the shoulder holds against
    # gravity and every joint sees the same PD bandwidth
    gains = default_excitation_gains(ur5)
    diagonal = np.diag(ur5.mass_matrix(np.full(ur5.nq, 0.5)))
    np.testing.assert_allclose(gains.kp, 900.0 * diagonal)
    np.testing.assert_allclose(gains.kv, 60.0 * diagonal)
    two_link_gains = default_excitation_gains(load_robot("two_link"))
    np.testing.assert_allclose(two_link_gains.kp, 900.0)  # the thesis arm keeps ω_n = 30
    data = nctc_data(ur5, seed=0, samples=3000)
    assert np.abs(data.q).max() < 1.7  # excitation range [-0.6, 1.6], no gravity sag
    model, report = train_nctc(ur5, seed=0, iterations=100, data=data)
    assert model.n_outputs == 6 and model.n_features == 18
    assert report.validation_rms is not None
    ratio = report.validation_rms / data.tau.std(axis=0)
    # A reduced budget (3000 samples, 100 LM iterations, ~5 s) for CI; the full run
    # (10,000 samples, 500 iterations, ~65 s) and its tracking errors are in
    # benchmarks/bench_neural.py. Held-out torque RMS must stay below 1/4 of each joint's
    # torque spread (an untrained network gives ~1).
    assert np.all(ratio < 0.25), ratio


# -- files, CLI and bad input ---------------------------------------------------------------------
def test_neural_controller_loads_saved_networks_and_rejects_wrong_ones(
    two_link, ur5, nctc, nfl, tmp_path, thesis_quintic
):
    nctc_path = save_model(nctc, tmp_path / "nctc.npz", robot="two_link", n_joints=2, role="nctc")
    nfl_path = save_affine_model(nfl, tmp_path / "nfl.npz", robot="two_link")
    loaded = make_controller("nctc", two_link, None, network=nctc_path)
    np.testing.assert_array_equal(
        simulate(two_link, loaded, thesis_quintic).q,
        simulate(two_link, NeuralComputedTorque(nctc), thesis_quintic).q,
    )
    ff = make_controller("nfl-ff", two_link, None, network=nfl_path)
    assert isinstance(ff, NeuroFeedbackLinearization) and ff.feedforward
    assert isinstance(
        make_controller("nctc-online", two_link, None, network=nctc_path),
        OnlineNeuralComputedTorque,
    )
    reloaded = load_affine_model(nfl_path)
    state, v = np.array([0.2, 0.4, 0.1, -0.3]), np.array([1.0, -2.0])
    np.testing.assert_array_equal(reloaded.predict(state, v), nfl.predict(state, v))
    np.testing.assert_allclose(
        nfl.predict_one(state[:2], state[2:], v), nfl.predict(state, v), rtol=1e-12, atol=1e-10
    )

    with pytest.raises(NetworkNotFound, match="fbl-pin train"):
        make_controller("nctc", two_link, None, network=tmp_path / "missing.npz")
    with pytest.raises(NetworkMismatch, match="robot"):
        make_controller("nctc", ur5, None, network=nctc_path)
    with pytest.raises(NetworkMismatch, match="NFL"):
        make_controller("nctc", two_link, None, network=nfl_path)
    with pytest.raises(NetworkMismatch, match="control-affine"):
        make_controller("nfl", two_link, None, network=nctc_path)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a network")
    with pytest.raises(InvalidArgument):
        make_controller("nfl", two_link, None, network=garbage)
    with pytest.raises(InvalidArgument, match="--network"):
        make_controller("nctc", two_link, None, network=None)
    with pytest.raises(InvalidArgument, match="unknown"):
        make_controller("no-such-law", two_link, network=nctc_path)


def test_untrained_or_mismatched_networks_and_bad_data_raise(two_link):
    untrained = NeuralModel(6, nctc_input_indices(2))
    with pytest.raises(InvalidArgument, match="not trained"):
        NeuralComputedTorque(untrained)
    with pytest.raises(InvalidArgument, match="not trained"):
        NeuroFeedbackLinearization(AffineNeuralModel(2))
    with pytest.raises(NetworkMismatch, match="3n features"):
        NeuralComputedTorque(NeuralModel(4, [[0, 1], [2, 3]]))
    with pytest.raises(InvalidArgument, match="not fitted"):
        AffineNeuralModel(2).predict(np.zeros(4), np.zeros(2))
    data = nfl_data(two_link, seed=0, samples=200)
    bad_v = data.nfl_input().copy()
    bad_v[7, 1] = np.nan
    with pytest.raises(InvalidArgument, match="finite"):
        train_nfl(two_link, data=data.__class__(**{**data.__dict__, "ddq": bad_v}))
    with pytest.raises(InvalidArgument, match="finite"):
        train_nctc(two_link, data=data.__class__(**{**data.__dict__, "ddq": bad_v}))
    with pytest.raises(InvalidArgument, match="joints"):
        train_nctc(load_robot("ur5"), data=data)


def test_train_command_writes_a_network_the_simulator_can_use(two_link, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_train_command(parser.add_subparsers(dest="command"))
    out = tmp_path / "net.npz"
    for role in ("nctc", "nfl"):
        args = parser.parse_args(
            [
                "train",
                "--role",
                role,
                "--samples",
                "400",
                "--iterations",
                "3",
                "--masses",
                "2.5,1",
                "--out",
                str(out),
            ]
        )
        assert args.run(args) == 0
        assert "wrote" in capsys.readouterr().out
        controller = make_controller(role, two_link, None, network=Path(out))
        assert controller.nq == 2
    assert run_train is args.run
    # --inputs all reaches the recipe: joint 2's network then sees q̇_2 too
    args = parser.parse_args(
        ["train", "--inputs", "all", "--samples", "400", "--iterations", "2", "--out", str(out)]
    )
    assert args.run(args) == 0
    assert load_model(out, expected_robot="two_link").input_indices == nctc_input_indices(2, "all")
