"""fbl_pin: trajectory-tracking control of URDF manipulators on Pinocchio and CasADi.

The public API is named here; everything else is an implementation detail.
"""

from importlib.metadata import PackageNotFoundError, version

from .controllers import PD, ComputedTorque, Controller, make_controller
from .events import MassChange, PlantChange, TorqueDisturbance
from .exceptions import (
    CompilationError,
    FblError,
    InvalidArgument,
    InvalidRobot,
    KernelError,
    NetworkMismatch,
    NetworkNotFound,
    RobotNotFound,
    SimulationDiverged,
    SingularDecoupling,
)
from .gains import Gains
from .results import Metrics, Results
from .robot import Robot, load_robot, load_urdf
from .simulate import simulate
from .trajectory import Circle, Cubic, Quintic, Reference, Sinusoid, Trajectory

try:
    __version__ = version("fbl_pin")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0"

__all__ = [
    "PD",
    "Circle",
    "CompilationError",
    "ComputedTorque",
    "Controller",
    "Cubic",
    "FblError",
    "Gains",
    "InvalidArgument",
    "InvalidRobot",
    "KernelError",
    "MassChange",
    "Metrics",
    "NetworkMismatch",
    "NetworkNotFound",
    "PlantChange",
    "Quintic",
    "Reference",
    "Results",
    "Robot",
    "RobotNotFound",
    "SimulationDiverged",
    "SingularDecoupling",
    "Sinusoid",
    "TorqueDisturbance",
    "Trajectory",
    "__version__",
    "load_robot",
    "load_urdf",
    "make_controller",
    "simulate",
]
