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

Speed: the updates are inherently sequential (each pattern sees the weights the previous
one left), so one pattern's update of every sub-network is one CasADi function
(:func:`_one_pattern`, the equations above on SX) and an epoch runs it as a ``mapaccum`` of
:data:`CHUNK` patterns per call, compiled to C once per architecture and machine
(:func:`~fbl_pin.toolchain.build.compile_function`, the toolchain's cache). An epoch of
10,000 patterns of the two-link NCTC network takes ~40 ms of CPU, against ~300 ms for the
numpy loop over patterns this replaced (the weights agree to 2e-14 after 20 epochs: the
same arithmetic in another summation order). Without a C compiler the same function runs
in CasADi's virtual machine: the same operations in the same order, slower.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .._validation import check_count, check_positive
from ..exceptions import CompilationError, InvalidArgument, TrainingDiverged
from ..toolchain.build import compile_function
from .model import NeuralModel
from .model_training import _mse, _prepare, _rms
from .network import MLP
from .training import PartResult, TrainingReport, make_report, training_info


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
        For a model that is not bipolar throughout or uneven depths, bad data, or a bad
        hyper-parameter.
    TrainingDiverged
        If an epoch leaves a non-finite weight (too large a ``learning_rate``); the
        model keeps the weights of the last finite epoch.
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
    n, parts = split.xs_train.shape[0], len(nets)
    sizes = [net.layer_sizes for net in nets]
    theta = np.concatenate([net.parameters for net in nets])
    if not biases:
        theta[_bias_mask(sizes)] = 0.0
    epoch_step = _epoch_function(sizes, model.input_indices, model.n_features, biases)
    xs = np.ascontiguousarray(split.xs_train.T)  # (n_features, N): one pattern per column
    ds = np.ascontiguousarray(split.ys_train.T)  # (parts, N)
    rate = np.full(parts, eta)  # set to 0 for a sub-network that reached the goal

    def epoch_mse() -> NDArray[np.float64]:
        _set_parameters(nets, theta)
        return np.array(
            [
                _mse(net, split.xs_train[:, list(idx)], split.ys_train[:, [k]])
                for k, (net, idx) in enumerate(zip(nets, model.input_indices, strict=True))
            ]
        )

    start = time.perf_counter()
    history = [epoch_mse()]
    stopped = np.zeros(parts, dtype=bool)
    done_at = np.full(parts, epochs)
    epoch = 0
    with (
        threadpool_limits(1),
        tqdm(total=epochs, desc="pattern backprop", disable=not progress, leave=False) as bar,
    ):
        for epoch in range(1, epochs + 1):
            order = rng.permutation(n) if shuffle else np.arange(n)
            stepped = epoch_step(theta, xs[:, order], ds[:, order], rate)
            if not np.isfinite(stepped).all():
                _set_parameters(nets, theta)  # the last finite weights
                raise TrainingDiverged(
                    f"pattern back-propagation diverged at epoch {epoch} (a weight became "
                    f"non-finite); reduce learning_rate (now {eta}). The model keeps the "
                    f"weights after epoch {epoch - 1}."
                )
            theta = stepped
            mse = epoch_mse()
            history.append(mse)
            bar.update(1)
            bar.set_postfix(mse=f"{float(mse.max()):.3g}", refresh=False)
            reached = (mse <= goal) & ~stopped
            done_at[reached] = epoch
            stopped |= reached
            rate[stopped] = 0.0
            if stopped.all():
                break
    _set_parameters(nets, theta)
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


#: Patterns per call of the compiled epoch (a CasADi ``mapaccum`` of the one-pattern
#: update); the remainder of an epoch goes through the one-pattern function.
CHUNK = 500

_Sizes = Sequence[tuple[int, ...]]


def _layer_slices(sizes: tuple[int, ...], start: int) -> list[tuple[int, int, int]]:
    """(weights start, bias start, end) of each layer in a flat MLP parameter vector."""
    slices = []
    for fan_in, fan_out in itertools.pairwise(sizes):
        slices.append((start, start + fan_in * fan_out, start + fan_in * fan_out + fan_out))
        start += fan_in * fan_out + fan_out
    return slices


def _offsets(sizes: _Sizes) -> list[int]:
    """Start of each sub-network's parameters in the stacked vector."""
    starts = [0]
    for layer_sizes in sizes:
        starts.append(starts[-1] + sum(a * b + b for a, b in itertools.pairwise(layer_sizes)))
    return starts


def _bias_mask(sizes: _Sizes) -> NDArray[np.bool_]:
    """True at every bias of the stacked parameter vector."""
    starts = _offsets(sizes)
    mask = np.zeros(starts[-1], dtype=bool)
    for layer_sizes, start in zip(sizes, starts, strict=False):
        for _, bias, end in _layer_slices(layer_sizes, start):
            mask[bias:end] = True
    return mask


def _set_parameters(nets: Sequence[MLP], theta: NDArray[np.float64]) -> None:
    """Write the stacked parameter vector back into the sub-networks."""
    starts = _offsets([net.layer_sizes for net in nets])
    for k, net in enumerate(nets):
        net.set_parameters(np.asarray(theta[starts[k] : starts[k + 1]], dtype=float))


def _one_pattern(
    sizes: _Sizes, indices: Sequence[tuple[int, ...]], n_features: int, biases: bool
) -> ca.Function:
    """``θ' = update(θ, x, d, η)``: eq. 3.6-3.12 for one pattern, every sub-network at once.

    ``θ`` stacks the sub-networks' flat parameters (per layer ``W`` row-major, then ``b``),
    ``x`` is the scaled feature vector (all ``n_features``, used or not), ``d`` the
    scaled targets (one per sub-network) and ``η`` the learning rate of each sub-network
    (0 once it reached the goal). Every error signal uses the weights before this
    pattern's update (eq. 3.10 before 3.11).
    """
    starts = _offsets(sizes)
    theta = ca.SX.sym("theta", starts[-1])
    x = ca.SX.sym("x", n_features)
    d = ca.SX.sym("d", len(sizes))
    rate = ca.SX.sym("rate", len(sizes))
    updated = []
    for k, (layer_sizes, idx) in enumerate(zip(sizes, indices, strict=True)):
        layers = _layer_slices(layer_sizes, starts[k])
        weights = [
            ca.reshape(theta[w:b], fan_in, fan_out).T  # row-major W (fan_out, fan_in)
            for (w, b, _), fan_in, fan_out in zip(
                layers, layer_sizes[:-1], layer_sizes[1:], strict=True
            )
        ]
        bias = [theta[b:end] for _, b, end in layers]
        outputs = [ca.vertcat(*[x[i] for i in idx])]
        for w, b in zip(weights, bias, strict=True):
            outputs.append(ca.tanh(0.5 * (ca.mtimes(w, outputs[-1]) + b)))  # eq. 3.6-3.7
        z = outputs[-1]
        delta = 0.5 * (d[k] - z) * (1.0 - z * z)  # eq. 3.9
        increments: list[ca.SX] = []
        for layer in range(len(weights) - 1, -1, -1):
            below = outputs[layer]
            step = rate[k] * delta
            increments[:0] = [
                ca.reshape(ca.mtimes(step, below.T).T, -1, 1),  # eq. 3.11-3.12, row-major
                step if biases else ca.SX.zeros(step.shape),
            ]
            if layer > 0:  # eq. 3.10, with the weights before this update
                delta = (1.0 - below * below) * ca.mtimes(weights[layer].T, delta)
        updated.append(theta[starts[k] : starts[k + 1]] + ca.vertcat(*increments))
    return ca.Function(
        "pattern_update",
        [theta, x, d, rate],
        [ca.vertcat(*updated)],
        ["theta", "x", "d", "rate"],
        ["theta_next"],
    )


_EpochStep = Callable[
    [NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    NDArray[np.float64],
]


@functools.lru_cache(maxsize=16)
def _compiled(
    sizes: tuple[tuple[int, ...], ...],
    indices: tuple[tuple[int, ...], ...],
    n_features: int,
    biases: bool,
) -> tuple[ca.Function, ca.Function]:
    """The one-pattern update and its :data:`CHUNK`-pattern ``mapaccum``, compiled to C.

    Built once per architecture and process, and the C library once per machine (the
    toolchain's cache). Without a working C compiler both run in CasADi's virtual machine:
    the same instructions in the same order, so the same numbers, only slower.
    """
    one = _one_pattern(sizes, indices, n_features, biases)
    chunk = one.mapaccum("pattern_chunk", CHUNK)
    try:
        return compile_function(one), compile_function(chunk)
    except CompilationError:
        return one, chunk


def _epoch_function(
    sizes: _Sizes, indices: Sequence[tuple[int, ...]], n_features: int, biases: bool
) -> _EpochStep:
    """One epoch: the patterns' columns in the given order, one update each."""
    one, chunk = _compiled(
        tuple(tuple(s) for s in sizes),
        tuple(tuple(i) for i in indices),
        int(n_features),
        bool(biases),
    )

    def epoch(
        theta: NDArray[np.float64],
        xs: NDArray[np.float64],
        ds: NDArray[np.float64],
        rate: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        n = xs.shape[1]
        state = ca.DM(theta)
        rates = np.repeat(rate[:, None], CHUNK, axis=1)
        full = n - n % CHUNK
        for begin in range(0, full, CHUNK):
            end = begin + CHUNK
            state = chunk(state, xs[:, begin:end], ds[:, begin:end], rates)[:, -1]
        for column in range(full, n):
            state = one(state, xs[:, column], ds[:, column], rate)
        return np.asarray(state, dtype=float).ravel()

    return epoch
