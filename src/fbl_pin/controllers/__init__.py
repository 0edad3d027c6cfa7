"""Control laws; every one implements :class:`Controller`."""

from .base import Controller
from .computed_torque import ComputedTorque, SymbolicComputedTorque
from .factory import CONTROLLERS, make_controller
from .feedback_linearization import FeedbackLinearization
from .neural_computed_torque import NeuralComputedTorque
from .neuro_feedback_linearization import NeuroFeedbackLinearization
from .online_retraining import OnlineNeuralComputedTorque
from .pd import PD
from .symbolic_law import SymbolicLaw

__all__ = [
    "CONTROLLERS",
    "PD",
    "ComputedTorque",
    "Controller",
    "FeedbackLinearization",
    "NeuralComputedTorque",
    "NeuroFeedbackLinearization",
    "OnlineNeuralComputedTorque",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "make_controller",
]
