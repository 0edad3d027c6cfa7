"""Backprop vs Levenberg–Marquardt on the thesis's two-link torque map, and forward-pass cost.

Run: ``python benchmarks/bench_training.py [--samples N]``. Prints side by side: final losses,
RMS torque error [N m], training time [s] and iterations for both trainers (and for both
output activations), then the cost of one single-sample evaluation [µs] through the numpy
fast path, the validated numpy path and the exported casadi Function.
OpenBLAS threads spin-wait on a busy machine; set ``OPENBLAS_NUM_THREADS=1`` for stable timings.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

from fbl_pin.neural import (
    NeuralModel,
    TrainingReport,
    joint_feature_names,
    nctc_input_indices,
    train_backprop,
    train_levenberg_marquardt,
)

M1, M2, L1, L2, G = 2.0, 3.0, 1.0, 1.5, 9.81  # thesis §5.1 [kg, kg, m, m, m/s²]


def two_link_torque(features: np.ndarray) -> np.ndarray:
    """Inverse dynamics of the thesis's arm, eq. 4.4, as the oracle torque map [N m]."""
    q1, q2, dq1, dq2, a1, a2 = features.T
    c2, s2 = np.cos(q2), np.sin(q2)
    m11 = (M1 + M2) * L1**2 + M2 * L2**2 + 2 * M2 * L1 * L2 * c2
    m12 = M2 * L2**2 + M2 * L1 * L2 * c2
    tau1 = (
        m11 * a1
        + m12 * a2
        - M2 * L1 * L2 * (2 * dq1 * dq2 + dq2**2) * s2
        + (M1 + M2) * G * L1 * np.cos(q1)
        + M2 * G * L2 * np.cos(q1 + q2)
    )
    tau2 = m12 * a1 + M2 * L2**2 * a2 + M2 * L1 * L2 * dq1**2 * s2 + M2 * G * L2 * np.cos(q1 + q2)
    return np.c_[tau1, tau2]


def sample(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    limits = np.array([np.pi, np.pi, 2.0, 2.0, 5.0, 5.0])  # [rad, rad, rad/s, rad/s, rad/s²...]
    x = rng.uniform(-limits, limits, (n, 6))
    return x, two_link_torque(x)


def microseconds(call: Callable[[], object], repeats: int = 5, number: int = 5000) -> float:
    """Best-of-``repeats`` mean time of one call [µs]."""
    for _ in range(200):
        call()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            call()
        best = min(best, (time.perf_counter() - start) / number)
    return best * 1e6


def row(label: str, report: TrainingReport, test_rms: np.ndarray) -> str:
    return (
        f"{label:<22} {report.train_loss:>10.2e} {report.validation_loss or np.nan:>10.2e} "
        f"{report.iterations:>6d} {report.train_time:>8.2f} "
        f"{1e3 * report.train_time / max(1, sum(report.iterations_per_output)):>8.2f} "
        f"{test_rms[0]:>8.3f} {test_rms[1]:>8.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--epochs", type=int, default=300)
    parser.add_argument("--lm-iterations", type=int, default=100)
    args = parser.parse_args()
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}")
    x, y = sample(args.samples, seed=0)
    x_test, y_test = sample(2000, seed=1)
    print(
        f"two-link torque map, {args.samples} samples (15 % validation), test set 2000; "
        f"torque std {np.round(y.std(axis=0), 1)} N m; sub-networks 10-5-1"
    )
    header = (
        f"{'trainer':<22} {'train MSE':>10} {'val MSE':>10} {'iters':>6} {'time s':>8} "
        f"{'ms/iter':>8} {'rms τ1':>8} {'rms τ2':>8}"
    )
    print(header + "\n" + "-" * len(header))
    fast_model = None
    for activation in ("linear", "bipolar"):
        for name in ("backprop", "LM"):
            model = NeuralModel(
                6,
                nctc_input_indices(2),
                output_activation=activation,  # type: ignore[arg-type]
                seed=0,
                feature_names=joint_feature_names(2),
                output_names=("tau1", "tau2"),
            )
            if name == "LM":
                report = train_levenberg_marquardt(
                    model, x, y, max_iterations=args.lm_iterations, progress=False
                )
            else:
                report = train_backprop(model, x, y, epochs=args.epochs, progress=False)
            test_rms = np.sqrt(np.mean((model.predict(x_test) - y_test) ** 2, axis=0))
            print(row(f"{name} ({activation} out)", report, test_rms))
            if name == "LM" and activation == "linear":
                fast_model = model
    print("(MSE in scaled units; rms on the test set [N m]; iters = max over the sub-networks)")
    assert fast_model is not None
    function = fast_model.to_casadi()
    feature = x_test[0].copy()
    print("\nsingle-sample forward pass, 2 sub-networks 10-5-1 [µs per call]")
    timings = {
        "NeuralModel.predict_one (numpy fast path)": lambda: fast_model.predict_one(feature),
        "NeuralModel.predict (validated)": lambda: fast_model.predict(feature),
        "casadi Function(numpy array)": lambda: function(feature),
        "MLP.forward_one (one sub-network)": lambda: fast_model.subnetworks[0].forward_one(feature),
    }
    for label, call in timings.items():
        print(f"{label:<44} {microseconds(call):>8.2f}")


if __name__ == "__main__":
    main()
