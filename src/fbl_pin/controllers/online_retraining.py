"""NCTC that keeps learning while it runs: a residual correction fitted on measured samples."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import check_positive
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural.model import NeuralModel
from .neural_computed_torque import NeuralComputedTorque


class _FrozenFeatures:
    """The offline network, frozen, evaluated together with its hidden-layer activations.

    ``evaluate(x, phi)`` returns the network's scaled outputs for the physical features
    ``x`` and writes ``φ = [1, x_s, hidden activations of every sub-network]`` into
    ``phi`` (``x_s`` the scaled features). Sub-networks of equal depth are stacked
    block-diagonally, so one call is a few numpy operations whatever the joint count.
    """

    def __init__(self, model: NeuralModel, which: str = "all") -> None:
        input_scaler, output_scaler = model._scalers()
        self.input_offset, self.input_gain = input_scaler.offset, input_scaler.gain
        self.output_offset, self.output_gain = output_scaler.offset, output_scaler.gain
        n_features = model.n_features
        by_depth: dict[int, list[int]] = {}
        for k, net in enumerate(model.subnetworks):
            by_depth.setdefault(net.n_layers, []).append(k)
        start = 1 + n_features
        self.groups: list[tuple[NDArray[np.intp], list[tuple[Any, ...]]]] = []
        for ks in by_depth.values():
            nets = [model.subnetworks[k] for k in ks]
            layers: list[tuple[Any, ...]] = []
            for layer in range(nets[0].n_layers):
                blocks = []
                for k, net in zip(ks, nets, strict=True):
                    weights = np.array(net.weights(layer))
                    if layer == 0:
                        full = np.zeros((weights.shape[0], n_features))
                        full[:, list(model.input_indices[k])] = weights
                        weights = full
                    blocks.append(weights)
                w = np.vstack(blocks) if layer == 0 else scipy.linalg.block_diag(*blocks)
                b = np.concatenate([np.array(net.biases(layer)) for net in nets])
                hidden = layer < nets[0].n_layers - 1
                if which == "linear" or (which == "last" and layer < nets[0].n_layers - 2):
                    hidden = False
                target = slice(start, start + b.size) if hidden else None
                if hidden:
                    start += b.size
                layers.append((np.ascontiguousarray(w), b, nets[0].layer_is_bipolar(layer), target))
            self.groups.append((np.array(ks, dtype=np.intp), layers))
        self.n_phi = start
        self.n_outputs = model.n_outputs

    def evaluate(self, x: NDArray[np.float64], phi: NDArray[np.float64]) -> NDArray[np.float64]:
        n_features = self.input_gain.size
        phi[0] = 1.0
        xs = phi[1 : 1 + n_features]
        np.subtract(x, self.input_offset, out=xs)
        xs *= self.input_gain
        out = np.empty(self.n_outputs)
        for outputs, layers in self.groups:
            a = xs
            for weights, bias, bipolar, target in layers:
                s = weights @ a
                s += bias
                if bipolar:
                    s *= 0.5
                    np.tanh(s, out=s)
                if target is not None:
                    phi[target] = s
                a = s
            out[outputs] = a
        return out


from typing import Any  # noqa: E402


class OnlineNeuralComputedTorque(NeuralComputedTorque):
    """NCTC with an online residual correction (prototype)."""

    name = "nctc-online"

    def __init__(
        self,
        model: NeuralModel,
        gains: Gains | None = None,
        *,
        dt: float = 1e-3,
        buffer_size: int = 500,
        update_every: int = 50,
        min_samples: int = 50,
        spacing: float = 0.01,
        memory: float = 150.0,
        regularization: float = 1e-3,
        max_change: float = 0.05,
        correction_limit: float = 1.0,
        which: str = "all",
        gate: str = "all",
        clip: float = 1e9,
        holdout: bool = True,
    ):
        self.holdout = holdout
        self.which, self.gate, self.clip = which, gate, clip
        super().__init__(model, gains)
        for label, value in (
            ("buffer_size", buffer_size),
            ("update_every", update_every),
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
        self.min_samples = min_samples
        self.spacing = check_positive("spacing", spacing, allow_zero=True)
        self.memory = check_positive("memory", memory)
        self.regularization = check_positive("regularization", regularization)
        self.max_change = check_positive("max_change", max_change)
        self.correction_limit = check_positive("correction_limit", correction_limit)
        self._frozen = _FrozenFeatures(model, which)
        n, p = self.nq, self._frozen.n_phi
        self._phi_buffer = np.empty((buffer_size, p))
        self._residual_buffer = np.empty((buffer_size, n))
        self._phi = np.empty(p)
        self._record_phi = np.empty(p)
        self._last_admitted = np.empty(3 * n)
        self._record_x = np.empty(3 * n)
        self._positions = np.empty((4, n))
        self._torques = np.empty((3, n))
        self.updates = 0
        self.reset()

    def reset(self) -> None:
        """Forget the correction and empty the buffer."""
        self._correction = np.zeros((self._frozen.n_phi, self.nq))
        self._count = 0
        self._stored = 0
        self._has_admitted = False
        self._last_update_stored = 0
        self.rejected = 0
        self.updates = 0

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Network torque plus the learned correction [N m]."""
        positions = self._positions
        positions[:-1] = positions[1:]
        positions[-1] = q
        self._count += 1
        if self._count >= 4:
            self._record()
        if self._stored >= self.min_samples and self._count % self.update_every == 0:
            self._update()
        n = self.nq
        x = self._features
        x[:n] = q
        x[n : 2 * n] = v
        x[2 * n :] = ddy_desired + self._kv * (dy_desired - v) + self._kp * (y_desired - q)
        frozen = self._frozen
        scaled = frozen.evaluate(x, self._phi)
        np.clip(self._phi[1 : 1 + 3 * n], -self.clip, self.clip, out=self._phi[1 : 1 + 3 * n])
        correction = self._phi @ self._correction
        np.clip(correction, -self.correction_limit, self.correction_limit, out=correction)
        scaled += correction
        tau = scaled / frozen.output_gain + frozen.output_offset
        torques = self._torques
        torques[:-1] = torques[1:]
        torques[-1] = tau
        return tau

    def _record(self) -> None:
        p, dt, n = self._positions, self.dt, self.nq
        x = self._record_x
        x[:n] = 0.5 * (p[1] + p[2])
        x[n : 2 * n] = (p[2] - p[1]) / dt
        x[2 * n :] = (p[3] - p[2] - p[1] + p[0]) / (2.0 * dt * dt)
        frozen = self._frozen
        xs = (x - frozen.input_offset) * frozen.input_gain
        m = 2 * n if self.gate == "state" else 3 * n
        if self._has_admitted and np.max(np.abs(xs - self._last_admitted)[:m]) < self.spacing:
            return
        self._last_admitted[:] = xs
        self._has_admitted = True
        row = self._stored % self.buffer_size
        phi = self._phi_buffer[row]
        scaled = frozen.evaluate(x, phi)
        target = (self._torques[1] - frozen.output_offset) * frozen.output_gain
        self._residual_buffer[row] = target - scaled
        self._stored += 1

    def _update(self) -> None:
        rows = min(self._stored, self.buffer_size)
        index = np.arange(rows)
        age = (self._stored - 1 - index) % self.buffer_size if self._stored > rows else rows - 1 - index
        fresh = self._stored - self._last_update_stored
        self._last_update_stored = self._stored
        holdout = age < min(fresh, rows // 2) if self.holdout else np.zeros(rows, dtype=bool)
        weight = np.exp(-age / self.memory)
        weight[holdout] = 0.0
        phi = self._phi_buffer[:rows]
        weighted = phi * weight[:, None]
        system = weighted.T @ phi
        system[np.diag_indices_from(system)] += self.regularization * float(weight.sum())
        rhs = weighted.T @ self._residual_buffer[:rows]
        try:
            target = scipy.linalg.cho_solve(scipy.linalg.cho_factor(system), rhs)
        except np.linalg.LinAlgError:
            return
        step = target - self._correction
        change = phi @ step
        rms = np.sqrt((weight @ (change * change)) / float(weight.sum()))
        scale = np.minimum(1.0, self.max_change / np.maximum(rms, 1e-300))
        step *= scale
        if np.any(holdout):
            test_phi = phi[holdout]
            test_r = self._residual_buffer[:rows][holdout]
            before = test_r - test_phi @ self._correction
            after = before - test_phi @ step
            better = np.sum(after * after, axis=0) < np.sum(before * before, axis=0)
            step *= better
            self.rejected += int(np.sum(~better))
        self._correction += step
        self.updates += 1
