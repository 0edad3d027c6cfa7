"""Control laws; every one implements :class:`Controller`."""

from .base import Controller
from .computed_torque import ComputedTorque, SymbolicComputedTorque
from .factory import CONTROLLERS, make_controller
from .feedback_linearization import FeedbackLinearization
from .pd import PD
from .symbolic_law import SymbolicLaw

__all__ = [
    "CONTROLLERS",
    "PD",
    "ComputedTorque",
    "Controller",
    "FeedbackLinearization",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "make_controller",
]
