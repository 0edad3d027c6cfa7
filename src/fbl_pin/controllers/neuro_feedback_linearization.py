"""Neuro-feedback linearization, NFL (thesis §4.5, §5.3)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import ENVELOPE_MARGIN, AffineNeuralModel
from ..neural.inputs import check_continuous, wrap_positions, wrap_positions_sx
from .base import check_gains
from .network_law import NetworkLaw
from .symbolic_law import SymbolicLaw


class NeuroFeedbackLinearization(NetworkLaw):
    """τ = α̂(x) + β̂(x) v with learned α̂, β̂ and a linear outer loop for v.

    The networks replace the feedback-linearizing law u = α(x) + β(x) v of thesis
    eq. 4.62-4.64 (for the joint output α = h(q, q̇), β = M(q)); they were trained with
    ``v`` the acceleration each torque realised (:func:`~fbl_pin.nfl_data`),
    so the inner loop makes q̈ ≈ v. The outer loop is

    - ``feedforward=False`` (thesis eq. 4.42): v = K_D ė + K_p e. Even with exact α, β the
      error then obeys ë + K_D ė + K_p e = ÿ_d, a lag of about ÿ_d / K_p;
    - ``feedforward=True``: v = ÿ_d + K_D ė + K_p e, exact tracking with exact α, β.

    Training envelope: every sample's network inputs ``[q, q̇, v]`` are checked against
    the per-input range of the training data (:attr:`AffineNeuralModel.training_envelope
    <fbl_pin.AffineNeuralModel.training_envelope>`) widened by ``envelope_margin``
    of that range on each side; :meth:`run_report` gives the fraction of the run's samples
    outside and which inputs left (names ``q1 .. dq1 .. v1 ..``), :meth:`reset` clears it.

    Parameters
    ----------
    model : AffineNeuralModel
        Trained control-affine network.
    gains : Gains, optional
        K_p and K_D (``gains.kv``); ω_n = 10 rad/s, ρ = 1 by default.
    feedforward : bool
        Include ÿ_d in v.
    envelope_margin : float, optional
        Tolerance of the envelope check, as a fraction of each input's training range
        (5 % by default).

    Attributes
    ----------
    envelope : EnvelopeMonitor
        The check of the network's inputs against its training envelope.
    """

    model: AffineNeuralModel

    def __init__(
        self,
        model: AffineNeuralModel,
        gains: Gains | None = None,
        *,
        feedforward: bool = False,
        envelope_margin: float = ENVELOPE_MARGIN,
        continuous: Sequence[bool] | NDArray[np.bool_] | None = None,
    ):
        if not isinstance(model, AffineNeuralModel):
            raise InvalidArgument(f"model must be an AffineNeuralModel; got {type(model).__name__}")
        self._check_trained(model)
        self.model = model
        self.nq = self.output_dimension = model.n_joints
        # continuous joints: wrapped angle features and errors (see neural.inputs)
        self._wrapped = check_continuous(continuous, model.n_joints)
        self.gains = check_gains(gains, model.n_joints)
        self.feedforward = bool(feedforward)
        self.name = "nfl-ff" if self.feedforward else "nfl"
        self._kp, self._kd = self.gains.kp, self.gains.kv
        self._predict = model.predict_one
        # the inputs [q, q̇, v] are written into the monitor's next row: no extra buffer
        self._watch_envelope(envelope_margin)

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Network torque [N m]; see :meth:`Controller.compute`."""
        n = self.nq
        x = self._slot()
        wrapped = self._wrapped
        q_feature = wrap_positions(q, wrapped)
        x[:n] = q_feature
        x[n : 2 * n] = v
        w = x[2 * n :]
        np.multiply(self._kd, dy_desired - v, out=w)
        w += self._kp * wrap_positions(y_desired - q, wrapped)
        if self.feedforward:
            w += ddy_desired
        return self._predict(q_feature, v, w)

    def symbolic(self) -> SymbolicLaw:
        """The same law as a CasADi Function (the networks' SX export), e.g. for C code."""
        ports = self._law_ports()
        q, v, y_d, dy_d, ddy_d, kp, kv = ports
        wrapped = self._wrapped
        error = wrap_positions_sx(y_d - q, wrapped)
        w = kv * (dy_d - v) + kp * error + (ddy_d if self.feedforward else 0.0)
        tau = self.model.to_casadi()(wrap_positions_sx(q, wrapped), v, w)
        return self._as_law(ports, tau)
