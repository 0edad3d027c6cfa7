"""Control laws; every one implements :class:`Controller`."""

from .base import Controller
from .computed_torque import ComputedTorque
from .factory import CONTROLLERS, make_controller
from .pd import PD

__all__ = ["CONTROLLERS", "PD", "ComputedTorque", "Controller", "make_controller"]
