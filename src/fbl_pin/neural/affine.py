"""Control-affine neural model τ = α(x) + β(x) v of neuro-feedback linearization (thesis §4.5).

Feedback linearization of the arm with output ``y = q`` is ``u = α(x) + β(x) v`` with
``α = h(q, q̇)`` and ``β = M(q)`` (§4.1: ``(z, v) ↦ (x, α + β v)``). NFL replaces the
Lie-derivative law by networks trained on measured data. Instead of one black box of
``(q, q̇, v)`` this model keeps the structure: per joint ``i``

    τ_i = α_i(q, q̇) + Σ_j β_ij(q) v_j,

with ``α_i`` a small MLP of the state and the row ``β_i`` a small MLP of the positions (the
decoupling matrix of a rigid arm depends on ``q`` only). Both are trained jointly, by
Levenberg–Marquardt on the composed residual Jacobian ``[∂α/∂θ_α, Σ_j v_j ∂β_j/∂θ_β]``
(:mod:`fbl_pin.neural.affine_training`); files are written and read by
:mod:`fbl_pin.neural.serialization`.
The structure makes the map affine in ``v`` by construction (the closed loop is linear in
the new input whatever the training error), and gives β as an estimate of ``M(q)`` that
can be checked against the physics.

Scaling: the state, ``v`` and ``τ`` are min-max scaled to ±1; in scaled units the model is
``τ_s = a(x_s) + b(q_s) v_s``, which is affine in ``v`` exactly when the physical map is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi
import numpy as np
from numpy.typing import NDArray

from .._validation import check_matrix
from ..exceptions import InvalidArgument
from .envelope import ENVELOPE_MARGIN, EnvelopeMonitor
from .inputs import joint_feature_names
from .network import MLP
from .scaling import MinMaxScaler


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
        Robot, joint count and role read from file by
        ``load_affine_model``.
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

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs ``[q, q̇, v]``: ``q1 .. qn dq1 .. dqn v1 .. vn``."""
        return joint_feature_names(self.n_joints, ("q", "dq", "v"))

    @property
    def training_envelope(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-input (low, high) of the training data ``[q, q̇, v]`` (:attr:`input_names`).

        The ranges the state and ``v`` scalers were fitted on, physical units (copies).

        Raises
        ------
        InvalidArgument
            If the model is not fitted.
        """
        state_scaler, input_scaler, _ = self._scalers()
        return (
            np.concatenate([state_scaler.low, input_scaler.low]),
            np.concatenate([state_scaler.high, input_scaler.high]),
        )

    def envelope_monitor(self, margin: float = ENVELOPE_MARGIN) -> EnvelopeMonitor:
        """A fresh ``EnvelopeMonitor`` of :attr:`training_envelope`.

        Parameters
        ----------
        margin : float, optional
            Tolerance beyond each input's training range, as a fraction of it.
        """
        low, high = self.training_envelope
        return EnvelopeMonitor(low, high, self.input_names, margin)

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
