"""Multi-output neural model: one scaled sub-network per output (thesis §3.5)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import check_matrix, check_vector
from ..exceptions import InvalidArgument
from .envelope import ENVELOPE_MARGIN, EnvelopeMonitor
from .metadata import ModelMetadata
from .network import MLP, OutputActivation
from .scaling import MinMaxScaler

#: Output half-range used with a bipolar output layer, which reaches ±1 only asymptotically.
BIPOLAR_OUTPUT_LIMIT = 0.9

_Layer = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]


class _FoldedGroup:
    """Sub-networks of equal depth stacked into one network on the raw feature vector.

    Input scaling and index selection fold into the first layer (zero columns for unused
    features), the ½ of Γ into every Γ layer, and the output scaling into a linear last
    layer; layers after the first are block-diagonal.
    """

    def __init__(
        self,
        nets: Sequence[MLP],
        indices: Sequence[tuple[int, ...]],
        outputs: list[int],
        input_scaler: MinMaxScaler,
        output_scaler: MinMaxScaler,
    ) -> None:
        self.outputs = np.array(outputs, dtype=np.intp)
        self.contiguous = outputs == list(range(len(outputs)))
        n_features = input_scaler.n_features
        layers: list[_Layer] = []
        for layer in range(nets[0].n_layers):
            blocks_w, blocks_b = [], []
            for net, idx in zip(nets, indices, strict=True):
                weights = np.array(net.weights(layer))
                bias = np.array(net.biases(layer))
                if layer == 0:
                    full = np.zeros((weights.shape[0], n_features))
                    full[:, list(idx)] = weights * input_scaler.gain[list(idx)]
                    bias = bias - full[:, list(idx)] @ input_scaler.offset[list(idx)]
                    weights = full
                blocks_w.append(weights)
                blocks_b.append(bias)
            bipolar = nets[0].layer_is_bipolar(layer)
            w = np.vstack(blocks_w) if layer == 0 else scipy.linalg.block_diag(*blocks_w)
            b = np.concatenate(blocks_b)
            if bipolar:
                w, b = 0.5 * w, 0.5 * b
            layers.append((np.ascontiguousarray(w), b, np.empty(b.size), bipolar))
        gain = output_scaler.gain[self.outputs]
        offset = output_scaler.offset[self.outputs]
        w, b, buffer, bipolar = layers[-1]
        self.post: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        if bipolar:
            self.post = (1.0 / gain, offset)
        else:
            layers[-1] = (w / gain[:, None], b / gain + offset, buffer, False)
        self.layers = layers

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        a = x
        for weights, bias, buffer, bipolar in self.layers:
            np.dot(weights, a, out=buffer)
            buffer += bias
            if bipolar:
                np.tanh(buffer, out=buffer)
            a = buffer
        if self.post is not None:
            a = a * self.post[0] + self.post[1]
        return a


class NeuralModel:
    """Map ``features (n_features,) -> outputs (n_outputs,)`` with one MLP per output.

    Sub-network ``k`` sees the scaled features ``input_indices[k]`` and predicts the
    scaled output ``k`` (thesis §3.5: one sub-network per joint torque, inputs and outputs
    scaled to about ±1). The scalers are fitted by the trainers on the training data
    (``fbl_pin.neural.model_training``) or set with :meth:`fit_scalers`.

    Parameters
    ----------
    n_features : int
        Length of the feature vector.
    input_indices : sequence of sequence of int
        Features of each sub-network; its length is the number of outputs. See
        ``nctc_input_indices``.
    hidden : sequence of int, optional
        Hidden-layer sizes of every sub-network; the thesis uses (10, 5).
    output_activation : {"linear", "bipolar"}, optional
        Output layer of every sub-network; see ``MLP`` for why linear is
        the default. With "bipolar" the outputs are scaled to ±0.9 instead of ±1.
    seed : int, optional
        Seed of ``numpy.random.default_rng`` for the initial weights.
    feature_names, output_names : sequence of str, optional
        Names stored with the model (e.g. ``q1 ... ddq2`` and ``tau1 tau2``); default
        ``x1 ...`` and ``y1 ...``.

    Raises
    ------
    InvalidArgument
        If an index is out of range or repeated, a sub-network has no input, or a size is
        invalid.
    """

    def __init__(
        self,
        n_features: int,
        input_indices: Sequence[Sequence[int]],
        hidden: Sequence[int] = (10, 5),
        output_activation: OutputActivation = "linear",
        seed: int = 0,
        feature_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(n_features, int) or isinstance(n_features, bool) or n_features < 1:
            raise InvalidArgument(f"n_features must be a positive integer; got {n_features!r}")
        if len(input_indices) < 1:
            raise InvalidArgument("input_indices must name the inputs of at least one output")
        indices: list[tuple[int, ...]] = []
        for k, idx in enumerate(input_indices):
            entries = tuple(int(i) for i in idx)
            if not entries or len(set(entries)) != len(entries):
                raise InvalidArgument(
                    f"input_indices[{k}] must be a non-empty list of distinct feature "
                    f"indices; got {tuple(idx)}"
                )
            if min(entries) < 0 or max(entries) >= n_features:
                raise InvalidArgument(
                    f"input_indices[{k}] must lie in [0, {n_features - 1}]; got {entries}"
                )
            indices.append(entries)
        self.n_features = n_features
        self.input_indices: tuple[tuple[int, ...], ...] = tuple(indices)
        self.feature_names = self._names("feature_names", feature_names, "x", n_features)
        self.output_names = self._names("output_names", output_names, "y", len(indices))
        self.seed = int(seed)
        self.hidden = tuple(int(h) for h in hidden)
        self.output_activation: OutputActivation = output_activation
        rng = np.random.default_rng(self.seed)
        self.subnetworks: tuple[MLP, ...] = tuple(
            MLP(len(idx), 1, self.hidden, output_activation, rng) for idx in indices
        )
        self.input_scaler: MinMaxScaler | None = None
        self.output_scaler: MinMaxScaler | None = None
        #: Description of the last training (method, seed, losses), set by the trainers.
        self.training_info: dict[str, Any] = {}
        #: Metadata read from file by ``load_model``, else None.
        self.metadata: ModelMetadata | None = None
        self._folded: list[_FoldedGroup] = []
        self._folded_key: tuple[Any, ...] | None = None
        self._output_buffer = np.empty(len(indices))

    @staticmethod
    def _names(label: str, names: Sequence[str] | None, prefix: str, size: int) -> tuple[str, ...]:
        if names is None:
            return tuple(f"{prefix}{i + 1}" for i in range(size))
        result = tuple(str(name) for name in names)
        if len(result) != size:
            raise InvalidArgument(
                f"{label} has the wrong length; expected {size} instead of {len(result)}"
            )
        return result

    @property
    def n_outputs(self) -> int:
        """Number of outputs (= number of sub-networks)."""
        return len(self.subnetworks)

    @property
    def is_fitted(self) -> bool:
        """Whether the input and output scalers are set."""
        return self.input_scaler is not None and self.output_scaler is not None

    @property
    def output_limit(self) -> float:
        """Half-range of the scaled outputs: 1.0 (linear output) or 0.9 (bipolar)."""
        return 1.0 if self.output_activation == "linear" else BIPOLAR_OUTPUT_LIMIT

    @property
    def training_envelope(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-feature (low, high) of the training data, physical units (copies).

        The range the input scaler was fitted on: ``feature_names`` order.

        Raises
        ------
        InvalidArgument
            If the model is not fitted.
        """
        input_scaler, _ = self._scalers()
        return input_scaler.low.copy(), input_scaler.high.copy()

    def envelope_monitor(self, margin: float = ENVELOPE_MARGIN) -> EnvelopeMonitor:
        """A fresh ``EnvelopeMonitor`` of this model's :attr:`training_envelope`.

        Parameters
        ----------
        margin : float, optional
            Tolerance beyond each feature's training range, as a fraction of it.
        """
        low, high = self.training_envelope
        return EnvelopeMonitor(low, high, self.feature_names, margin)

    def fit_scalers(self, features: Any, targets: Any) -> None:
        """Fit the input and output scalers on physical data.

        Parameters
        ----------
        features : array_like, shape (N, n_features)
        targets : array_like, shape (N, n_outputs)
            In physical units (e.g. [N m]).
        """
        x = check_matrix("features", features, self.n_features)
        y = check_matrix("targets", targets, self.n_outputs)
        self.input_scaler = MinMaxScaler.fit(x, name="features")
        self.output_scaler = MinMaxScaler.fit(y, limit=self.output_limit, name="targets")

    def _scalers(self) -> tuple[MinMaxScaler, MinMaxScaler]:
        if self.input_scaler is None or self.output_scaler is None:
            raise InvalidArgument(
                "the model's scalers are not fitted; train it first or call fit_scalers"
            )
        return self.input_scaler, self.output_scaler

    # -- evaluation ----------------------------------------------------------------------------
    def predict(self, features: Any) -> NDArray[np.float64]:
        """Outputs in physical units, for one feature vector or a batch.

        Parameters
        ----------
        features : array_like, shape (n_features,) or (N, n_features)
            Physical features.

        Returns
        -------
        numpy.ndarray, shape (n_outputs,) or (N, n_outputs)

        Raises
        ------
        InvalidArgument
            If the shape is wrong, a value is not finite or the model is not fitted.
        """
        single = np.ndim(features) == 1
        x = (
            check_vector("features", features, self.n_features)[None, :]
            if single
            else check_matrix("features", features, self.n_features)
        )
        input_scaler, output_scaler = self._scalers()
        scaled = input_scaler.transform(x)
        out = np.empty((x.shape[0], self.n_outputs))
        for k, (net, idx) in enumerate(zip(self.subnetworks, self.input_indices, strict=True)):
            out[:, k] = net.forward(scaled[:, list(idx)])[:, 0]
        physical = output_scaler.inverse_transform(out)
        return physical[0] if single else physical

    def predict_one(self, features: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fast path of :meth:`predict` for one float64 vector (n_features,), for control loops.

        All sub-networks of equal depth run as one stacked network whose weights absorb
        the scaling and input selection, so a call is about eight numpy calls whatever the
        number of joints. It does not validate ``features`` (a wrong length raises numpy's
        ``ValueError``; NaN propagates): validate the measured state upstream. Agrees with
        :meth:`predict` to rounding (~1e-15 relative). It reuses internal buffers, so do not
        call it on one model from several threads at once.

        Returns
        -------
        numpy.ndarray, shape (n_outputs,)
            A new array with the outputs in physical units.
        """
        key = (self.input_scaler, self.output_scaler, *(n.revision for n in self.subnetworks))
        if key != self._folded_key:
            self._fold()
            self._folded_key = key
        if len(self._folded) == 1 and self._folded[0].contiguous:
            return self._folded[0](features).copy()
        out = self._output_buffer
        for group in self._folded:
            out[group.outputs] = group(features)
        return out.copy()

    def _fold(self) -> None:
        input_scaler, output_scaler = self._scalers()
        by_depth: dict[int, list[int]] = {}
        for k, net in enumerate(self.subnetworks):
            by_depth.setdefault(net.n_layers, []).append(k)
        self._folded = [
            _FoldedGroup(
                [self.subnetworks[k] for k in ks],
                [self.input_indices[k] for k in ks],
                ks,
                input_scaler,
                output_scaler,
            )
            for ks in by_depth.values()
        ]

    def to_casadi(self, name: str = "neural_model") -> casadi.Function:
        """Export the model, scaling included, as an SX ``casadi.Function``.

        The function has one input ``"features"`` (n_features × 1) and one output
        ``"outputs"`` (n_outputs × 1) in physical units, and computes the same expression
        as :meth:`predict` (scale, select, Γ(s) = tanh(s/2) layers, unscale) with the
        weights as constants, so it can be code-generated to C.

        Raises
        ------
        InvalidArgument
            If the model is not fitted.
        """
        input_scaler, output_scaler = self._scalers()
        x = casadi.SX.sym("features", self.n_features)
        scaled = (x - casadi.DM(input_scaler.offset)) * casadi.DM(input_scaler.gain)
        outputs = []
        for net, idx in zip(self.subnetworks, self.input_indices, strict=True):
            outputs.append(net.forward_symbolic(casadi.vertcat(*[scaled[i] for i in idx])))
        z = casadi.vertcat(*outputs)
        y = z / casadi.DM(output_scaler.gain) + casadi.DM(output_scaler.offset)
        return casadi.Function(name, [x], [y], ["features"], ["outputs"])
