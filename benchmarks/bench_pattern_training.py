"""The thesis's pattern back-propagation: compiled epochs against a numpy loop over patterns.

Run: ``python benchmarks/bench_pattern_training.py [--epochs N] [--samples N]``. Trains the
thesis-recipe NCTC network (two bipolar 10-5-1 sub-networks with biases, the two-link
backward-difference data of seed 0) with :func:`fbl_pin.neural.pattern_training.
train_pattern_backprop` (one CasADi update per pattern, :data:`CHUNK` patterns per call
of compiled C), and with the numpy loop over patterns the library used before (kept here
as the contender: eq. 3.9-3.12 per pattern, batched over the sub-networks), from the same
initial weights, scalers and presentation orders. Prints the CPU seconds per epoch of each
(the first compiled call, which may build the C, is excluded), their ratio, and the largest
difference of the trained weights.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fbl_pin import load_robot
from fbl_pin.learning import nctc_data
from fbl_pin.learning.recipes import THESIS_RECIPE_WITH_BIASES, thesis_model
from fbl_pin.neural.pattern_training import train_pattern_backprop


def numpy_epochs(model, x_scaled, d_scaled, epochs, eta, seed):
    """The contender: per-pattern numpy updates of every sub-network (biases trained)."""
    nets = model.subnetworks
    rng = np.random.default_rng(seed)
    rng.permutation(x_scaled.shape[0])  # _prepare's split draw is not used (no validation)
    parts, n = len(nets), x_scaled.shape[0]
    widest = max(len(idx) for idx in model.input_indices)
    x = np.zeros((n, parts, widest, 1))
    for k, idx in enumerate(model.input_indices):
        x[:, k, : len(idx), 0] = x_scaled[:, list(idx)]
    d = np.ascontiguousarray(d_scaled.reshape(n, parts, 1, 1))
    depth = nets[0].n_layers
    weights = [np.zeros((parts, nets[0].layer_sizes[1], widest))]
    weights += [np.stack([net.weights(layer) for net in nets]) for layer in range(1, depth)]
    for k, (net, idx) in enumerate(zip(nets, model.input_indices, strict=True)):
        weights[0][k, :, : len(idx)] = net.weights(0)
    bias = [np.stack([net.biases(layer)[:, None] for net in nets]) for layer in range(depth)]
    for _ in range(epochs):
        for index in rng.permutation(n):
            outputs = [x[index]]
            for w, b in zip(weights, bias, strict=True):
                outputs.append(np.tanh(0.5 * (np.matmul(w, outputs[-1]) + b)))
            z = outputs[-1]
            delta = 0.5 * (d[index] - z) * (1.0 - z * z)
            for layer in range(depth - 1, -1, -1):
                below = outputs[layer]
                if layer > 0:
                    upstream = (1.0 - below * below) * np.matmul(
                        weights[layer].transpose(0, 2, 1), delta
                    )
                step = eta * delta
                weights[layer] += np.matmul(step, below.transpose(0, 2, 1))
                bias[layer] += step
                if layer > 0:
                    delta = upstream
    return np.concatenate(
        [
            np.concatenate(
                [
                    np.concatenate(
                        [
                            (
                                weights[0][k, :, : len(idx)] if layer == 0 else weights[layer][k]
                            ).ravel(),
                            bias[layer][k, :, 0],
                        ]
                    )
                    for layer in range(depth)
                ]
            )
            for k, idx in enumerate(model.input_indices)
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--samples", type=int, default=10_000)
    args = parser.parse_args()
    plant = load_robot("two_link")
    recipe = THESIS_RECIPE_WITH_BIASES
    data = nctc_data(plant, seed=0, samples=args.samples, differences="backward")
    features, tau = data.nctc_features(), data.tau

    def fresh():
        return thesis_model(2, 0, recipe)

    common = dict(learning_rate=recipe.learning_rate, error_goal=0.0, biases=True, seed=0)
    train_pattern_backprop(fresh(), features, tau, max_epochs=1, progress=False, **common)
    compiled = fresh()
    start = time.process_time()
    train_pattern_backprop(
        compiled, features, tau, max_epochs=args.epochs, progress=False, **common
    )
    compiled_cpu = (time.process_time() - start) / args.epochs
    reference = fresh()
    reference.fit_scalers(features, tau)
    x_scaled = reference.input_scaler.transform(features)
    d_scaled = reference.output_scaler.transform(tau)
    start = time.process_time()
    with threadpool_limits(1):
        theta = numpy_epochs(reference, x_scaled, d_scaled, args.epochs, recipe.learning_rate, 0)
    numpy_cpu = (time.process_time() - start) / args.epochs
    trained = np.concatenate([net.parameters for net in compiled.subnetworks])
    print(f"{args.samples} patterns, {args.epochs} epochs, two 10-5-1 sub-networks with biases")
    print(f"compiled epochs : {compiled_cpu * 1e3:8.1f} ms CPU per epoch")
    print(f"numpy loop      : {numpy_cpu * 1e3:8.1f} ms CPU per epoch")
    print(f"ratio           : {numpy_cpu / compiled_cpu:8.1f}x")
    print(
        f"largest weight difference after {args.epochs} epochs: {np.abs(trained - theta).max():.2e}"
    )


if __name__ == "__main__":
    main()
