"""Neural computed-torque control, NCTC (thesis §3.5, Fig. 3.4)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument, NetworkMismatch
from ..gains import Gains
from ..neural import ENVELOPE_MARGIN, NeuralModel
from ..neural.inputs import check_continuous, wrap_positions, wrap_positions_sx
from .base import check_gains
from .network_law import NetworkLaw
from .symbolic_law import SymbolicLaw


class NeuralComputedTorque(NetworkLaw):
    """τ = N(q, q̇, u) with u = q̈_d + K_v ė + K_p e: a network in place of M̂ u + Ĥ.

    The network maps the features ``[q, q̇, q̈]`` (the layout of
    ``nctc_input_indices``) to the joint torques. It was trained on
    measured plant data (:func:`~fbl_pin.nctc_data`), so at run time the
    commanded acceleration ``u`` takes the place of ``q̈``; with a perfect network the loop
    is that of computed torque, ë + K_v ė + K_p e = 0 (thesis eq. 3.24).

    Training envelope: the network is only as good as its data. Every sample's network
    inputs ``[q, q̇, u]`` are checked against the per-input range of the training data
    (:attr:`NeuralModel.training_envelope <fbl_pin.NeuralModel.training_envelope>`)
    widened by ``envelope_margin`` of that range on each side; :meth:`run_report` gives
    the fraction of the run's samples outside and which inputs left (see
    ``EnvelopeMonitor``), and :meth:`reset` clears the count.
    Note that ``u`` includes the feedback: a large tracking error (a start-up transient
    from rest onto a moving reference, say) also drives it out.

    Parameters
    ----------
    model : NeuralModel
        Trained network with ``3 nq`` features and ``nq`` outputs.
    gains : Gains, optional
        Outer-loop gains; ω_n = 10 rad/s, ρ = 1 by default (K_p = 100, K_v = 20).
    envelope_margin : float, optional
        Tolerance of the envelope check, as a fraction of each input's training range
        (5 % by default).

    Attributes
    ----------
    envelope : EnvelopeMonitor
        The check of the network's inputs against its training envelope.

    Raises
    ------
    NetworkMismatch
        If the network does not have ``3 n`` inputs and ``n`` outputs.
    InvalidArgument
        If the network is not trained or the gains have the wrong size.
    """

    name = "nctc"

    model: NeuralModel

    def __init__(
        self,
        model: NeuralModel,
        gains: Gains | None = None,
        *,
        envelope_margin: float = ENVELOPE_MARGIN,
        continuous: Sequence[bool] | NDArray[np.bool_] | None = None,
    ):
        if not isinstance(model, NeuralModel):
            raise InvalidArgument(f"model must be a NeuralModel; got {type(model).__name__}")
        n = model.n_outputs
        if model.n_features != 3 * n:
            raise NetworkMismatch(
                f"an NCTC network maps [q, dq, ddq] (3n features) to n torques; this one has "
                f"{model.n_features} features and {n} outputs"
            )
        self._check_trained(model)
        self.model = model
        self.nq = self.output_dimension = n
        # continuous joints: wrapped angle features and errors (see neural.inputs)
        self._wrapped = check_continuous(continuous, n)
        self.gains = check_gains(gains, n)
        self._kp, self._kv = self.gains.kp, self.gains.kv
        self._predict = model.predict_one
        # the network inputs are built in the monitor's next row: recording costs no copy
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
        x[:n] = wrap_positions(q, wrapped)
        x[n : 2 * n] = v
        error = wrap_positions(y_desired - q, wrapped)
        x[2 * n :] = ddy_desired + self._kv * (dy_desired - v) + self._kp * error
        return self._predict(x)

    def run_report(self) -> dict[str, Any]:
        """The envelope check of the run (``EnvelopeMonitor.report``).

        ``out_of_envelope_fraction`` is the fraction of the samples since :meth:`reset`
        with some network input more than ``envelope_margin`` of its training range
        outside that range; the other keys say how many and which inputs (names
        ``q1 .. qn dq1 .. dqn ddq1 .. ddqn``, ``ddq`` standing for the commanded ``u``).
        """
        return self.envelope.report()

    def symbolic(self) -> SymbolicLaw:
        """The same law as a CasADi Function (the network's SX export), e.g. for C code."""
        ports = self._law_ports()
        q, v, y_d, dy_d, ddy_d, kp, kv = ports
        wrapped = self._wrapped
        u = ddy_d + kv * (dy_d - v) + kp * wrap_positions_sx(y_d - q, wrapped)
        tau = self.model.to_casadi()(ca.vertcat(wrap_positions_sx(q, wrapped), v, u))
        return self._as_law(ports, tau)
