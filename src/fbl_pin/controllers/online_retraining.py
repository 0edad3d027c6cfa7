"""NCTC that keeps learning while it runs: a residual correction fitted on measured samples."""

from __future__ import annotations

import copy

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import check_positive
from ..differences import interval_motion
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import ENVELOPE_MARGIN, NeuralModel
from .neural_computed_torque import NeuralComputedTorque
from .symbolic_law import SymbolicLaw

#: The correction's scaled inputs are clipped to ±1.2: 20 % beyond the offline excitation.
FEATURE_LIMIT = 1.2

_Layer = tuple[NDArray[np.float64], NDArray[np.float64], bool, slice | None]


class _StateFeatures:
    """Regressors ``φ(q, q̇)`` of the correction, from the frozen offline network.

    ``φ = [1, q_s, q̇_s, 0 … 0, a_1, a_2, …]``: a constant, the scaled position and velocity
    (clipped to ±:data:`FEATURE_LIMIT`), zeros in place of the scaled acceleration, and the
    hidden-layer activations ``a_l`` of every sub-network evaluated at ``(q, q̇, q̈ = 0)``.
    Sub-networks of equal depth are stacked block-diagonally, so one evaluation is a few
    small numpy operations whatever the number of joints.
    """

    def __init__(self, model: NeuralModel) -> None:
        input_scaler, output_scaler = model._scalers()
        self.input_offset, self.input_gain = input_scaler.offset, input_scaler.gain
        self.output_gain = output_scaler.gain
        n_features, n = model.n_features, model.n_outputs
        self.n_state = 2 * n
        # scaled features of q̈ = 0: constant, kept in the buffer handed to the first layer
        self._scaled = np.empty(n_features)
        self._scaled[2 * n :] = -self.input_offset[2 * n :] * self.input_gain[2 * n :]
        by_depth: dict[int, list[int]] = {}
        for k, net in enumerate(model.subnetworks):
            by_depth.setdefault(net.n_layers, []).append(k)
        start = 1 + n_features
        self.groups: list[list[_Layer]] = []
        for ks in by_depth.values():
            nets = [model.subnetworks[k] for k in ks]
            layers: list[_Layer] = []
            for layer in range(nets[0].n_layers - 1):  # hidden layers only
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
                layers.append((np.ascontiguousarray(w), b, True, slice(start, start + b.size)))
                start += b.size
            self.groups.append(layers)
        self.size = start

    def evaluate(self, x: NDArray[np.float64], phi: NDArray[np.float64]) -> None:
        """Write ``φ`` of the physical features ``x`` (only ``q``, ``q̇`` are read) into ``phi``."""
        m = self.n_state
        scaled = self._scaled
        np.subtract(x[:m], self.input_offset[:m], out=scaled[:m])
        scaled[:m] *= self.input_gain[:m]
        for layers in self.groups:
            a = scaled
            for weights, bias, _, target in layers:
                s = weights @ a
                s += bias
                s *= 0.5
                np.tanh(s, out=s)  # Γ(s) = tanh(s / 2)
                phi[target] = s
                a = s
        phi[0] = 1.0
        np.clip(scaled[:m], -FEATURE_LIMIT, FEATURE_LIMIT, out=phi[1 : 1 + m])
        phi[1 + m : 1 + 3 * (m // 2)] = 0.0


class OnlineNeuralComputedTorque(NeuralComputedTorque):
    """NCTC plus a correction of the torque map learned online from measured samples.

    The commanded torque is ``τ = N(q, q̇, u) + c(q, q̇)``: the offline network ``N``,
    frozen, plus a correction that is linear in fixed regressors,
    ``c(q, q̇) = Wᵀ φ(q, q̇)`` with ``φ = [1, q_s, q̇_s, hidden activations of N at
    (q, q̇, 0)]`` (37 regressors per joint on the two-link arm, scaled units). ``W`` starts
    at zero (the offline controller) and is refitted every ``update_every`` samples by
    weighted ridge regression on a buffer of measured records ``(φ(q̄_j, q̇_j), τ_j −
    N(q̄_j, q̇_j, q̈_j))``, built with the same backward differences as the offline data
    (``fbl_pin.learning.experiment``) from the measured positions and the applied torques — the
    dynamic model is never used. Everything is deterministic.

    Why this design (the earlier version fine-tuned all of ``N``'s weights by a few
    Levenberg–Marquardt steps on the last 0.5 s of samples; on the two-link arm with the
    thesis's mass change its transient was up to 7x worse than not adapting, and with a
    weaker offline network it diverged):

    * **Residual, linear in its parameters.** The fit is a convex least-squares problem
      with a unique, smoothly varying solution, and the regressors are bounded (tanh
      activations, inputs clipped to ±:data:`FEATURE_LIMIT`), so the correction cannot
      extrapolate wildly away from the data, and the offline network — accurate over its
      whole excitation region — is never damaged.
    * **No dependence on the commanded acceleration.** ``c`` depends on ``(q, q̇)`` only,
      so it cannot change the loop's gain ``∂τ/∂u`` (the learned inertia): the sampled
      loop's stability margin stays that of the offline network. Fitting a ``q̈`` term
      online was measured to be harmful: right after a change the feedback loop correlates
      ``q̈`` with the residual, the fit attributes a gravity change to inertia, and
      evaluated at the large ``u`` of the transient the correction overshoots (peak errors
      up to 1.6x those of the fixed network). A mass change acts mostly through gravity
      (70 N m of the two-link change versus a few N m of ``ΔM q̈``), which ``c`` captures.
    * **Records spaced in state space.** A record enters the ring buffer only when its
      scaled features differ from the last one admitted by at least ``spacing`` (∞-norm):
      at rest nothing is added, so nothing informative is forgotten, and the buffer spans
      several moves rather than the last half second. When the plant changes suddenly the
      measured acceleration departs from the commanded one and records are admitted
      faster, so the memory turns over fastest exactly when it should.
    * **Forgetting.** Records are weighted ``exp(−age / memory)``, age counted in admitted
      records, so pre-change records fade out smoothly instead of competing with the new
      ones until the ring overwrites them.
    * **Trust region.** Each update moves ``W`` towards the ridge solution by at most
      ``max_change`` (weighted RMS over the buffer of the change of the scaled
      correction), and the correction itself is clipped to ±``correction_limit`` (scaled
      units, 1 = half the offline torque range).
    * Evaluated and rejected: a held-out check of each update on the newest records (it
      only delays the adaptation: worse peaks), full-network fine-tuning with damping
      floors (diverges with the weaker network), an acceleration term with its own,
      stronger damping (no gain in accuracy, worse transients).

    On the two-link arm, back-and-forth moves of 2 s, masses 2 → 2.5 kg and 3 → 1 kg at
    t_c ∈ {0.5, 1, 2, 3.3} s, both the default network and a weak one (4000 samples, 150
    iterations): the peak error stays at 0.16-0.55x that of the fixed network and the
    error of the last 0.5 s at 0.10-0.21x; see ``benchmarks/bench_neural.py``.

    The controller assumes the sampled (zero-order hold) loop of :func:`~fbl_pin.simulate`
    — one :meth:`compute` call per sample, at spacing ``dt`` — and that the torque it
    returns is the torque applied (no saturation). :meth:`reset` (called by the simulator
    at the start of each run) clears the correction and the buffer, so repeated runs give
    identical results. Like :class:`NeuralComputedTorque` it checks the offline network's
    inputs against its training envelope and returns the count as its ``run_report()``.

    Parameters
    ----------
    model : NeuralModel
        Offline-trained NCTC network; copied, and never modified.
    gains : Gains, optional
        Outer-loop gains (K_p = 100, K_v = 20 by default).
    dt : float
        Sampling period [s] of the loop.
    buffer_size : int
        Records kept.
    update_every : int
        Samples between two refits of the correction.
    min_samples : int
        Records needed before the first refit.
    spacing : float
        Minimum ∞-distance, in scaled features, between two admitted records (0 admits
        every sample).
    memory : float
        Forgetting scale, in admitted records.
    regularization : float
        Ridge penalty on ``W``, relative to the total record weight.
    max_change : float
        Largest RMS change of the scaled correction over the buffer in one update.
    correction_limit : float
        Bound on each joint's scaled correction.
    envelope_margin : float
        Tolerance of the envelope check, as a fraction of each input's training range.

    Raises
    ------
    InvalidArgument
        For a size that is not a positive integer, ``min_samples > buffer_size`` or a
        non-positive parameter; see also :class:`NeuralComputedTorque`.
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
        min_samples: int = 50,
        spacing: float = 0.01,
        memory: float = 400.0,
        regularization: float = 1e-4,
        max_change: float = 0.05,
        correction_limit: float = 1.0,
        envelope_margin: float = ENVELOPE_MARGIN,
    ):
        super().__init__(copy.deepcopy(model), gains, envelope_margin=envelope_margin)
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
        self.dt = self.sample_time = check_positive("dt", dt)
        self.buffer_size = buffer_size
        self.update_every = update_every
        self.min_samples = min_samples
        self.spacing = check_positive("spacing", spacing, allow_zero=True)
        self.memory = check_positive("memory", memory)
        self.regularization = check_positive("regularization", regularization)
        self.max_change = check_positive("max_change", max_change)
        self.correction_limit = check_positive("correction_limit", correction_limit)
        self._regressors = _StateFeatures(self.model)
        n, p = self.nq, self._regressors.size
        self._phi_buffer = np.empty((buffer_size, p))
        self._residual_buffer = np.empty((buffer_size, n))
        self._phi = np.empty(p)
        self._record_x = np.empty(3 * n)
        self._last_admitted = np.empty(3 * n)
        self._positions = np.empty((4, n))  # q_{k-3} .. q_k
        self._torques = np.empty((3, n))  # τ_{k-3} .. τ_{k-1} when sample k arrives
        #: Number of refits of the correction in the current run.
        self.updates = 0
        self.reset()

    @property
    def correction_weights(self) -> NDArray[np.float64]:
        """Copy of ``W``, shape (n_regressors, nq): scaled correction per regressor."""
        return self._weights.copy()

    def reset(self) -> None:
        """Clear the correction (back to the offline network) and empty the buffer."""
        self._weights = np.zeros((self._regressors.size, self.nq))
        self._count = 0  # samples seen
        self._stored = 0  # records admitted (ring index = stored % size)
        self.updates = 0
        super().reset()  # the envelope count

    def symbolic(self) -> SymbolicLaw:
        """Refused: the online correction changes every few samples; no fixed CasADi form.

        Raises
        ------
        InvalidArgument
            Always; simulate this controller with :func:`fbl_pin.simulate`.
        """
        raise InvalidArgument(
            f"controller {self.name!r} learns while it runs and has no fixed CasADi form: "
            "use fbl_pin.simulate (sampled), not the compiled loop or code generation"
        )

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Network torque plus the learned correction [N m], after recording the sample."""
        positions = self._positions
        positions[:-1] = positions[1:]
        positions[-1] = q
        self._count += 1
        if self._count >= 4:
            self._record()
        if self._stored >= self.min_samples and self._count % self.update_every == 0:
            self._update()
        n = self.nq
        x = self._slot()  # the envelope monitor's next row
        x[:n] = q
        x[n : 2 * n] = v
        x[2 * n :] = ddy_desired + self._kv * (dy_desired - v) + self._kp * (y_desired - q)
        tau = self._predict(x)
        if self.updates:
            self._regressors.evaluate(x, self._phi)
            correction = self._phi @ self._weights
            np.clip(correction, -self.correction_limit, self.correction_limit, out=correction)
            tau += correction / self._regressors.output_gain
        torques = self._torques
        torques[:-1] = torques[1:]
        torques[-1] = tau
        return tau

    def _record(self) -> None:
        """Admit the record of τ_{k−2}, bracketed by q_{k−3} .. q_k, if it is new enough.

        When sample k arrives ``_positions`` holds q_{k−3} .. q_k and ``_torques`` holds
        τ_{k−3} .. τ_{k−1}, so τ_{k−2} is ``_torques[1]``.
        """
        p, dt, n = self._positions, self.dt, self.nq
        x = self._record_x
        x[:n], x[n : 2 * n], x[2 * n :] = interval_motion(p[0], p[1], p[2], p[3], dt)
        regressors = self._regressors
        scaled = (x - regressors.input_offset) * regressors.input_gain
        if self._stored and np.max(np.abs(scaled - self._last_admitted)) < self.spacing:
            return
        self._last_admitted[:] = scaled
        row = self._stored % self.buffer_size
        regressors.evaluate(x, self._phi_buffer[row])
        residual = (self._torques[1] - self._predict(x)) * regressors.output_gain
        self._residual_buffer[row] = residual
        self._stored += 1

    def _update(self) -> None:
        """Move ``W`` towards the weighted ridge fit of the buffer, within the trust region."""
        rows = min(self._stored, self.buffer_size)
        age = (self._stored - 1 - np.arange(rows)) % self.buffer_size
        weight = np.exp(-age / self.memory)
        total = float(weight.sum())
        phi = self._phi_buffer[:rows]
        weighted = phi * weight[:, None]
        system = weighted.T @ phi
        system[np.diag_indices_from(system)] += self.regularization * total
        try:
            target = scipy.linalg.cho_solve(
                scipy.linalg.cho_factor(system), weighted.T @ self._residual_buffer[:rows]
            )
        except np.linalg.LinAlgError:  # cannot happen with a positive penalty; keep W
            return
        step = target - self._weights
        change = phi @ step
        rms = np.sqrt(weight @ (change * change) / total)
        step *= np.minimum(1.0, self.max_change / np.maximum(rms, 1e-300))
        self._weights += step
        self.updates += 1
