"""Fully connected multilayer perceptron with bipolar-sigmoid hidden layers (thesis §3.3)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import casadi
import numpy as np
from numpy.typing import NDArray

from .._validation import check_vector
from ..exceptions import InvalidArgument

OutputActivation = Literal["linear", "bipolar"]
_OUTPUT_ACTIVATIONS: tuple[str, ...] = ("linear", "bipolar")


def bipolar_sigmoid(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bipolar sigmoid Γ(s) = 2 / (1 + e^(-s)) - 1 = tanh(s / 2) of the thesis (§3.3).

    Its derivative is Γ'(s) = (1 - Γ(s)²) / 2, the factor of eq. 3.9.
    """
    return np.tanh(0.5 * s)


class MLP:
    """Multilayer perceptron ``x -> z`` with bipolar-sigmoid hidden layers and biases.

    Layer ``l`` computes ``a_l = act_l(W_l a_(l-1) + b_l)``; hidden layers use the bipolar
    sigmoid Γ of eq. 3.6, the output layer is linear or Γ (eq. 3.7). Inputs and outputs are
    in scaled units (about ±1, see :class:`~fbl_pin.neural.MinMaxScaler`).

    All weights live in one flat parameter vector (per layer: ``W_l`` row-major, then
    ``b_l``), which is what the trainers optimise.

    Parameters
    ----------
    n_inputs : int
        Number of inputs ``I``.
    n_outputs : int, optional
        Number of outputs ``K``.
    hidden : sequence of int, optional
        Neurons per hidden layer; the thesis uses (10, 5).
    output_activation : {"linear", "bipolar"}, optional
        Activation of the output layer. "linear" is the default: with targets scaled to
        ±1 the extreme targets sit exactly where Γ saturates (Γ = ±1 only as s -> ±∞), so a
        Γ output needs growing weights and a vanishing gradient (1 - z²) to reach them; a
        linear output fits the torque maps of the tests 2-10x more accurately for the same
        budget (see ``benchmarks/bench_training.py``). "bipolar" is the thesis's eq. 3.7.
    rng : numpy.random.Generator or int, optional
        Generator (or seed) for the initial weights: uniform in ±√(6 / (fan_in + fan_out))
        (Glorot), doubled for Γ layers whose slope at 0 is 1/2; hidden biases uniform in ±1
        (scaled like the weights) to spread the neurons' centres over the input range;
        output bias 0.

    Raises
    ------
    InvalidArgument
        If a size is not a positive integer or the activation is unknown.
    """

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int = 1,
        hidden: Sequence[int] = (10, 5),
        output_activation: OutputActivation = "linear",
        rng: np.random.Generator | int | None = 0,
    ) -> None:
        sizes = [n_inputs, *hidden, n_outputs]
        for label, size in (("n_inputs", n_inputs), ("n_outputs", n_outputs)):
            if not isinstance(size, int | np.integer) or size < 1:
                raise InvalidArgument(f"{label} must be a positive integer; got {size!r}")
        if any(not isinstance(h, int | np.integer) or h < 1 for h in hidden):
            raise InvalidArgument(f"hidden sizes must be positive integers; got {tuple(hidden)}")
        if output_activation not in _OUTPUT_ACTIVATIONS:
            raise InvalidArgument(
                f"output_activation must be one of {_OUTPUT_ACTIVATIONS}; got {output_activation!r}"
            )
        self.layer_sizes: tuple[int, ...] = tuple(int(s) for s in sizes)
        self.output_activation: OutputActivation = output_activation
        self._slices: list[tuple[slice, slice]] = []
        start = 0
        for fan_in, fan_out in zip(self.layer_sizes[:-1], self.layer_sizes[1:], strict=True):
            w = slice(start, start + fan_in * fan_out)
            b = slice(w.stop, w.stop + fan_out)
            self._slices.append((w, b))
            start = b.stop
        self.n_parameters: int = start
        self._theta = np.zeros(self.n_parameters)
        self._weights: list[NDArray[np.float64]] = []
        self._biases: list[NDArray[np.float64]] = []
        for (w, b), fan_in, fan_out in zip(
            self._slices, self.layer_sizes[:-1], self.layer_sizes[1:], strict=True
        ):
            self._weights.append(self._theta[w].reshape(fan_out, fan_in))
            self._biases.append(self._theta[b])
        self.revision = 0
        self._fast: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]
        self._fast_revision = -1
        generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.set_parameters(self._initial_parameters(generator))

    def __setstate__(self, state: dict[str, object]) -> None:
        """Restore from pickle / ``copy.deepcopy`` with the weight views re-bound.

        ``_weights`` and ``_biases`` are views into ``_theta``; a deep copy would otherwise
        turn them into independent arrays, so that training the copy (which writes
        ``_theta``) silently stopped changing its outputs.
        """
        self.__dict__.update(state)
        self._weights, self._biases = [], []
        for (w, b), fan_in, fan_out in zip(
            self._slices, self.layer_sizes[:-1], self.layer_sizes[1:], strict=True
        ):
            self._weights.append(self._theta[w].reshape(fan_out, fan_in))
            self._biases.append(self._theta[b])
        self._fast = []
        self._fast_revision = -1

    # -- parameters ------------------------------------------------------------------------
    @property
    def n_layers(self) -> int:
        """Number of weight layers (hidden layers + 1)."""
        return len(self._slices)

    def layer_is_bipolar(self, layer: int) -> bool:
        """Whether weight layer ``layer`` (0-based) applies Γ; hidden layers always do."""
        return layer < self.n_layers - 1 or self.output_activation == "bipolar"

    def _initial_parameters(self, rng: np.random.Generator) -> NDArray[np.float64]:
        theta = np.empty(self.n_parameters)
        for layer, ((w, b), fan_in, fan_out) in enumerate(
            zip(self._slices, self.layer_sizes[:-1], self.layer_sizes[1:], strict=True)
        ):
            bound = np.sqrt(6.0 / (fan_in + fan_out))
            if self.layer_is_bipolar(layer):
                bound *= 2.0
            theta[w] = rng.uniform(-bound, bound, w.stop - w.start)
            if layer < self.n_layers - 1:
                theta[b] = rng.uniform(-bound, bound, fan_out)
            else:
                theta[b] = 0.0
        return theta

    def _assign(self, theta: NDArray[np.float64]) -> None:
        """Overwrite the parameters without validation (trainers' inner loop)."""
        self._theta[:] = theta
        self.revision += 1

    def _step(self, delta: NDArray[np.float64]) -> None:
        """Add ``delta`` to the parameters without validation (trainers' inner loop)."""
        self._theta += delta
        self.revision += 1

    @property
    def parameters(self) -> NDArray[np.float64]:
        """Copy of the flat parameter vector, shape (n_parameters,)."""
        return self._theta.copy()

    def set_parameters(self, theta: NDArray[np.float64]) -> None:
        """Overwrite all weights and biases from a flat vector of length ``n_parameters``.

        Raises
        ------
        InvalidArgument
            If ``theta`` has the wrong size or is not finite.
        """
        self._theta[:] = check_vector("theta", theta, self.n_parameters)
        self.revision += 1

    def weights(self, layer: int) -> NDArray[np.float64]:
        """Read-only weight matrix ``W_l``, shape (fan_out, fan_in)."""
        view = self._weights[layer].view()
        view.setflags(write=False)
        return view

    def biases(self, layer: int) -> NDArray[np.float64]:
        """Read-only bias vector ``b_l``, shape (fan_out,)."""
        view = self._biases[layer].view()
        view.setflags(write=False)
        return view

    # -- forward -----------------------------------------------------------------------------
    def _forward_all(self, x: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Activations ``[a_0 = x, a_1, ..., a_L]`` of a batch ``x`` (N, I)."""
        activations = [x]
        for layer, (weights, bias) in enumerate(zip(self._weights, self._biases, strict=True)):
            s = activations[-1] @ weights.T + bias
            activations.append(bipolar_sigmoid(s) if self.layer_is_bipolar(layer) else s)
        return activations

    def forward(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Outputs of a batch of scaled inputs.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_inputs)
            Scaled inputs (not validated: this is the inner loop of training).

        Returns
        -------
        numpy.ndarray, shape (N, n_outputs)
            Scaled outputs.
        """
        return self._forward_all(x)[-1]

    def forward_symbolic(self, x: casadi.SX) -> casadi.SX:
        """The same map on CasADi symbols: ``x`` (n_inputs,) scaled input -> (n_outputs,).

        The weights enter as constants, so the expression can be code-generated to C.
        """
        a = x
        for layer in range(self.n_layers):
            s = casadi.mtimes(casadi.DM(self.weights(layer)), a) + casadi.DM(self.biases(layer))
            a = casadi.tanh(0.5 * s) if self.layer_is_bipolar(layer) else s
        return a

    def forward_one(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Output of one scaled input vector ``x`` (n_inputs,), as a new (n_outputs,) array.

        Uses weights pre-multiplied by the 1/2 of Γ(s) = tanh(s/2) and preallocated
        buffers, so one call costs a few numpy calls per layer; not validated.
        """
        if self._fast_revision != self.revision:
            self._fast = []
            for layer, (weights, bias) in enumerate(zip(self._weights, self._biases, strict=True)):
                factor = 0.5 if self.layer_is_bipolar(layer) else 1.0
                self._fast.append((factor * weights, factor * bias, np.empty(bias.size)))
            self._fast_revision = self.revision
        a = x
        last = len(self._fast) - 1
        for layer, (weights, bias, buffer) in enumerate(self._fast):
            np.dot(weights, a, out=buffer)
            buffer += bias
            if layer < last or self.output_activation == "bipolar":
                np.tanh(buffer, out=buffer)
            a = buffer
        return a.copy()

    # -- derivatives ---------------------------------------------------------------------------
    def _derivative_factors(
        self, activations: list[NDArray[np.float64]]
    ) -> list[NDArray[np.float64] | None]:
        """``act_l'(s_l)`` per layer as arrays (N, fan_out), or None for a linear layer."""
        return [
            0.5 * (1.0 - a * a) if self.layer_is_bipolar(layer) else None
            for layer, a in enumerate(activations[1:])
        ]

    def loss_and_gradient(
        self, x: NDArray[np.float64], target: NDArray[np.float64]
    ) -> tuple[float, NDArray[np.float64]]:
        """Loss ``E = (1/2N) Σ_n Σ_k (d_nk - z_nk)²`` and its gradient ∂E/∂θ.

        This is eq. 3.8-3.12 of the thesis in batch form: the output error signal
        ``δ_z = ½ (d - z)(1 - z²)`` (eq. 3.9, or ``d - z`` for a linear output) propagated back
        through ``W`` (eq. 3.10, here with the exact Γ' = ½ (1 - y²); the thesis omits the ½ in
        the hidden layer, which only rescales its learning rate), and ``-∂E/∂W = δ yᵀ / N``
        (eq. 3.11-3.12). ``-η ∂E/∂θ`` is therefore the thesis's weight increment averaged
        over the batch.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_inputs)
            Scaled inputs.
        target : numpy.ndarray, shape (N, n_outputs)
            Scaled desired outputs ``d``.

        Returns
        -------
        loss : float
            ``E``; the mean squared error is ``2 E / n_outputs``.
        gradient : numpy.ndarray, shape (n_parameters,)
        """
        activations = self._forward_all(x)
        factors = self._derivative_factors(activations)
        n = x.shape[0]
        error = activations[-1] - target
        loss = 0.5 * float(np.einsum("ij,ij->", error, error)) / n
        gradient = np.empty(self.n_parameters)
        upstream = error / n
        for layer in range(self.n_layers - 1, -1, -1):
            factor = factors[layer]
            delta = upstream if factor is None else upstream * factor
            w, b = self._slices[layer]
            gradient[w] = (delta.T @ activations[layer]).ravel()
            gradient[b] = delta.sum(axis=0)
            if layer > 0:
                upstream = delta @ self._weights[layer]
        return loss, gradient

    def residuals_and_jacobian(
        self, x: NDArray[np.float64], target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Residuals ``r = vec(z - d)`` and their Jacobian ∂r/∂θ, for Levenberg–Marquardt.

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_inputs)
            Scaled inputs.
        target : numpy.ndarray, shape (N, n_outputs)
            Scaled desired outputs.

        Returns
        -------
        residuals : numpy.ndarray, shape (N * n_outputs,)
            Row-major ``z - d`` (sample-major, output-minor).
        jacobian : numpy.ndarray, shape (N * n_outputs, n_parameters)
        """
        activations = self._forward_all(x)
        factors = self._derivative_factors(activations)
        n, k = target.shape
        residuals = (activations[-1] - target).ravel()
        jacobian = np.empty((n * k, self.n_parameters))
        # sensitivity[n, k, i] = ∂z_nk / ∂s_l,ni for the current layer l
        sensitivity = np.broadcast_to(np.eye(k), (n, k, k))
        for layer in range(self.n_layers - 1, -1, -1):
            factor = factors[layer]
            if factor is not None:
                sensitivity = sensitivity * factor[:, None, :]
            w, b = self._slices[layer]
            fan_in = self.layer_sizes[layer]
            fan_out = self.layer_sizes[layer + 1]
            # the products straight into the Jacobian's columns (a view, no temporary)
            block = jacobian[:, w].reshape(n, k, fan_out, fan_in)
            if block.base is not jacobian:  # a copy would silently drop the products
                raise RuntimeError("the Jacobian's weight columns are not a view; report a bug")
            np.multiply(sensitivity[:, :, :, None], activations[layer][:, None, None, :], out=block)
            jacobian[:, b] = sensitivity.reshape(n * k, fan_out)
            if layer > 0:
                sensitivity = sensitivity @ self._weights[layer]
        return residuals, jacobian
