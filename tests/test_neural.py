"""Tests of fbl_pin.neural: derivatives, export, training, seeds, save/load, input selection."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fbl_pin.neural as neural
from fbl_pin.exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from fbl_pin.neural import (
    MLP,
    MinMaxScaler,
    NeuralModel,
    joint_feature_names,
    load_model,
    nctc_input_indices,
    read_metadata,
    save_model,
    train_backprop,
    train_levenberg_marquardt,
)


def torque_map(x: np.ndarray) -> np.ndarray:
    """A smooth 2-in/2-out 'gravity torque' map [N m] of two joint angles [rad]."""
    q1, q2 = x[:, 0], x[:, 1]
    return np.c_[
        3.0 * np.cos(q1) + 1.5 * np.cos(q1 + q2),
        1.5 * np.cos(q1 + q2) + 0.5 * np.sin(q2) * q1,
    ]


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(42)
    x = rng.uniform(-np.pi / 2, np.pi / 2, (400, 2))
    return x, torque_map(x)


@pytest.fixture(scope="module")
def trained(data: tuple[np.ndarray, np.ndarray]) -> NeuralModel:
    x, y = data
    model = NeuralModel(
        2, [(0, 1), (0, 1)], seed=1, feature_names=("q1", "q2"), output_names=("tau1", "tau2")
    )
    train_levenberg_marquardt(model, x, y, max_iterations=20, progress=False)
    return model


def test_all_is_sorted_and_complete() -> None:
    assert list(neural.__all__) == sorted(neural.__all__)
    assert all(hasattr(neural, name) for name in neural.__all__)


# -- derivatives -------------------------------------------------------------------------------
# Central differences with step h have truncation error h²/6 |f'''| ~ 1e-12 and round-off
# ε |f| / h ~ 1e-16 / 1e-6 = 1e-10 for O(1) losses and weights, so 1e-7 absolute leaves a
# margin of 1000 while a wrong factor (e.g. a missing ½ of Γ') would be off by O(1e-1).
STEP = 1e-6
FD_TOLERANCE = 1e-7


@pytest.mark.parametrize("activation", ["linear", "bipolar"])
def test_gradient_matches_central_differences(activation: str) -> None:
    rng = np.random.default_rng(0)
    net = MLP(3, 2, (4, 3), activation, rng)  # type: ignore[arg-type]
    x, y = rng.uniform(-1, 1, (20, 3)), rng.uniform(-0.8, 0.8, (20, 2))
    _, gradient = net.loss_and_gradient(x, y)
    theta = net.parameters
    numeric = np.empty_like(theta)
    for i in range(theta.size):
        plus, minus = theta.copy(), theta.copy()
        plus[i] += STEP
        minus[i] -= STEP
        net.set_parameters(plus)
        loss_plus = net.loss_and_gradient(x, y)[0]
        net.set_parameters(minus)
        numeric[i] = (loss_plus - net.loss_and_gradient(x, y)[0]) / (2 * STEP)
    net.set_parameters(theta)
    assert np.max(np.abs(gradient - numeric)) < FD_TOLERANCE


@pytest.mark.parametrize("activation", ["linear", "bipolar"])
def test_jacobian_matches_central_differences(activation: str) -> None:
    rng = np.random.default_rng(1)
    net = MLP(3, 2, (4, 3), activation, rng)  # type: ignore[arg-type]
    x, y = rng.uniform(-1, 1, (7, 3)), rng.uniform(-0.8, 0.8, (7, 2))
    residuals, jacobian = net.residuals_and_jacobian(x, y)
    assert jacobian.shape == (14, net.n_parameters)
    np.testing.assert_array_equal(residuals, (net.forward(x) - y).ravel())
    theta = net.parameters
    numeric = np.empty_like(jacobian)
    for i in range(theta.size):
        plus, minus = theta.copy(), theta.copy()
        plus[i] += STEP
        minus[i] -= STEP
        net.set_parameters(plus)
        r_plus = (net.forward(x) - y).ravel()
        net.set_parameters(minus)
        r_minus = (net.forward(x) - y).ravel()
        numeric[:, i] = (r_plus - r_minus) / (2 * STEP)
    net.set_parameters(theta)
    assert np.max(np.abs(jacobian - numeric)) < FD_TOLERANCE


def test_jacobian_and_gradient_agree_exactly_up_to_rounding() -> None:
    # ∂E/∂θ = Jᵀ r / N with E = ‖r‖² / 2N: two independent code paths, equal to ~1e-15.
    rng = np.random.default_rng(2)
    net = MLP(4, 1, (10, 5), "bipolar", rng)
    x, y = rng.uniform(-1, 1, (50, 4)), rng.uniform(-0.9, 0.9, (50, 1))
    loss, gradient = net.loss_and_gradient(x, y)
    residuals, jacobian = net.residuals_and_jacobian(x, y)
    assert loss == pytest.approx(0.5 * residuals @ residuals / 50, rel=1e-14)
    np.testing.assert_allclose(gradient, jacobian.T @ residuals / 50, rtol=0, atol=1e-14)


# -- evaluation paths --------------------------------------------------------------------------
# Same operations in a different order (folded weights, SX graph): rounding ~1e-15 relative on
# O(1) torques; 1e-12 is the required agreement.
@pytest.mark.parametrize("activation", ["linear", "bipolar"])
def test_casadi_and_fast_path_equal_numpy_forward(activation: str) -> None:
    rng = np.random.default_rng(3)
    x_train = rng.normal(size=(100, 6))
    y_train = np.c_[np.sin(x_train[:, 0]) * x_train[:, 4], x_train[:, 1] ** 2]
    model = NeuralModel(6, nctc_input_indices(2), output_activation=activation, seed=4)  # type: ignore[arg-type]
    model.fit_scalers(x_train, y_train)
    function = model.to_casadi()
    assert function.name_in() == ["features"] and function.name_out() == ["outputs"]
    assert function.is_a("SXFunction")
    x = 3.0 * rng.normal(size=(200, 6))  # also outside the training range
    expected = model.predict(x)
    exported = np.array(function.map(200)(x.T)).T
    fast = np.array([model.predict_one(row) for row in x])
    assert np.max(np.abs(exported - expected)) < 1e-12
    assert np.max(np.abs(fast - expected)) < 1e-12
    # one sample goes through gemv instead of gemm: equal to rounding
    np.testing.assert_allclose(model.predict(x[0]), expected[0], rtol=0, atol=1e-12)
    assert model.predict(x[0]).shape == (2,)


def test_fast_path_follows_weight_changes(trained: NeuralModel) -> None:
    model = load_model_copy(trained)
    x = np.array([0.3, -0.2])
    before = model.predict_one(x)
    net = model.subnetworks[1]
    net.set_parameters(net.parameters * 1.01)
    after = model.predict_one(x)
    assert after[0] == before[0]
    assert abs(after[1] - model.predict(x)[1]) < 1e-12 and after[1] != before[1]


def load_model_copy(model: NeuralModel) -> NeuralModel:
    copy = NeuralModel(model.n_features, model.input_indices, model.hidden, seed=model.seed)
    for src, dst in zip(model.subnetworks, copy.subnetworks, strict=True):
        dst.set_parameters(src.parameters)
    copy.input_scaler, copy.output_scaler = model.input_scaler, model.output_scaler
    return copy


# -- training ----------------------------------------------------------------------------------
def test_both_trainers_fit_a_torque_map_and_lm_wins(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data  # torques span about 6 N m (tau1) and 2.3 N m (tau2)
    lm_model = NeuralModel(2, [(0, 1), (0, 1)], seed=0)
    lm = train_levenberg_marquardt(lm_model, x, y, max_iterations=50, progress=False)
    bp_model = NeuralModel(2, [(0, 1), (0, 1)], seed=0)
    bp = train_backprop(bp_model, x, y, epochs=200, progress=False)
    print(f"\nLM: loss {lm.train_loss:.2e} in {lm.iterations} it, rms {lm.train_rms} N m")
    print(f"BP: loss {bp.train_loss:.2e} in {bp.iterations} epochs, rms {bp.train_rms} N m")
    # Measured: LM 6e-4 / 5e-3 N m (< 0.3 % of the ranges), backprop 4e-2 / 2e-2 N m (~1-2 %);
    # bounds at 2-4x the measured values so that BLAS rounding differences cannot flip them.
    assert np.all(lm.train_rms < 0.02) and np.all(lm.validation_rms < 0.02)  # type: ignore[operator]
    assert np.all(bp.train_rms < 0.1) and np.all(bp.validation_rms < 0.1)  # type: ignore[operator]
    assert lm.train_loss < 0.1 * bp.train_loss
    assert lm.iterations < bp.iterations
    assert lm.train_time > 0 and bp.train_time > 0
    assert len(lm.train_history[0]) == lm.iterations_per_output[0] + 1
    assert lm.n_train + lm.n_validation == 400 and lm.n_validation == 60
    rms = np.sqrt(np.mean((lm_model.predict(x) - y) ** 2, axis=0))
    assert np.all(rms < 0.02)


def test_early_stopping_restores_the_best_validation_weights(
    data: tuple[np.ndarray, np.ndarray],
) -> None:
    x, y = data
    noisy = y + np.random.default_rng(5).normal(0, 0.3, y.shape)  # overfitting is easy
    model = NeuralModel(2, [(0, 1), (0, 1)], seed=0)
    report = train_levenberg_marquardt(
        model, x[:80], noisy[:80], max_iterations=200, patience=3, progress=False
    )
    assert "early_stopping" in report.stop_reasons
    best = np.mean([history.min() for history in report.validation_history])
    assert report.validation_loss == pytest.approx(best, rel=1e-12)


def test_single_output_without_validation_split(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    model = NeuralModel(2, [(0, 1)], hidden=(6,), seed=0)
    report = train_levenberg_marquardt(
        model, x, y[:, 0], max_iterations=30, validation_fraction=0.0, progress=False
    )
    assert report.validation_loss is None and report.validation_rms is None
    assert report.n_train == 400 and report.stop_reasons[0] in ("max_iterations", "gradient")
    assert report.train_rms[0] < 0.05  # one hidden layer of 6: ~1 % of the 6 N m range
    assert model.predict(x).shape == (400, 1)


def test_same_seed_gives_bitwise_identical_weights(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data

    def weights(model_seed: int, seed: int, trainer: str) -> np.ndarray:
        model = NeuralModel(2, [(0, 1), (0, 1)], seed=model_seed)
        if trainer == "lm":
            train_levenberg_marquardt(model, x, y, max_iterations=5, seed=seed, progress=False)
        else:
            train_backprop(model, x, y, epochs=3, seed=seed, progress=False)
        return np.concatenate([net.parameters for net in model.subnetworks])

    for trainer in ("lm", "bp"):
        reference = weights(0, 0, trainer)
        assert np.array_equal(reference, weights(0, 0, trainer))
        assert not np.array_equal(reference, weights(0, 1, trainer))  # other split/shuffle
        assert not np.array_equal(reference, weights(1, 0, trainer))  # other initial weights


def test_non_finite_or_mismatched_data_is_rejected(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    model = NeuralModel(2, [(0, 1), (0, 1)])
    bad = x.copy()
    bad[7, 1] = np.nan
    with pytest.raises(InvalidArgument, match=r"features must be finite.*row 7"):
        train_backprop(model, bad, y, epochs=1, progress=False)
    bad_y = y.copy()
    bad_y[3, 0] = np.inf
    with pytest.raises(InvalidArgument, match="targets must be finite"):
        train_levenberg_marquardt(model, x, bad_y, max_iterations=1, progress=False)
    with pytest.raises(InvalidArgument, match="expected 2 instead of 3"):
        train_backprop(model, np.c_[x, x[:, 0]], y, epochs=1, progress=False)
    with pytest.raises(InvalidArgument, match="targets has 399 rows, expected 400"):
        train_backprop(model, x, y[:-1], epochs=1, progress=False)
    with pytest.raises(InvalidArgument, match="not fitted"):
        model.predict(x)
    with pytest.raises(InvalidArgument, match="learning_rate"):
        train_backprop(model, x, y, learning_rate=-1.0, progress=False)


def test_scaler_maps_range_to_unit_interval() -> None:
    data = np.array([[0.0, 5.0, -2.0], [10.0, 5.0, 2.0], [4.0, 5.0, 0.0]])
    scaler = MinMaxScaler.fit(data)
    scaled = scaler.transform(data)
    np.testing.assert_array_equal(scaled.min(axis=0), [-1.0, 0.0, -1.0])
    np.testing.assert_array_equal(scaled.max(axis=0), [1.0, 0.0, 1.0])  # constant -> 0
    np.testing.assert_allclose(scaler.inverse_transform(scaled), data, rtol=0, atol=1e-15)
    assert np.all(np.isfinite(scaler.transform([[1.0, 6.0, 0.0]])))
    with pytest.raises(InvalidArgument, match="torques must be finite"):
        MinMaxScaler.fit([[1.0], [np.nan]], name="torques")


# -- input selection ---------------------------------------------------------------------------
def test_thesis_input_selection_for_two_links() -> None:
    names = joint_feature_names(2)
    assert names == ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2")
    link1, link2 = nctc_input_indices(2)
    # eq. 3.21: τ1(q1, q2, q̇1, q̇2, q̈1, q̈2); eq. 3.22: τ2(q1, q2, q̇1, q̈1, q̈2)
    assert [names[i] for i in link1] == ["q1", "q2", "dq1", "dq2", "ddq1", "ddq2"]
    assert [names[i] for i in link2] == ["q1", "q2", "dq1", "ddq1", "ddq2"]
    three = nctc_input_indices(3)
    assert three[0] == three[1] == tuple(range(9))
    assert three[2] == (0, 1, 2, 3, 4, 6, 7, 8)  # all but q̇3
    assert nctc_input_indices(3, "all") == (tuple(range(9)),) * 3
    with pytest.raises(InvalidArgument):
        nctc_input_indices(0)


def test_model_rejects_bad_input_indices() -> None:
    with pytest.raises(InvalidArgument, match=r"input_indices\[1\] must lie in \[0, 5\]"):
        NeuralModel(6, [(0, 1), (2, 6)])
    with pytest.raises(InvalidArgument, match="distinct"):
        NeuralModel(6, [(0, 0)])


# -- save / load -------------------------------------------------------------------------------
def test_save_load_round_trip(trained: NeuralModel, tmp_path: Path) -> None:
    path = save_model(
        trained, tmp_path / "two_link.npz", robot="two_link", n_joints=2, role="nctc", notes="test"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two_link.npz"]  # no temp file left
    loaded = load_model(path, expected_robot="two_link", expected_joints=2, expected_role="nctc")
    x = np.random.default_rng(6).uniform(-2, 2, (50, 2))
    np.testing.assert_array_equal(loaded.predict(x), trained.predict(x))
    for a, b in zip(loaded.subnetworks, trained.subnetworks, strict=True):
        np.testing.assert_array_equal(a.parameters, b.parameters)
    meta = read_metadata(path)
    assert loaded.metadata == meta
    assert (meta.robot, meta.n_joints, meta.role, meta.notes) == ("two_link", 2, "nctc", "test")
    assert meta.feature_names == ("q1", "q2") and meta.output_names == ("tau1", "tau2")
    assert meta.training["method"] == "levenberg-marquardt" and meta.training["seed"] == 0
    assert meta.fbl_pin_version and meta.created_utc
    assert loaded.input_indices == trained.input_indices
    save_model(trained, path, robot="two_link", n_joints=2, role="nfl")  # overwrite in place
    assert read_metadata(path).role == "nfl"


@pytest.mark.parametrize(
    ("expectation", "message"),
    [
        ({"expected_robot": "ur5"}, "robot 'two_link', expected 'ur5'"),
        ({"expected_joints": 6}, "joint count 2, expected 6"),
        ({"expected_role": "nfl"}, "role 'nctc', expected 'nfl'"),
    ],
)
def test_load_rejects_a_network_for_something_else(
    trained: NeuralModel, tmp_path: Path, expectation: dict[str, object], message: str
) -> None:
    path = save_model(trained, tmp_path / "net.npz", robot="two_link", n_joints=2, role="nctc")
    with pytest.raises(NetworkMismatch, match=message):
        load_model(path, **expectation)  # type: ignore[arg-type]


def test_load_rejects_missing_and_garbage_files(trained: NeuralModel, tmp_path: Path) -> None:
    with pytest.raises(NetworkNotFound, match="no network file"):
        load_model(tmp_path / "missing.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00not a network" * 100)
    with pytest.raises(InvalidArgument, match="not a readable fbl_pin network file"):
        load_model(garbage)
    good = save_model(trained, tmp_path / "good.npz", robot="r", n_joints=2, role="nctc")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(InvalidArgument):
        load_model(truncated)
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.ones(3))
    with pytest.raises(InvalidArgument, match="no metadata"):
        load_model(other)
    with pytest.raises(InvalidArgument, match="role must be"):
        save_model(trained, tmp_path / "x.npz", robot="r", n_joints=2, role="Bad Role")
