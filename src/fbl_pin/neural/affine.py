"""Control-affine neural model τ = α(x) + β(x) v of neuro-feedback linearization (thesis §4.5).

Feedback linearization of the arm with output ``y = q`` is ``u = α(x) + β(x) v`` with
``α = h(q, q̇)`` and ``β = M(q)`` (§4.1: ``(z, v) ↦ (x, α + β v)``). NFL replaces the
Lie-derivative law by networks trained on measured data. Instead of one black box of
``(q, q̇, v)`` this model keeps the structure: per joint ``i``

    τ_i = α_i(q, q̇) + Σ_j β_ij(q) v_j,

with ``α_i`` a small MLP of the state and the row ``β_i`` a small MLP of the positions (the
decoupling matrix of a rigid arm depends on ``q`` only). Both are trained jointly, by
Levenberg–Marquardt on the composed residual Jacobian ``[∂α/∂θ_α, Σ_j v_j ∂β_j/∂θ_β]``.
The structure makes the map affine in ``v`` by construction (the closed loop is linear in
the new input whatever the training error), and gives β as an estimate of ``M(q)`` that
can be checked against the physics.

Scaling: the state, ``v`` and ``τ`` are min-max scaled to ±1; in scaled units the model is
``τ_s = a(x_s) + b(q_s) v_s``, which is affine in ``v`` exactly when the physical map is.
"""

from __future__ import annotations

import json
import math
import os
import time
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .._files import atomic_savez
from .._validation import check_matrix, check_positive
from ..exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from .network import MLP
from .scaling import MinMaxScaler
from .training import TrainingReport

FORMAT_NAME = "fbl_pin.affine_model"
FORMAT_VERSION = 1


