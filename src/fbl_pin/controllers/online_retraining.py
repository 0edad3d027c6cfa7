"""NCTC that keeps learning while it runs: ring buffer of measured samples + periodic LM."""

from __future__ import annotations

import copy

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from .._validation import check_positive
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural.model import NeuralModel
from ..neural.network import MLP
from .neural_computed_torque import NeuralComputedTorque


class OnlineNeuralComputedTorque(NeuralComputedTorque):
    """NCTC whose network is fine-tuned on the most recent measured samples during operation.

    At every sample the controller stores the measured position and the torque it applied.
    Once the positions ``q_{j−1} .. q_{j+2}`` around a held torque ``τ_j`` are known (two
    samples later), the record ``([q̄_j, q̇_j, q̈_j], τ_j)`` built with the same backward
    differences as the offline data (:mod:`fbl_pin.neural.data`) enters a ring buffer of the
    last ``buffer_size`` records. Every ``update_every`` samples (once the buffer holds at
    least ``min_samples``) each sub-network takes ``iterations`` Levenberg–Marquardt steps on
    the buffer, with the scalers of the offline training kept fixed and a damping μ that
    persists between updates. After a change of the plant (mass change at t_c) the buffer
    fills with the new plant's behaviour within ``buffer_size`` samples and the network
    follows, without stopping the arm. Everything is deterministic (no randomness at all).

    The controller assumes the sampled (zero-order hold) loop of
    :func:`~fbl_pin.simulate` — one :meth:`compute` call per sample, at spacing ``dt`` —
    and that the torque it returns is the torque applied (no saturation).
    :meth:`reset` (called by the simulator at the start of each run) restores the offline
    network, so repeated runs give identical results.

    Parameters
    ----------
    model : NeuralModel
        Offline-trained NCTC network; copied, the original is not modified.
    gains : Gains, optional
        Outer-loop gains (K_p = 100, K_v = 20 by default).
    dt : float
        Sampling period [s] of the loop.
    buffer_size : int
        Records kept (the last ``buffer_size · dt`` seconds).
    update_every : int
        Samples between two fine-tuning updates.
    iterations : int
        LM steps per sub-network and update.
    min_samples : int
        Records needed before the first update.
    mu : float
        Initial LM damping (scaled units: the buffer's sum of squared scaled errors).
    min_mu : float
        Floor of the damping. The buffer covers only the recent stretch of trajectory, so
        undamped Gauss-Newton steps fit it at the expense of everything else and can
        destabilise the loop; the floor keeps every update a small trust-region step.
    """

    name = "nctc-online"

    def __init__(
        self,
        model: NeuralModel,
        gains: Gains | None = None,
        *,
        dt: float = 1e-3,
        buffer_size: int = 500,
        update_every: int = 50,
        iterations: int = 1,
        min_samples: int = 300,
        mu: float = 30.0,
        min_mu: float = 30.0,
    ):
        super().__init__(copy.deepcopy(model), gains)
        for label, value in (
            ("buffer_size", buffer_size),
            ("update_every", update_every),
            ("iterations", iterations),
            ("min_samples", min_samples),
        ):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InvalidArgument(f"{label} must be a positive integer; got {value!r}")
        if min_samples > buffer_size:
            raise InvalidArgument(
                f"min_samples ({min_samples}) must not exceed buffer_size ({buffer_size})"
            )
        self.dt = check_positive("dt", dt)
        self.buffer_size = buffer_size
        self.update_every = update_every
        self.iterations = iterations
        self.min_samples = min_samples
        self.mu0 = check_positive("mu", mu)
        self.min_mu = check_positive("min_mu", min_mu)
        self._initial = [net.parameters for net in self.model.subnetworks]
        n = self.nq
        self._features_buffer = np.empty((buffer_size, 3 * n))
        self._targets_buffer = np.empty((buffer_size, n))
        self._positions = np.empty((4, n))  # q_{k-3} .. q_k
        self._torques = np.empty((3, n))  # τ_{k-3} .. τ_{k-1} when sample k arrives
        #: Number of fine-tuning updates done in the current run.
        self.updates = 0
        self.reset()

    def reset(self) -> None:
        """Restore the offline network and empty the buffer."""
        for net, theta in zip(self.model.subnetworks, self._initial, strict=True):
            net.set_parameters(theta)
        self._count = 0  # samples seen
        self._stored = 0  # records written (ring index = stored % size)
        self._mu = [self.mu0] * self.nq
        self.updates = 0

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Network torque [N m], after recording the sample and maybe fine-tuning."""
        positions = self._positions
        positions[:-1] = positions[1:]
        positions[-1] = q
        self._count += 1
        if self._count >= 4:
            self._record()
        if self._stored >= self.min_samples and self._count % self.update_every == 0:
            self._update()
        tau = super().compute(q, v, y_desired, dy_desired, ddy_desired)
        torques = self._torques
        torques[:-1] = torques[1:]
        torques[-1] = tau
        return tau

    def _record(self) -> None:
        """Store the record of τ_{k−2}, whose interval is now bracketed by q_{k−3} .. q_k.

        When sample k arrives ``_positions`` holds q_{k−3} .. q_k and ``_torques`` holds
        τ_{k−3} .. τ_{k−1}, so τ_{k−2} is ``_torques[1]``.
        """
        p, dt, n = self._positions, self.dt, self.nq
        row = self._stored % self.buffer_size
        x = self._features_buffer[row]
        x[:n] = 0.5 * (p[1] + p[2])
        x[n : 2 * n] = (p[2] - p[1]) / dt
        x[2 * n :] = (p[3] - p[2] - p[1] + p[0]) / (2.0 * dt * dt)
        self._targets_buffer[row] = self._torques[1]
        self._stored += 1

    def _update(self) -> None:
        model = self.model
        input_scaler, output_scaler = model._scalers()
        rows = min(self._stored, self.buffer_size)
        xs = input_scaler.transform(self._features_buffer[:rows])
        ys = output_scaler.transform(self._targets_buffer[:rows])
        with threadpool_limits(1):
            for k, (net, idx) in enumerate(
                zip(model.subnetworks, model.input_indices, strict=True)
            ):
                x = np.ascontiguousarray(xs[:, list(idx)])
                self._mu[k] = _lm_steps(
                    net, x, ys[:, [k]], self._mu[k], self.iterations, self.min_mu
                )
        self.updates += 1


def _lm_steps(
    net: MLP,
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    mu: float,
    iterations: int,
    min_mu: float,
) -> float:
    """``iterations`` Levenberg–Marquardt steps of ``net`` on (x, y); returns the new μ."""
    theta = net.parameters
    for _ in range(iterations):
        residuals, jacobian = net.residuals_and_jacobian(x, y)
        sse = float(residuals @ residuals)
        gradient = jacobian.T @ residuals
        hessian = jacobian.T @ jacobian
        diagonal = np.diag_indices(theta.size)
        while mu <= 1e10:
            system = hessian.copy()
            system[diagonal] += mu
            try:
                step = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(system), gradient)
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            net._assign(theta + step)
            trial = (net.forward(x) - y).ravel()
            if float(trial @ trial) < sse:
                mu = max(mu * 0.1, min_mu)
                theta = net.parameters
                break
            mu *= 10.0
        else:  # no step lowered the error: keep the weights, retry next update
            net._assign(theta)
            return 1e3
    return mu
