"""Training of an :class:`~fbl_pin.neural.AffineNeuralModel` by Levenberg–Marquardt.

Every joint's pair (α_i, β_i) is fitted jointly on the scaled residual
``a_i(x) + b_i(q)·v − τ_i`` and its composed Jacobian (see
:meth:`AffineNeuralModel.residuals_and_jacobian`), by the Levenberg–Marquardt iteration of
:mod:`fbl_pin.neural.levenberg_marquardt` and the protocol of :mod:`fbl_pin.neural.training`
(seeded validation split, early stopping, deterministic weights).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from .._validation import check_count, check_matrix
from ..exceptions import InvalidArgument
from .affine import AffineNeuralModel
from .levenberg_marquardt import DampingRules, levenberg_marquardt
from .training import (
    PartResult,
    TrainingReport,
    make_report,
    train_parts,
    training_info,
    validation_split,
)

_Data = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


class _Joint:
    """One joint's (α_i, β_i) pair with its scaled data (a LeastSquaresProblem)."""

    def __init__(
        self, model: AffineNeuralModel, joint: int, training: _Data, validation: _Data
    ) -> None:
        self.model = model
        self.joint = joint
        self.xs, self.vs, self.ys = training
        self.xv, self.vv, self.yv = validation

    def parameters(self) -> NDArray[np.float64]:
        return self.model.parameters(self.joint)

    def assign(self, theta: NDArray[np.float64]) -> None:
        self.model._assign(self.joint, theta)

    def residuals(self) -> NDArray[np.float64]:
        return self.model._forward_joint(self.joint, self.xs, self.vs) - self.ys

    def residuals_and_jacobian(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.model.residuals_and_jacobian(self.joint, self.xs, self.vs, self.ys)

    def validation_loss(self) -> float:
        if self.xv.shape[0] == 0:
            return math.nan
        return float(
            np.mean((self.model._forward_joint(self.joint, self.xv, self.vv) - self.yv) ** 2)
        )


def train_affine_levenberg_marquardt(
    model: AffineNeuralModel,
    state: Any,
    v: Any,
    tau: Any,
    *,
    max_iterations: int = 300,
    mu: float = 1e-3,
    mu_decrease: float = 0.1,
    mu_increase: float = 10.0,
    mu_max: float = 1e10,
    validation_fraction: float = 0.15,
    early_stopping: bool = True,
    patience: int = 6,
    seed: int = 0,
    refit_scalers: bool = False,
    progress: bool = True,
) -> TrainingReport:
    """Train every joint's (α_i, β_i) jointly by Levenberg–Marquardt (``trainlm`` rules).

    Parameters
    ----------
    model : AffineNeuralModel
        Trained in place; scalers fitted on the training split unless already set.
    state : array_like, shape (N, 2n)
        ``[q, q̇]`` [rad, rad/s].
    v : array_like, shape (N, n)
        Linear-loop inputs [rad/s²] (the realised accelerations, see
        :func:`fbl_pin.learning.nfl_data`).
    tau : array_like, shape (N, n)
        Torques [N m].
    max_iterations, mu, mu_decrease, mu_increase, mu_max, validation_fraction, \
early_stopping, patience, seed, refit_scalers, progress
        As in :func:`~fbl_pin.neural.train_levenberg_marquardt`.

    Returns
    -------
    TrainingReport
        ``method = "levenberg-marquardt-affine"``; losses in scaled units, RMS errors in
        [N m].

    Raises
    ------
    InvalidArgument
        For non-finite data, mismatched shapes or a bad hyper-parameter.
    """
    n = model.n_joints
    x = check_matrix("state", state, 2 * n, min_rows=2)
    w = check_matrix("v", v, n, min_rows=2)
    y = check_matrix("tau", tau, n, min_rows=2)
    if not x.shape[0] == w.shape[0] == y.shape[0]:
        raise InvalidArgument(
            f"state, v and tau must have the same number of samples; got {x.shape[0]}, "
            f"{w.shape[0]} and {y.shape[0]}"
        )
    max_iterations = check_count("max_iterations", max_iterations, 1)
    patience = check_count("patience", patience, 1)
    rules = DampingRules.checked(mu, mu_decrease, mu_increase, mu_max)
    train, val = validation_split(x.shape[0], validation_fraction, np.random.default_rng(seed))
    if refit_scalers or not model.is_fitted:
        model.fit_scalers(x[train], w[train], y[train])
    sx, sv, st = model._scalers()
    xs, vs, ys = sx.transform(x), sv.transform(w), st.transform(y)

    def train_part(joint: int, bar: tqdm) -> PartResult:
        problem = _Joint(
            model,
            joint,
            (xs[train], vs[train], ys[train, joint]),
            (xs[val], vs[val], ys[val, joint]),
        )
        return levenberg_marquardt(
            problem,
            rules,
            max_iterations=max_iterations,
            early_stopping=early_stopping,
            patience=patience,
            bar=bar,
        )

    method = "levenberg-marquardt-affine"
    labels = [f"joint {joint + 1}" for joint in range(n)]
    results, elapsed = train_parts(method, labels, max_iterations, progress, train_part)

    def losses(rows: NDArray[np.intp]) -> NDArray[np.float64]:
        return np.array(
            [
                float(np.mean((model._forward_joint(j, xs[rows], vs[rows]) - ys[rows, j]) ** 2))
                for j in range(n)
            ]
        )

    def rms(rows: NDArray[np.intp]) -> NDArray[np.float64]:
        return np.sqrt(np.mean((model.predict(x[rows], w[rows]) - y[rows]) ** 2, axis=0))

    has_val = val.size > 0
    report = make_report(
        method,
        seed,
        results,
        elapsed,
        (losses(train).tolist(), losses(val).tolist() if has_val else None),
        (rms(train), rms(val) if has_val else None),
        (train.size, val.size),
    )
    model.training_info = training_info(report, model.seed)
    return report
