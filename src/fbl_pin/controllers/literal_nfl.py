"""The thesis's NFL read literally: a black-box network (q, q̇, v) → τ (thesis §4.5).

§4.5 trains "a neural network [that] maps the input signal vector consisting of v, q and
q̇ to the output torque signal vector τ", with data from a PD loop in which "the output of
the PD controller v is taken to be equal to the torque value". Read literally, every
training pattern has ``τ = v``: the network can only learn the identity in ``v`` (plus
whatever it makes of q, q̇, which carry no information beyond ``τ = v``). In closed loop
``τ = N(q, q̇, v) ≈ v = K_D ė + K_p e`` (eq. 4.42): the literal NFL *is* the PD loop with
the outer-loop gains in N m/rad, with no gravity compensation and no inertia scaling. On
the two-link arm with K_p = 100 N m/rad it therefore sags under gravity (the links need
~90 / ~44 N m to hold near q = 0), which is why its errors are tenths of a radian where
the thesis reports 0.008 / 0.027 rad: the thesis's reported NFL cannot have been trained
on ``τ = v`` data. :class:`~fbl_pin.controllers.NeuroFeedbackLinearization` is the
reading that works (v the realised acceleration, τ = α̂(x) + β̂(x) v).

Data: :func:`literal_nfl_features` of :class:`~fbl_pin.learning.PlantData` from
:func:`~fbl_pin.learning.nfl_data` (its ``pd_output`` is the thesis's v).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import ENVELOPE_MARGIN, NeuralModel
from .base import check_gains
from .network_law import NetworkLaw
from .symbolic_law import SymbolicLaw


def literal_nfl_feature_names(n: int) -> tuple[str, ...]:
    """Input names of the literal NFL network: ``q1 .. qn dq1 .. dqn v1 .. vn``."""
    return tuple(f"{prefix}{i + 1}" for prefix in ("q", "dq", "v") for i in range(n))


class LiteralNeuroFeedbackLinearization(NetworkLaw):
    """τ = N(q, q̇, v) with a black-box network and v = K_D ė + K_p e (+ ÿ_d).

    Parameters
    ----------
    model : NeuralModel
        Trained network (:func:`~fbl_pin.train_literal_nfl`) with the ``3 n`` features
        named ``q1 .. qn dq1 .. dqn v1 .. vn`` (``v`` in the units it was
        trained on: the PD output, N m) and ``n`` torque outputs [N m].
    gains : Gains, optional
        K_p and K_D (``gains.kv``) of the outer loop; ω_n = 10 rad/s, ρ = 1 by default
        (K_p = 100, K_D = 20, as in the thesis).
    feedforward : bool
        Include ÿ_d in v.
    envelope_margin : float, optional
        Tolerance of the training-envelope check, as a fraction of each input's range.
    """

    model: NeuralModel

    def __init__(
        self,
        model: NeuralModel,
        gains: Gains | None = None,
        *,
        feedforward: bool = False,
        envelope_margin: float = ENVELOPE_MARGIN,
    ) -> None:
        if not isinstance(model, NeuralModel):
            raise InvalidArgument(f"model must be a NeuralModel; got {type(model).__name__}")
        self._check_trained(model)
        n = model.n_outputs
        if model.feature_names != literal_nfl_feature_names(n):
            raise InvalidArgument(
                f"a literal NFL network has the 3 n = {3 * n} inputs "
                f"{list(literal_nfl_feature_names(n))}; this one has {list(model.feature_names)} "
                "(train one with fbl_pin.train_literal_nfl)"
            )
        self.model = model
        self.nq = self.output_dimension = n
        self.gains = check_gains(gains, n)
        self.feedforward = bool(feedforward)
        self.name = "nfl-literal-ff" if self.feedforward else "nfl-literal"
        self._kp, self._kd = self.gains.kp, self.gains.kv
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
        x[:n] = q
        x[n : 2 * n] = v
        w = x[2 * n :]
        np.multiply(self._kd, dy_desired - v, out=w)
        w += self._kp * (y_desired - q)
        if self.feedforward:
            w += ddy_desired
        return self.model.predict_one(x)

    def symbolic(self) -> SymbolicLaw:
        """The same law as a CasADi Function (the network's SX export)."""
        ports = self._law_ports()
        q, v, y_d, dy_d, ddy_d, kp, kv = ports
        w = kv * (dy_d - v) + kp * (y_d - q) + (ddy_d if self.feedforward else 0.0)
        tau = self.model.to_casadi()(ca.vertcat(q, v, w))
        return self._as_law(ports, tau)
