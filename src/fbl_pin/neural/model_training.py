"""Training of a :class:`~fbl_pin.neural.NeuralModel` by back-propagation or Levenberg–Marquardt.

Both trainers fit every sub-network on its own output (the sub-networks share no
weights), following the protocol of :mod:`fbl_pin.neural.training`: a seeded validation
split, optional early stopping on the validation loss with the weights of the best
validation loss kept, bit-identical weights for the same model and training seeds.
Losses are mean squared errors in scaled units (outputs scaled to about ±1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from .._validation import check_count, check_matrix, check_positive
from ..exceptions import InvalidArgument
from .levenberg_marquardt import DampingRules, levenberg_marquardt
from .model import NeuralModel
from .network import MLP
from .training import (
    EarlyStopping,
    PartResult,
    TrainingReport,
    make_report,
    train_parts,
    training_info,
    validation_split,
)


@dataclass
class _Split:
    x_train: NDArray[np.float64]
    y_train: NDArray[np.float64]
    x_val: NDArray[np.float64]
    y_val: NDArray[np.float64]
    xs_train: NDArray[np.float64]
    ys_train: NDArray[np.float64]
    xs_val: NDArray[np.float64]
    ys_val: NDArray[np.float64]


def _mse(net: MLP, x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    if x.shape[0] == 0:
        return math.nan
    error = net.forward(x) - y
    return float(np.mean(error * error))


def _rms(model: NeuralModel, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.sqrt(np.mean((model.predict(x) - y) ** 2, axis=0))


class _Subnetwork:
    """One sub-network with its scaled training and validation data (a LeastSquaresProblem)."""

    def __init__(
        self,
        net: MLP,
        training: tuple[NDArray[np.float64], NDArray[np.float64]],
        validation: tuple[NDArray[np.float64], NDArray[np.float64]],
    ) -> None:
        self.net = net
        self.x, self.y = training
        self.x_val, self.y_val = validation

    def parameters(self) -> NDArray[np.float64]:
        return self.net.parameters

    def assign(self, theta: NDArray[np.float64]) -> None:
        self.net._assign(theta)

    def residuals(self) -> NDArray[np.float64]:
        return (self.net.forward(self.x) - self.y).ravel()

    def residuals_and_jacobian(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.net.residuals_and_jacobian(self.x, self.y)

    def train_loss(self) -> float:
        return _mse(self.net, self.x, self.y)

    def validation_loss(self) -> float:
        return _mse(self.net, self.x_val, self.y_val)


def _prepare(
    model: NeuralModel,
    features: Any,
    targets: Any,
    validation_fraction: float,
    rng: np.random.Generator,
    refit_scalers: bool,
) -> _Split:
    x = check_matrix("features", features, model.n_features, min_rows=2)
    column = model.n_outputs == 1 and np.ndim(targets) == 1
    y_raw = np.reshape(targets, (-1, 1)) if column else targets
    y = check_matrix("targets", y_raw, model.n_outputs, min_rows=2)
    if x.shape[0] != y.shape[0]:
        raise InvalidArgument(
            f"features and targets must have the same number of samples; targets has "
            f"{y.shape[0]} rows, expected {x.shape[0]} as in features"
        )
    train, val = validation_split(x.shape[0], validation_fraction, rng)
    if refit_scalers or not model.is_fitted:
        model.fit_scalers(x[train], y[train])
    input_scaler, output_scaler = model._scalers()
    return _Split(
        x[train],
        y[train],
        x[val],
        y[val],
        input_scaler.transform(x[train]),
        output_scaler.transform(y[train]),
        input_scaler.transform(x[val]),
        output_scaler.transform(y[val]),
    )


def _run(
    method: str,
    model: NeuralModel,
    features: Any,
    targets: Any,
    validation_fraction: float,
    seed: int,
    refit_scalers: bool,
    progress: bool,
    steps_per_output: int,
    train_subnet: Callable[[_Subnetwork, np.random.Generator, tqdm], PartResult],
) -> TrainingReport:
    rng = np.random.default_rng(seed)
    split = _prepare(model, features, targets, validation_fraction, rng, refit_scalers)

    def train_part(k: int, bar: tqdm) -> PartResult:
        columns = list(model.input_indices[k])
        subnet = _Subnetwork(
            model.subnetworks[k],
            (np.ascontiguousarray(split.xs_train[:, columns]), split.ys_train[:, [k]]),
            (np.ascontiguousarray(split.xs_val[:, columns]), split.ys_val[:, [k]]),
        )
        return train_subnet(subnet, rng, bar)

    results, elapsed = train_parts(
        method, model.output_names, steps_per_output, progress, train_part
    )
    parts = list(enumerate(zip(model.subnetworks, model.input_indices, strict=True)))
    train_losses = [
        _mse(net, split.xs_train[:, list(idx)], split.ys_train[:, [k]]) for k, (net, idx) in parts
    ]
    has_val = split.x_val.shape[0] > 0
    val_losses = [
        _mse(net, split.xs_val[:, list(idx)], split.ys_val[:, [k]]) for k, (net, idx) in parts
    ]
    report = make_report(
        method,
        seed,
        results,
        elapsed,
        (train_losses, val_losses if has_val else None),
        (
            _rms(model, split.x_train, split.y_train),
            _rms(model, split.x_val, split.y_val) if has_val else None,
        ),
        (split.x_train.shape[0], split.x_val.shape[0]),
    )
    model.training_info = training_info(report, model.seed)
    return report


def train_backprop(
    model: NeuralModel,
    features: Any,
    targets: Any,
    *,
    epochs: int = 500,
    learning_rate: float = 0.05,
    batch_size: int = 16,
    momentum: float = 0.9,
    shuffle: bool = True,
    validation_fraction: float = 0.15,
    early_stopping: bool = True,
    patience: int = 50,
    seed: int = 0,
    refit_scalers: bool = False,
    progress: bool = True,
) -> TrainingReport:
    """Train every sub-network by error back-propagation (thesis eq. 3.8-3.12).

    Each step applies ``Δθ = μ Δθ_prev - η ∂E/∂θ`` with ``E`` the loss of
    :meth:`MLP.loss_and_gradient` on a mini-batch; ``batch_size=1, momentum=0`` is the
    thesis's pattern-by-pattern update (eq. 3.11-3.12).

    Parameters
    ----------
    model : NeuralModel
        Trained in place; its scalers are fitted on the training split unless already set
        (or refitted with ``refit_scalers``).
    features : array_like, shape (N, n_features)
        Physical inputs.
    targets : array_like, shape (N, n_outputs)
        Physical desired outputs (e.g. torques [N m]).
    epochs : int, optional
        Maximum number of passes over the training split.
    learning_rate : float, optional
        η.
    batch_size : int, optional
        Samples per weight update.
    momentum : float, optional
        Momentum coefficient μ in [0, 1).
    shuffle : bool, optional
        Reshuffle the training split every epoch (from the seeded generator).
    validation_fraction : float, optional
        Fraction of samples held out (seeded), in [0, 1).
    early_stopping : bool, optional
        Stop a sub-network when its validation loss has not improved for ``patience``
        epochs and restore its best weights.
    patience : int, optional
        Epochs without improvement before stopping.
    seed : int, optional
        Seed of the validation split and of the shuffling.
    refit_scalers : bool, optional
        Refit the scalers even if the model has them.
    progress : bool, optional
        Show a tqdm progress bar.

    Returns
    -------
    TrainingReport

    Raises
    ------
    InvalidArgument
        If the data are not finite, their shapes do not match the model, or a
        hyper-parameter is out of range.
    """
    epochs = check_count("epochs", epochs, 1)
    batch_size = check_count("batch_size", batch_size, 1)
    patience = check_count("patience", patience, 1)
    eta = check_positive("learning_rate", learning_rate)
    beta = check_positive("momentum", momentum, allow_zero=True)
    if beta >= 1.0:
        raise InvalidArgument(f"momentum must be in [0, 1); got {beta}")

    def train_subnet(subnet: _Subnetwork, rng: np.random.Generator, bar: tqdm) -> PartResult:
        net, x, y = subnet.net, subnet.x, subnet.y
        n = x.shape[0]
        velocity = np.zeros(net.n_parameters)
        t_hist, v_hist = [subnet.train_loss()], [subnet.validation_loss()]
        stopper = EarlyStopping(subnet, early_stopping, patience, v_hist[0])
        reason = "max_iterations"
        epoch = 0
        for epoch in range(1, epochs + 1):
            order = rng.permutation(n) if shuffle else np.arange(n)
            for start in range(0, n, batch_size):
                batch = order[start : start + batch_size]
                _, gradient = net.loss_and_gradient(x[batch], y[batch])
                velocity *= beta
                velocity -= eta * gradient
                net._step(velocity)
            t_hist.append(subnet.train_loss())
            v_hist.append(subnet.validation_loss())
            bar.update(1)
            bar.set_postfix(loss=f"{t_hist[-1]:.3g}", refresh=False)
            if not math.isfinite(t_hist[-1]):
                raise InvalidArgument(
                    f"back-propagation diverged at epoch {epoch} (loss {t_hist[-1]}); "
                    f"reduce learning_rate (now {eta})"
                )
            if stopper.update(v_hist[-1]):
                reason = "early_stopping"
                break
        stopper.restore()
        return PartResult(epoch, reason, t_hist, v_hist)

    return _run(
        "backprop",
        model,
        features,
        targets,
        validation_fraction,
        seed,
        refit_scalers,
        progress,
        epochs,
        train_subnet,
    )


def train_levenberg_marquardt(
    model: NeuralModel,
    features: Any,
    targets: Any,
    *,
    max_iterations: int = 200,
    mu: float = 1e-3,
    mu_decrease: float = 0.1,
    mu_increase: float = 10.0,
    mu_max: float = 1e10,
    min_gradient: float = 1e-7,
    goal: float = 0.0,
    validation_fraction: float = 0.15,
    early_stopping: bool = True,
    patience: int = 6,
    seed: int = 0,
    refit_scalers: bool = False,
    progress: bool = True,
) -> TrainingReport:
    """Train every sub-network by Levenberg–Marquardt, like Matlab's ``trainlm``.

    Each iteration solves ``(JᵀJ + μ I) δ = -Jᵀr`` (Cholesky) with the analytic residual
    Jacobian of :meth:`MLP.residuals_and_jacobian`; a step that lowers the sum of squared
    errors is accepted and μ shrinks by ``mu_decrease``, otherwise μ grows by
    ``mu_increase`` and the step is retried (:mod:`fbl_pin.neural.levenberg_marquardt`).
    The defaults are ``trainlm``'s.

    Parameters
    ----------
    model : NeuralModel
        Trained in place; scalers as in :func:`train_backprop`.
    features : array_like, shape (N, n_features)
        Physical inputs.
    targets : array_like, shape (N, n_outputs)
        Physical desired outputs (e.g. torques [N m]).
    max_iterations : int, optional
        Maximum accepted iterations per sub-network.
    mu, mu_decrease, mu_increase, mu_max : float, optional
        Initial damping, its factors after a good / bad step, and the damping at which
        training stops.
    min_gradient : float, optional
        Stop when ``max |Jᵀr|`` falls below this.
    goal : float, optional
        Stop when the training MSE (scaled units) falls to this.
    validation_fraction : float, optional
        Fraction of samples held out (seeded), in [0, 1).
    early_stopping : bool, optional
        Stop after ``patience`` iterations without validation improvement and restore the
        best weights (``trainlm``'s ``max_fail``).
    patience : int, optional
        Iterations without improvement before stopping.
    seed : int, optional
        Seed of the validation split.
    refit_scalers : bool, optional
        Refit the scalers even if the model has them.
    progress : bool, optional
        Show a tqdm progress bar.

    Returns
    -------
    TrainingReport

    Raises
    ------
    InvalidArgument
        If the data are not finite, their shapes do not match the model, or a
        hyper-parameter is out of range.
    """
    max_iterations = check_count("max_iterations", max_iterations, 1)
    patience = check_count("patience", patience, 1)
    rules = DampingRules.checked(mu, mu_decrease, mu_increase, mu_max)
    min_grad = check_positive("min_gradient", min_gradient, allow_zero=True)
    goal_mse = check_positive("goal", goal, allow_zero=True)

    def train_subnet(subnet: _Subnetwork, rng: np.random.Generator, bar: tqdm) -> PartResult:
        return levenberg_marquardt(
            subnet,
            rules,
            max_iterations=max_iterations,
            early_stopping=early_stopping,
            patience=patience,
            bar=bar,
            min_gradient=min_grad,
            goal=goal_mse,
        )

    return _run(
        "levenberg-marquardt",
        model,
        features,
        targets,
        validation_fraction,
        seed,
        refit_scalers,
        progress,
        max_iterations,
        train_subnet,
    )
