"""The thesis's training: pattern-by-pattern error back-propagation (thesis §3.3, eq. 3.8-3.12).

:func:`train_pattern_backprop` updates the weights after *every* training pair with a fixed
learning rate, exactly the increments of eq. 3.9-3.12, until the mean squared error of an
epoch falls below an error goal ("the above described algorithm is repeated with a
different set of training pair until the error in the output decrease to some specified
value", §3.3). For a network with two hidden layers (the thesis's 10-5-1) eq. 3.10 is
applied once per hidden layer::

    z = Γ(W₂ y₁),  y₁ = Γ(W₁ y₀),  y₀ = Γ(W₀ x)               (eq. 3.6-3.7)
    δ_z  = ½ (d − z)(1 − z²)                                    (eq. 3.9)
    δ_y1 = (1 − y₁²) W₂ᵀ δ_z,   δ_y0 = (1 − y₀²) W₁ᵀ δ_y1          (eq. 3.10)
    ΔW₂ = η δ_z y₁ᵀ,  ΔW₁ = η δ_y1 y₀ᵀ,  ΔW₀ = η δ_y0 xᵀ            (eq. 3.11-3.12)

The hidden-layer error signals are taken as printed (no ½, although Γ'(s) = ½ (1 − Γ²)):
the missing ½ doubles the hidden layers' effective learning rate, it does not change
the fixed points. Biases are not in eq. 3.6-3.7, so by default they are held at zero;
``biases=True`` adds the standard increment ``Δb = η δ`` (the change one would name if
the bias-free network cannot reach the thesis's accuracy: without biases every layer is
odd, ``z(−x) = −z(x)``, so the network must output the middle of the torque range at the
middle of the input box).

Speed: the updates are inherently sequential, so the only vectorisation is across the
sub-networks (they share no weights and see the same pattern index): one pattern costs
about 20 numpy calls for all sub-networks together, ~25 µs, i.e. ~0.25 s per epoch of
10,000 patterns on the two-link model.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .._validation import check_positive
from ..exceptions import InvalidArgument, TrainingDiverged
from .model import NeuralModel
from .model_training import _mse, _prepare, _rms
from .training import PartResult, TrainingReport, check_count, make_report, training_info


def train_pattern_backprop(
    model: NeuralModel,
    features: Any,
    targets: Any,
    *,
    learning_rate: float = 0.05,
    error_goal: float = 1e-4,
    max_epochs: int = 200,
    biases: bool = False,
    shuffle: bool = True,
    seed: int = 0,
    refit_scalers: bool = False,
    progress: bool = True,
) -> TrainingReport:
    """Train every sub-network pattern by pattern with eq. 3.8-3.12 (module docstring).

    Parameters
    ----------
    model : NeuralModel
        Trained in place. Its layers must all be bipolar (``output_activation="bipolar"``,
        the thesis's eq. 3.7): the output error signal of eq. 3.9 holds the Γ derivative.
        Its scalers are fitted on the data unless already set (or refitted with
        ``refit_scalers``); with the bipolar output the targets are scaled to ±0.9
        (:data:`~fbl_pin.neural.model.BIPOLAR_OUTPUT_LIMIT`), inside Γ's open range (−1, 1).
    features : array_like, shape (N, n_features)
        Physical inputs.
    targets : array_like, shape (N, n_outputs)
        Physical desired outputs (e.g. torques [N m]).
    learning_rate : float, optional
        The fixed η of eq. 3.11-3.12.
    error_goal : float, optional
        A sub-network stops once the mean squared error (scaled units) of an epoch is at
        or below this goal; stop reason ``"goal"``.
    max_epochs : int, optional
        Passes over the data at most; stop reason ``"max_iterations"``.
    biases : bool, optional
        Train biases too (standard increment ``Δb = η δ``). False (the thesis's equations)
        sets them to zero and keeps them there.
    shuffle : bool, optional
        Present the patterns in a new seeded random order each epoch (consecutive samples
        of an experiment are nearly equal, so time order would bias the updates); False
        presents them in recorded order.
    seed : int, optional
        Seed of the presentation order.
    refit_scalers : bool, optional
        Refit the scalers even if the model has them (not for fine-tuning: the weights
        belong to the old scaling).
    progress : bool, optional
        Show a tqdm progress bar.

    Returns
    -------
    TrainingReport
        ``method="pattern-backprop"``; ``train_history`` holds each epoch's MSE.

    Raises
    ------
    InvalidArgument
        For a model that is not bipolar throughout or uneven depths, bad data, a bad
        hyper-parameter, or a diverging run.
    """
    eta = check_positive("learning_rate", learning_rate)
    goal = check_positive("error_goal", error_goal, allow_zero=True)
    epochs = check_count("max_epochs", max_epochs, 1)
    if model.output_activation != "bipolar":
        raise InvalidArgument(
            "pattern back-propagation (eq. 3.9) needs a bipolar output layer: build the "
            "model with output_activation='bipolar'"
        )
    rng = np.random.default_rng(seed)
    split = _prepare(model, features, targets, 0.0, rng, refit_scalers)
    nets = model.subnetworks
    depth = nets[0].n_layers
    if any(net.n_layers != depth or net.layer_sizes[1:] != nets[0].layer_sizes[1:] for net in nets):
        raise InvalidArgument("all sub-networks must have the same hidden layers")
    widest = max(len(idx) for idx in model.input_indices)
    n, parts = split.xs_train.shape[0], len(nets)
    # Patterns (N, parts, widest, 1): each sub-network's own inputs, zero-padded.
    x = np.zeros((n, parts, widest, 1))
    for k, idx in enumerate(model.input_indices):
        x[:, k, : len(idx), 0] = split.xs_train[:, list(idx)]
    d = np.ascontiguousarray(split.ys_train.T.reshape(parts, n).T.reshape(n, parts, 1, 1))
    # Stacked weights (parts, fan_out, fan_in), padded input columns zero (they stay zero:
    # their increments are δ · 0).
    weights = [np.zeros((parts, nets[0].layer_sizes[1], widest))]
    weights += [
        np.zeros((parts, nets[0].layer_sizes[layer_index + 1], nets[0].layer_sizes[layer_index]))
        for layer_index in range(1, depth)
    ]
    bias = [
        np.zeros((parts, nets[0].layer_sizes[layer_index + 1], 1)) for layer_index in range(depth)
    ]
    for k, (net, idx) in enumerate(zip(nets, model.input_indices, strict=True)):
        weights[0][k, :, : len(idx)] = net.weights(0)
        for layer_index in range(1, depth):
            weights[layer_index][k] = net.weights(layer_index)
        if biases:
            for layer_index in range(depth):
                bias[layer_index][k, :, 0] = net.biases(layer_index)
    rate = np.full((parts, 1, 1), eta)  # set to 0 for a sub-network that reached the goal

    def forward(pattern: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        outputs = [pattern]
        for w, b in zip(weights, bias, strict=True):
            outputs.append(np.tanh(0.5 * (np.matmul(w, outputs[-1]) + b)))
        return outputs

    def epoch_mse() -> NDArray[np.float64]:
        a = x[:, :, :, 0].transpose(1, 0, 2)  # (parts, N, widest)
        for w, b in zip(weights, bias, strict=True):
            a = np.tanh(0.5 * (np.matmul(a, w.transpose(0, 2, 1)) + b.transpose(0, 2, 1)))
        error = a[:, :, 0] - d[:, :, 0, 0].T
        return np.asarray(np.mean(error * error, axis=1))

    start = time.perf_counter()
    history = [epoch_mse()]
    stopped = np.zeros(parts, dtype=bool)
    done_at = np.full(parts, epochs)
    epoch = 0
    transposed = [(0, 2, 1)] * depth
    with (
        threadpool_limits(1),
        tqdm(total=epochs, desc="pattern backprop", disable=not progress, leave=False) as bar,
    ):
        for epoch in range(1, epochs + 1):
            order = rng.permutation(n) if shuffle else range(n)
            for index in order:
                outputs = forward(x[index])
                z = outputs[-1]
                delta = 0.5 * (d[index] - z) * (1.0 - z * z)  # eq. 3.9
                for layer in range(depth - 1, -1, -1):
                    below = outputs[layer]
                    if layer > 0:  # eq. 3.10, with the weights before this update
                        upstream = (1.0 - below * below) * np.matmul(
                            weights[layer].transpose(transposed[layer]), delta
                        )
                    step = rate * delta
                    weights[layer] += np.matmul(step, below.transpose(0, 2, 1))  # 3.11-3.12
                    if biases:
                        bias[layer] += step
                    if layer > 0:
                        delta = upstream
            mse = epoch_mse()
            history.append(mse)
            bar.update(1)
            bar.set_postfix(mse=f"{float(mse.max()):.3g}", refresh=False)
            if not np.all(np.isfinite(mse)):
                raise TrainingDiverged(
                    f"pattern back-propagation diverged at epoch {epoch}; reduce "
                    f"learning_rate (now {eta})"
                )
            reached = (mse <= goal) & ~stopped
            done_at[reached] = epoch
            stopped |= reached
            rate[stopped] = 0.0
            if stopped.all():
                break
    for k, (net, idx) in enumerate(zip(nets, model.input_indices, strict=True)):
        theta = []
        for layer_index in range(depth):
            w = weights[0][k, :, : len(idx)] if layer_index == 0 else weights[layer_index][k]
            theta += [w.ravel(), bias[layer_index][k, :, 0]]
        net.set_parameters(np.concatenate(theta))
    results = [
        PartResult(
            int(min(done_at[k], epoch)),
            "goal" if stopped[k] else "max_iterations",
            [float(h[k]) for h in history],
            [math.nan] * len(history),
        )
        for k in range(parts)
    ]
    train_losses = [
        _mse(net, split.xs_train[:, list(idx)], split.ys_train[:, [k]])
        for k, (net, idx) in enumerate(zip(nets, model.input_indices, strict=True))
    ]
    report = make_report(
        "pattern-backprop",
        seed,
        results,
        time.perf_counter() - start,
        (train_losses, None),
        (_rms(model, split.x_train, split.y_train), None),
        (n, 0),
    )
    model.training_info = training_info(report, model.seed)
    model.training_info.update(
        learning_rate=eta, error_goal=goal, biases=biases, shuffle=shuffle, epochs=epoch
    )
    return report
