"""Training of a :class:`~fbl_pin.neural.NeuralModel` by back-propagation or Levenberg–Marquardt.

Both trainers fit every sub-network on its own output (the sub-networks share no
weights), hold out a seeded validation split, optionally stop early on the validation
loss and keep the weights of the best validation loss, and are deterministic: the same
model seed and training seed give bit-identical weights on the same machine.
Losses are mean squared errors in scaled units (outputs scaled to about ±1).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .._validation import check_matrix, check_positive
from ..exceptions import InvalidArgument
from .model import NeuralModel
from .network import MLP


@dataclass(frozen=True)
class TrainingReport:
    """Outcome of one training run.

    Attributes
    ----------
    method : str
        ``"backprop"`` or ``"levenberg-marquardt"``.
    train_loss : float
        Mean squared error on the training split, scaled units, averaged over outputs, at the
        returned weights.
    validation_loss : float or None
        The same on the validation split; None without a validation split.
    train_time : float
        Wall-clock training time [s].
    iterations : int
        Epochs (backprop) or accepted LM iterations, maximum over the sub-networks.
    iterations_per_output : tuple of int
        The same per sub-network.
    train_rms : numpy.ndarray, shape (n_outputs,)
        RMS error on the training split in the outputs' physical units (e.g. [N m]).
    validation_rms : numpy.ndarray or None
        The same on the validation split.
    stop_reasons : tuple of str
        Why each sub-network stopped: "max_iterations", "early_stopping", "gradient",
        "mu_max" or "goal".
    seed : int
        Training seed (validation split, shuffling).
    n_train, n_validation : int
        Number of samples in each split.
    train_history, validation_history : tuple of numpy.ndarray
        Per sub-network, the loss after each epoch/iteration (index 0: before training).
    """

    method: str
    train_loss: float
    validation_loss: float | None
    train_time: float
    iterations: int
    iterations_per_output: tuple[int, ...]
    train_rms: NDArray[np.float64]
    validation_rms: NDArray[np.float64] | None
    stop_reasons: tuple[str, ...]
    seed: int
    n_train: int
    n_validation: int
    train_history: tuple[NDArray[np.float64], ...]
    validation_history: tuple[NDArray[np.float64], ...]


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


def _check_int(name: str, value: Any, minimum: int) -> int:
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < minimum:
        raise InvalidArgument(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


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
    fraction = check_positive("validation_fraction", validation_fraction, allow_zero=True)
    if fraction >= 1.0:
        raise InvalidArgument(f"validation_fraction must be in [0, 1); got {fraction}")
    n = x.shape[0]
    n_val = min(n - 1, max(1, round(fraction * n))) if fraction > 0.0 else 0
    order = rng.permutation(n)
    train, val = np.sort(order[n_val:]), np.sort(order[:n_val])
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


def _mse(net: MLP, x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    if x.shape[0] == 0:
        return math.nan
    error = net.forward(x) - y
    return float(np.mean(error * error))


def _rms(model: NeuralModel, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.sqrt(np.mean((model.predict(x) - y) ** 2, axis=0))


def _run(
    method: str,
    model: NeuralModel,
    features: Any,
    targets: Any,
    validation_fraction: float,
    seed: int,
    refit_scalers: bool,
    progress: bool,
    total_per_output: int,
    train_subnet: Callable[..., tuple[int, str, list[float], list[float]]],
) -> TrainingReport:
    rng = np.random.default_rng(seed)
    split = _prepare(model, features, targets, validation_fraction, rng, refit_scalers)
    start = time.perf_counter()
    iterations, reasons, train_hist, val_hist = [], [], [], []
    with (
        threadpool_limits(1),  # multi-threaded BLAS is ~10-40x slower on these small products
        tqdm(
            total=total_per_output * model.n_outputs,
            desc=method,
            disable=not progress,
            leave=False,
        ) as bar,
    ):
        for k, (net, idx) in enumerate(zip(model.subnetworks, model.input_indices, strict=True)):
            bar.set_description(f"{method} {model.output_names[k]}")
            columns = list(idx)
            count, reason, t_hist, v_hist = train_subnet(
                net,
                np.ascontiguousarray(split.xs_train[:, columns]),
                split.ys_train[:, [k]],
                np.ascontiguousarray(split.xs_val[:, columns]),
                split.ys_val[:, [k]],
                rng,
                bar,
            )
            bar.update(total_per_output - count)
            iterations.append(count)
            reasons.append(reason)
            train_hist.append(np.array(t_hist))
            val_hist.append(np.array(v_hist))
    elapsed = time.perf_counter() - start
    train_losses = [
        _mse(net, split.xs_train[:, list(idx)], split.ys_train[:, [k]])
        for k, (net, idx) in enumerate(zip(model.subnetworks, model.input_indices, strict=True))
    ]
    has_val = split.x_val.shape[0] > 0
    val_losses = [
        _mse(net, split.xs_val[:, list(idx)], split.ys_val[:, [k]])
        for k, (net, idx) in enumerate(zip(model.subnetworks, model.input_indices, strict=True))
    ]
    report = TrainingReport(
        method=method,
        train_loss=float(np.mean(train_losses)),
        validation_loss=float(np.mean(val_losses)) if has_val else None,
        train_time=elapsed,
        iterations=max(iterations),
        iterations_per_output=tuple(iterations),
        train_rms=_rms(model, split.x_train, split.y_train),
        validation_rms=_rms(model, split.x_val, split.y_val) if has_val else None,
        stop_reasons=tuple(reasons),
        seed=int(seed),
        n_train=int(split.x_train.shape[0]),
        n_validation=int(split.x_val.shape[0]),
        train_history=tuple(train_hist),
        validation_history=tuple(val_hist),
    )
    model.training_info = {
        "method": method,
        "seed": int(seed),
        "model_seed": model.seed,
        "train_loss": report.train_loss,
        "validation_loss": report.validation_loss,
        "iterations": list(report.iterations_per_output),
        "train_rms": report.train_rms.tolist(),
        "validation_rms": None if report.validation_rms is None else report.validation_rms.tolist(),
        "n_train": report.n_train,
        "n_validation": report.n_validation,
        "train_time_s": elapsed,
    }
    return report


class _EarlyStopping:
    """Track the best validation loss; report when it has not improved for ``patience``."""

    def __init__(self, net: MLP, enabled: bool, patience: int, initial: float) -> None:
        self.net = net
        self.enabled = enabled and not math.isnan(initial)
        self.patience = patience
        self.best = initial
        self.best_theta = net.parameters
        self.fails = 0

    def update(self, validation_loss: float) -> bool:
        """Record a loss; return True when training should stop."""
        if not self.enabled:
            return False
        if validation_loss < self.best:
            self.best, self.best_theta, self.fails = validation_loss, self.net.parameters, 0
            return False
        self.fails += 1
        return self.fails >= self.patience

    def restore(self) -> None:
        """Put back the weights of the best validation loss."""
        if self.enabled:
            self.net._assign(self.best_theta)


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
    epochs = _check_int("epochs", epochs, 1)
    batch_size = _check_int("batch_size", batch_size, 1)
    patience = _check_int("patience", patience, 1)
    eta = check_positive("learning_rate", learning_rate)
    beta = check_positive("momentum", momentum, allow_zero=True)
    if beta >= 1.0:
        raise InvalidArgument(f"momentum must be in [0, 1); got {beta}")

    def train_subnet(
        net: MLP,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        x_val: NDArray[np.float64],
        y_val: NDArray[np.float64],
        rng: np.random.Generator,
        bar: tqdm,
    ) -> tuple[int, str, list[float], list[float]]:
        n = x.shape[0]
        velocity = np.zeros(net.n_parameters)
        t_hist, v_hist = [_mse(net, x, y)], [_mse(net, x_val, y_val)]
        stopper = _EarlyStopping(net, early_stopping, patience, v_hist[0])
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
            t_hist.append(_mse(net, x, y))
            v_hist.append(_mse(net, x_val, y_val))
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
        return epoch, reason, t_hist, v_hist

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
    ``mu_increase`` and the step is retried. The defaults are ``trainlm``'s.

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
    max_iterations = _check_int("max_iterations", max_iterations, 1)
    patience = _check_int("patience", patience, 1)
    mu0 = check_positive("mu", mu)
    dec = check_positive("mu_decrease", mu_decrease)
    inc = check_positive("mu_increase", mu_increase)
    if dec >= 1.0 or inc <= 1.0:
        raise InvalidArgument(f"mu_decrease must be < 1 and mu_increase > 1; got {dec} and {inc}")
    mu_limit = check_positive("mu_max", mu_max)
    min_grad = check_positive("min_gradient", min_gradient, allow_zero=True)
    goal_mse = check_positive("goal", goal, allow_zero=True)

    def train_subnet(
        net: MLP,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        x_val: NDArray[np.float64],
        y_val: NDArray[np.float64],
        rng: np.random.Generator,
        bar: tqdm,
    ) -> tuple[int, str, list[float], list[float]]:
        n_res = y.size
        damping = mu0
        theta = net.parameters
        residuals, jacobian = net.residuals_and_jacobian(x, y)
        sse = float(residuals @ residuals)
        t_hist, v_hist = [sse / n_res], [_mse(net, x_val, y_val)]
        stopper = _EarlyStopping(net, early_stopping, patience, v_hist[0])
        diagonal = np.diag_indices(net.n_parameters)
        reason = "max_iterations"
        iteration = 0
        while iteration < max_iterations:
            gradient = jacobian.T @ residuals
            if float(np.max(np.abs(gradient))) < min_grad:
                reason = "gradient"
                break
            if t_hist[-1] <= goal_mse:
                reason = "goal"
                break
            hessian = jacobian.T @ jacobian
            accepted = False
            while damping <= mu_limit:
                system = hessian.copy()
                system[diagonal] += damping
                try:
                    step = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(system), gradient)
                except np.linalg.LinAlgError:
                    damping *= inc
                    continue
                net._assign(theta + step)
                trial = (net.forward(x) - y).ravel()
                trial_sse = float(trial @ trial)
                if trial_sse < sse:
                    damping = max(damping * dec, 1e-20)
                    accepted = True
                    break
                damping *= inc
            if not accepted:
                net._assign(theta)
                reason = "mu_max"
                break
            iteration += 1
            theta = net.parameters
            residuals, jacobian = net.residuals_and_jacobian(x, y)
            sse = float(residuals @ residuals)
            t_hist.append(sse / n_res)
            v_hist.append(_mse(net, x_val, y_val))
            bar.update(1)
            bar.set_postfix(loss=f"{t_hist[-1]:.3g}", mu=f"{damping:.1e}", refresh=False)
            if stopper.update(v_hist[-1]):
                reason = "early_stopping"
                break
        stopper.restore()
        return iteration, reason, t_hist, v_hist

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
