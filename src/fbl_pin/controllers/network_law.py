"""What every network-driven law shares: the training-envelope check and its CasADi ports.

NCTC, NFL and the literal NFL each compute their torque from a trained network. Each
checks every sample's network inputs against the training data's range (an
:class:`~fbl_pin.neural.EnvelopeMonitor` whose next row the law writes its inputs into),
reports that check as its ``run_report()``, clears it on ``reset()``, and exports the same
law as a parameter-free CasADi Function. This base class holds those parts once.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import casadi as ca

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import AffineNeuralModel, EnvelopeMonitor, NeuralModel
from .base import Controller
from .symbolic_law import LAW_INPUTS, SymbolicLaw, parameter_free_law


class NetworkLaw(Controller):
    """Base of the laws whose torque is a trained network's output.

    Subclasses set ``model``, ``nq``, ``gains`` and ``name``, call :meth:`_watch_envelope`
    in their constructor, and write each sample's network inputs into ``self._slot()``.
    """

    model: NeuralModel | AffineNeuralModel
    gains: Gains
    envelope: EnvelopeMonitor

    @staticmethod
    def _check_trained(model: NeuralModel | AffineNeuralModel) -> None:
        if not model.is_fitted:
            raise InvalidArgument("the network is not trained (its scalers are not fitted)")

    def _watch_envelope(self, envelope_margin: float) -> None:
        """Start the envelope check; the law writes its inputs into the monitor's next row."""
        self.envelope = self.model.envelope_monitor(envelope_margin)
        self._slot = self.envelope.slot

    def reset(self) -> None:
        """Clear the envelope count (the simulator calls this at the start of every run)."""
        self.envelope.reset()

    def run_report(self) -> dict[str, Any]:
        """The envelope check of the run (``EnvelopeMonitor.report``).

        ``out_of_envelope_fraction`` is the fraction of the samples since :meth:`reset`
        with some network input more than the margin of its training range outside that
        range; the other keys say how many and which inputs.
        """
        return self.envelope.report()

    def symbolic_version(self) -> Hashable:
        """Changes when the network is retrained (weights or scalers)."""
        model = self.model
        scalers: tuple[object, ...]
        if isinstance(model, AffineNeuralModel):
            scalers = (model.state_scaler, model.input_scaler, model.output_scaler)
            networks = (*model.alphas, *model.betas)
        else:
            scalers = (model.input_scaler, model.output_scaler)
            networks = tuple(model.subnetworks)
        return (*map(id, scalers), *(net.revision for net in networks))

    def _law_ports(self) -> list[ca.SX]:
        """Symbols of the law's ports ``q, v, y_d, dy_d, ddy_d, kp, kv`` (each ``nq``)."""
        return [ca.SX.sym(port, self.nq) for port in LAW_INPUTS[:7]]

    def _as_law(self, ports: list[ca.SX], tau: ca.SX) -> SymbolicLaw:
        """The parameter-free :class:`SymbolicLaw` of torque ``tau`` over ``ports``."""
        return parameter_free_law(self.name, ports, tau, self.gains)