class AffineNeuralModel:
    """τ = α(q, q̇) + β(q) v with one (α_i, β_i) pair of MLPs per joint.

    Parameters
    ----------
    n_joints : int
        Number of joints ``n``.
    hidden : sequence of int, optional
        Hidden layers of every α_i network (inputs ``[q, q̇]``, one output).
    beta_hidden : sequence of int, optional
        Hidden layers of every β_i network (inputs ``q``, ``n`` outputs).
    seed : int, optional
        Seed of the initial weights.

    Attributes
    ----------
    state_scaler, input_scaler, output_scaler : MinMaxScaler or None
        Scalers of ``x = [q, q̇]``, ``v`` and ``τ``; set by training or :meth:`fit_scalers`.
    training_info : dict
        Description of the last training.
    metadata : dict
        Robot, joint count and role read from file by :func:`load_affine_model`.
    """

    def __init__(
        self,
        n_joints: int,
        hidden: Sequence[int] = (10, 5),
        beta_hidden: Sequence[int] = (10,),
        seed: int = 0,
    ) -> None:
        if not isinstance(n_joints, int) or isinstance(n_joints, bool) or n_joints < 1:
            raise InvalidArgument(f"n_joints must be a positive integer; got {n_joints!r}")
        self.n_joints = n_joints
        self.hidden = tuple(int(h) for h in hidden)
        self.beta_hidden = tuple(int(h) for h in beta_hidden)
        self.seed = int(seed)
        rng = np.random.default_rng(self.seed)
        n = n_joints
        self.alphas: tuple[MLP, ...] = tuple(
            MLP(2 * n, 1, self.hidden, "linear", rng) for _ in range(n)
        )
        self.betas: tuple[MLP, ...] = tuple(
            MLP(n, n, self.beta_hidden, "linear", rng) for _ in range(n)
        )
        self.state_scaler: MinMaxScaler | None = None
        self.input_scaler: MinMaxScaler | None = None
        self.output_scaler: MinMaxScaler | None = None
        self.training_info: dict[str, Any] = {}
        self.metadata: dict[str, Any] = {}
        self._xs = np.empty(2 * n)
        self._beta = np.empty((n, n))
        self._alpha = np.empty(n)

    @property
    def is_fitted(self) -> bool:
        """Whether the scalers are set."""
        return None not in (self.state_scaler, self.input_scaler, self.output_scaler)

    def fit_scalers(self, state: Any, v: Any, tau: Any) -> None:
        """Fit the three scalers on physical data ``(N, 2n)``, ``(N, n)``, ``(N, n)``."""
        n = self.n_joints
        self.state_scaler = MinMaxScaler.fit(check_matrix("state", state, 2 * n), name="state")
        self.input_scaler = MinMaxScaler.fit(check_matrix("v", v, n), name="v")
        self.output_scaler = MinMaxScaler.fit(check_matrix("tau", tau, n), name="tau")

    def _scalers(self) -> tuple[MinMaxScaler, MinMaxScaler, MinMaxScaler]:
        if self.state_scaler is None or self.input_scaler is None or self.output_scaler is None:
            raise InvalidArgument(
                "the model's scalers are not fitted; train it first or call fit_scalers"
            )
        return self.state_scaler, self.input_scaler, self.output_scaler

    # -- evaluation ------------------------------------------------------------------------
    def _scaled_terms(
        self, xs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Scaled a (N, n) and b (N, n, n) for scaled states (N, 2n)."""
        n = self.n_joints
        a = np.hstack([net.forward(xs) for net in self.alphas])
        b = np.stack([net.forward(xs[:, :n]) for net in self.betas], axis=1)
        return a, b

    def _physical(
        self, a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        _, input_scaler, output_scaler = self._scalers()
        g_v, o_v = input_scaler.gain, input_scaler.offset
        g_t, o_t = output_scaler.gain, output_scaler.offset
        beta = b * g_v[None, None, :] / g_t[None, :, None]
        alpha = (a - np.einsum("nij,j->ni", b, g_v * o_v)) / g_t + o_t
        return alpha, beta

    def alpha_beta(self, q: Any, dq: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Physical α [N m] and β [kg m²] at states ``q`` [rad], ``q̇`` [rad/s].

        Parameters
        ----------
        q, dq : array_like, shape (n,) or (N, n)

        Returns
        -------
        alpha : numpy.ndarray, shape (n,) or (N, n)
            Estimate of h(q, q̇).
        beta : numpy.ndarray, shape (n, n) or (N, n, n)
            Estimate of M(q).
        """
        single = np.ndim(q) == 1
        n = self.n_joints
        qq = check_matrix("q", np.atleast_2d(q), n)
        vv = check_matrix("dq", np.atleast_2d(dq), n)
        if qq.shape != vv.shape:
            raise InvalidArgument("q and dq must have the same shape")
        state_scaler, _, _ = self._scalers()
        xs = state_scaler.transform(np.hstack([qq, vv]))
        alpha, beta = self._physical(*self._scaled_terms(xs))
        return (alpha[0], beta[0]) if single else (alpha, beta)

    def predict(self, state: Any, v: Any) -> NDArray[np.float64]:
        """Torques τ = α(x) + β(x) v [N m] for states ``[q, q̇]`` and inputs ``v`` [rad/s²].

        Parameters
        ----------
        state : array_like, shape (2n,) or (N, 2n)
        v : array_like, shape (n,) or (N, n)

        Raises
        ------
        InvalidArgument
            If a shape is wrong, a value is not finite or the model is not fitted.
        """
        single = np.ndim(state) == 1
        n = self.n_joints
        x = check_matrix("state", np.atleast_2d(state), 2 * n)
        w = check_matrix("v", np.atleast_2d(v), n)
        if x.shape[0] != w.shape[0]:
            raise InvalidArgument("state and v must have the same number of rows")
        state_scaler, _, _ = self._scalers()
        alpha, beta = self._physical(*self._scaled_terms(state_scaler.transform(x)))
        tau = alpha + np.einsum("nij,nj->ni", beta, w)
        return tau[0] if single else tau

    def predict_one(
        self, q: NDArray[np.float64], dq: NDArray[np.float64], v: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Fast, unvalidated :meth:`predict` for one state, for control loops.

        Returns a new (n,) array; reuses internal buffers (not thread-safe).
        """
        state_scaler, input_scaler, output_scaler = self._scalers()
        n = self.n_joints
        xs = self._xs
        xs[:n] = q
        xs[n:] = dq
        xs -= state_scaler.offset
        xs *= state_scaler.gain
        vs = (v - input_scaler.offset) * input_scaler.gain
        qs = xs[:n]
        out = self._alpha
        for i in range(n):
            out[i] = self.alphas[i].forward_one(xs)[0] + self.betas[i].forward_one(qs) @ vs
        return out / output_scaler.gain + output_scaler.offset

    def to_casadi(self, name: str = "affine_neural_model") -> casadi.Function:
        """Export τ = α(q, q̇) + β(q) v, scaling included, as an SX ``casadi.Function``.

        Inputs ``q``, ``dq``, ``v`` (n × 1 each), output ``tau``; the same expression as
        :meth:`predict_one`, with the weights as constants (for code generation).

        Raises
        ------
        InvalidArgument
            If the model is not fitted.
        """
        state_scaler, input_scaler, output_scaler = self._scalers()
        n = self.n_joints
        q, dq, v = (casadi.SX.sym(port, n) for port in ("q", "dq", "v"))
        xs = (casadi.vertcat(q, dq) - state_scaler.offset) * state_scaler.gain
        vs = (v - input_scaler.offset) * input_scaler.gain
        scaled = [
            alpha.forward_symbolic(xs) + casadi.dot(beta.forward_symbolic(xs[:n]), vs)
            for alpha, beta in zip(self.alphas, self.betas, strict=True)
        ]
        tau = casadi.vertcat(*scaled) / output_scaler.gain + output_scaler.offset
        return casadi.Function(name, [q, dq, v], [tau], ["q", "dq", "v"], ["tau"])

    # -- parameters ------------------------------------------------------------------------
    def parameters(self, joint: int) -> NDArray[np.float64]:
        """Flat parameters ``[θ_α, θ_β]`` of joint ``joint``'s pair of networks (a copy)."""
        return np.concatenate([self.alphas[joint].parameters, self.betas[joint].parameters])

    def _assign(self, joint: int, theta: NDArray[np.float64]) -> None:
        split = self.alphas[joint].n_parameters
        self.alphas[joint]._assign(theta[:split])
        self.betas[joint]._assign(theta[split:])

    def residuals_and_jacobian(
        self,
        joint: int,
        xs: NDArray[np.float64],
        vs: NDArray[np.float64],
        target: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Scaled residuals ``a_i + b_i·v − τ_i`` (N,) and their Jacobian (N, P_α + P_β)."""
        n = self.n_joints
        za, ja = self.alphas[joint].residuals_and_jacobian(xs, np.zeros((xs.shape[0], 1)))
        zb, jb = self.betas[joint].residuals_and_jacobian(xs[:, :n], np.zeros((xs.shape[0], n)))
        zb = zb.reshape(-1, n)
        residuals = za + np.einsum("nj,nj->n", zb, vs) - target
        composed = np.einsum("nj,njp->np", vs, jb.reshape(xs.shape[0], n, -1))
        return residuals, np.hstack([ja, composed])

    def _forward_joint(
        self, joint: int, xs: NDArray[np.float64], vs: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        n = self.n_joints
        a = self.alphas[joint].forward(xs)[:, 0]
        b = self.betas[joint].forward(xs[:, :n])
        return a + np.einsum("nj,nj->n", b, vs)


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
        :mod:`fbl_pin.neural.data`).
    tau : array_like, shape (N, n)
        Torques [N m].
    max_iterations, mu, mu_decrease, mu_increase, mu_max, validation_fraction,
    early_stopping, patience, seed, refit_scalers, progress
        As in :func:`~fbl_pin.neural.train_levenberg_marquardt`.

    Returns
    -------
    TrainingReport
        ``method = "levenberg-marquardt-affine"``; losses in scaled units.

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
    if not isinstance(max_iterations, int) or max_iterations < 1:
        raise InvalidArgument(f"max_iterations must be an integer >= 1; got {max_iterations!r}")
    if not isinstance(patience, int) or patience < 1:
        raise InvalidArgument(f"patience must be an integer >= 1; got {patience!r}")
    mu0 = check_positive("mu", mu)
    dec, inc = (
        check_positive("mu_decrease", mu_decrease),
        check_positive("mu_increase", mu_increase),
    )
    if dec >= 1.0 or inc <= 1.0:
        raise InvalidArgument(f"mu_decrease must be < 1 and mu_increase > 1; got {dec} and {inc}")
    mu_limit = check_positive("mu_max", mu_max)
    fraction = check_positive("validation_fraction", validation_fraction, allow_zero=True)
    if fraction >= 1.0:
        raise InvalidArgument(f"validation_fraction must be in [0, 1); got {fraction}")
    rng = np.random.default_rng(seed)
    count = x.shape[0]
    n_val = min(count - 1, max(1, round(fraction * count))) if fraction > 0.0 else 0
    order = rng.permutation(count)
    train, val = np.sort(order[n_val:]), np.sort(order[:n_val])
    if refit_scalers or not model.is_fitted:
        model.fit_scalers(x[train], w[train], y[train])
    sx, sv, st = model._scalers()
    xs, vs, ys = sx.transform(x), sv.transform(w), st.transform(y)
    start = time.perf_counter()
    iterations, reasons, t_hists, v_hists = [], [], [], []
    with (
        threadpool_limits(1),
        tqdm(total=max_iterations * n, desc="lm-affine", disable=not progress, leave=False) as bar,
    ):
        for joint in range(n):
            result = _lm_joint(
                model,
                joint,
                (xs[train], vs[train], ys[train, joint]),
                (xs[val], vs[val], ys[val, joint]),
                max_iterations,
                (mu0, dec, inc, mu_limit),
                early_stopping,
                patience,
                bar,
            )
            iterations.append(result[0])
            reasons.append(result[1])
            t_hists.append(np.array(result[2]))
            v_hists.append(np.array(result[3]))
    elapsed = time.perf_counter() - start

    def losses(rows: NDArray[np.intp]) -> NDArray[np.float64]:
        return np.array(
            [
                float(np.mean((model._forward_joint(j, xs[rows], vs[rows]) - ys[rows, j]) ** 2))
                for j in range(n)
            ]
        )

    def rms(rows: NDArray[np.intp]) -> NDArray[np.float64]:
        return np.sqrt(np.mean((model.predict(x[rows], w[rows]) - y[rows]) ** 2, axis=0))

    has_val = n_val > 0
    report = TrainingReport(
        method="levenberg-marquardt-affine",
        train_loss=float(np.mean(losses(train))),
        validation_loss=float(np.mean(losses(val))) if has_val else None,
        train_time=elapsed,
        iterations=max(iterations),
        iterations_per_output=tuple(iterations),
        train_rms=rms(train),
        validation_rms=rms(val) if has_val else None,
        stop_reasons=tuple(reasons),
        seed=int(seed),
        n_train=int(train.size),
        n_validation=int(n_val),
        train_history=tuple(t_hists),
        validation_history=tuple(v_hists),
    )
    model.training_info = {
        "method": report.method,
        "seed": int(seed),
        "model_seed": model.seed,
        "train_loss": report.train_loss,
        "validation_loss": report.validation_loss,
        "iterations": list(report.iterations_per_output),
        "train_rms": report.train_rms.tolist(),
        "n_train": report.n_train,
        "n_validation": report.n_validation,
        "train_time_s": elapsed,
    }
    return report


def _lm_joint(
    model: AffineNeuralModel,
    joint: int,
    training: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    validation: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    max_iterations: int,
    damping_rules: tuple[float, float, float, float],
    early_stopping: bool,
    patience: int,
    bar: Any,
) -> tuple[int, str, list[float], list[float]]:
    """LM on one joint's pair; returns iterations, stop reason and loss histories."""
    xs, vs, ys = training
    xv, vv, yv = validation
    damping, dec, inc, mu_limit = damping_rules
    has_val = xv.shape[0] > 0

    def val_loss() -> float:
        if not has_val:
            return math.nan
        return float(np.mean((model._forward_joint(joint, xv, vv) - yv) ** 2))

    theta = model.parameters(joint)
    residuals, jacobian = model.residuals_and_jacobian(joint, xs, vs, ys)
    sse = float(residuals @ residuals)
    t_hist, v_hist = [sse / ys.size], [val_loss()]
    best, best_theta, fails = v_hist[0], theta.copy(), 0
    use_val = early_stopping and has_val
    diagonal = np.diag_indices(theta.size)
    reason, iteration = "max_iterations", 0
    while iteration < max_iterations:
        gradient = jacobian.T @ residuals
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
            model._assign(joint, theta + step)
            trial = model._forward_joint(joint, xs, vs) - ys
            trial_sse = float(trial @ trial)
            if trial_sse < sse:
                damping = max(damping * dec, 1e-20)
                accepted = True
                break
            damping *= inc
        if not accepted:
            model._assign(joint, theta)
            reason = "mu_max"
            break
        iteration += 1
        theta = model.parameters(joint)
        residuals, jacobian = model.residuals_and_jacobian(joint, xs, vs, ys)
        sse = float(residuals @ residuals)
        t_hist.append(sse / ys.size)
        v_hist.append(val_loss())
        bar.update(1)
        if use_val:
            if v_hist[-1] < best:
                best, best_theta, fails = v_hist[-1], theta.copy(), 0
            else:
                fails += 1
                if fails >= patience:
                    reason = "early_stopping"
                    break
    if use_val:
        model._assign(joint, best_theta)
    bar.update(max_iterations - iteration)
    return iteration, reason, t_hist, v_hist


# -- files ---------------------------------------------------------------------------------
def save_affine_model(
    model: AffineNeuralModel,
    path: str | os.PathLike[str],
    *,
    robot: str,
    role: str = "nfl",
) -> Path:
    """Write a trained :class:`AffineNeuralModel` to ``path`` (``.npz``) atomically.

    Raises
    ------
    InvalidArgument
        If the model is not fitted, ``robot`` is empty or the directory does not exist.
    """
    sx, sv, st = model._scalers()
    if not isinstance(robot, str) or not robot:
        raise InvalidArgument(f"robot must be a non-empty string; got {robot!r}")
    target = Path(path)
    if not target.parent.is_dir():
        raise InvalidArgument(f"cannot save the network: directory {target.parent} does not exist")
    document = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "robot": robot,
        "n_joints": model.n_joints,
        "role": role,
        "hidden": list(model.hidden),
        "beta_hidden": list(model.beta_hidden),
        "seed": model.seed,
        "training": model.training_info,
    }
    arrays: dict[str, NDArray[Any]] = {"metadata": np.array(json.dumps(document))}
    for name, scaler in (("state", sx), ("input", sv), ("output", st)):
        arrays[f"{name}_low"] = np.asarray(scaler.low)
        arrays[f"{name}_high"] = np.asarray(scaler.high)
    for i in range(model.n_joints):
        arrays[f"alpha{i}"] = model.alphas[i].parameters
        arrays[f"beta{i}"] = model.betas[i].parameters
    return atomic_savez(target, arrays)


def is_affine_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a readable file written by :func:`save_affine_model`."""
    try:
        with np.load(Path(path), allow_pickle=False) as archive:
            document = json.loads(str(archive["metadata"][()]))
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return False
    return isinstance(document, dict) and document.get("format") == FORMAT_NAME


def load_affine_model(
    path: str | os.PathLike[str],
    *,
    expected_robot: str | None = None,
    expected_joints: int | None = None,
    expected_role: str | None = "nfl",
) -> AffineNeuralModel:
    """Load a model written by :func:`save_affine_model` and check what it was made for.

    Raises
    ------
    NetworkNotFound
        If there is no file at ``path``.
    NetworkMismatch
        If the file holds another kind of network (e.g. an NCTC network), or the robot,
        joint count or role differs from the expected one.
    InvalidArgument
        If the file is unreadable or corrupted.
    """
    source = Path(path)
    if not source.is_file():
        raise NetworkNotFound(
            f"no network file at {source}; train one with `fbl-pin train --role nfl --out {source}`"
        )
    try:
        with np.load(source, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
        document = json.loads(str(arrays["metadata"][()]))
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as error:
        raise InvalidArgument(
            f"{source} is not a readable fbl_pin network file ({error})"
        ) from error
    if not isinstance(document, dict):
        raise InvalidArgument(f"{source} has corrupted metadata")
    if document.get("format") != FORMAT_NAME:
        raise NetworkMismatch(
            f"{source} holds a {document.get('format')!r} network, not the control-affine NFL "
            "network (α(x) + β(x) v) this controller needs; train one with "
            "`fbl-pin train --role nfl`"
        )
    if int(document.get("format_version", 0)) > FORMAT_VERSION:
        raise NetworkMismatch(f"{source} uses a newer format; upgrade fbl_pin or retrain")
    for label, expected, found in (
        ("robot", expected_robot, document.get("robot")),
        ("joint count", expected_joints, document.get("n_joints")),
        ("role", expected_role, document.get("role")),
    ):
        if expected is not None and expected != found:
            raise NetworkMismatch(
                f"network {source} was trained for {label} {found!r}, expected {expected!r}; "
                f"load the network trained for {expected!r} or train and save a new one"
            )
    try:
        model = AffineNeuralModel(
            int(document["n_joints"]),
            hidden=tuple(document["hidden"]),
            beta_hidden=tuple(document["beta_hidden"]),
            seed=int(document["seed"]),
        )
        for i in range(model.n_joints):
            model.alphas[i].set_parameters(arrays[f"alpha{i}"])
            model.betas[i].set_parameters(arrays[f"beta{i}"])
        model.state_scaler = MinMaxScaler(arrays["state_low"], arrays["state_high"])
        model.input_scaler = MinMaxScaler(arrays["input_low"], arrays["input_high"])
        model.output_scaler = MinMaxScaler(arrays["output_low"], arrays["output_high"])
    except (KeyError, TypeError, ValueError) as error:
        raise InvalidArgument(f"{source} is corrupted: {error}; train and save it again") from error
    model.training_info = dict(document.get("training", {}))
    model.metadata = {key: document[key] for key in ("robot", "n_joints", "role")}
    return model
