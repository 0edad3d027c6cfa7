"""fbl_pin: trajectory-tracking control of URDF manipulators on Pinocchio and CasADi.

The public API is named here (``import fbl_pin as fp`` is enough for the README and every
notebook); the sub-packages :mod:`fbl_pin.codegen` and :mod:`fbl_pin.viz` hold the C export
and the 3-D views. Everything else is an implementation detail. The layers, from the
bottom: ``toolchain`` → ``symbolic`` → ``robot``, ``trajectory`` → ``neural`` →
``controllers`` → ``sim`` → ``learning`` → ``codegen`` → ``studies`` → ``cli``.
"""

from importlib.metadata import PackageNotFoundError, version

from .controllers import (
    LAWS,
    PD,
    ComputedTorque,
    Controller,
    FeedbackLinearization,
    NeuralComputedTorque,
    NeuroFeedbackLinearization,
    OnlineNeuralComputedTorque,
    SymbolicComputedTorque,
    SymbolicLaw,
    make_controller,
)
from .controllers.literal_nfl import LiteralNeuroFeedbackLinearization
from .exceptions import (
    CompilationError,
    FblError,
    InvalidArgument,
    InvalidRobot,
    KernelError,
    NetworkMismatch,
    NetworkNotFound,
    RobotNotFound,
    SchedulerUnreachable,
    SimulationDiverged,
    SingularDecoupling,
)
from .gains import Gains
from .learning import (
    OperatingEnvelope,
    PlantData,
    back_and_forth,
    collect_plant_data,
    nctc_data,
    nfl_data,
    train_nctc,
    train_nfl,
)
from .learning.recipes import THESIS_RECIPE, THESIS_RECIPE_WITH_BIASES, train_literal_nfl
from .lie import ControlAffineSystem, OutputLinearization
from .neural import AffineNeuralModel, NeuralModel, load_network
from .plotting import plot_comparison, plot_results
from .results import Metrics, Results
from .robot import MAX_JOINTS, Robot, load_robot, load_urdf
from .sim import (
    PLANTS,
    MassChange,
    MuJoCoPlant,
    PinocchioPlant,
    Plant,
    PlantChange,
    TorqueDisturbance,
    make_plant,
    simulate,
    simulate_compiled,
)
from .trajectory import Circle, Cubic, Quintic, Reference, Sinusoid, Trajectory

try:
    __version__ = version("fbl_pin")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0"

__all__ = [
    "LAWS",
    "MAX_JOINTS",
    "PD",
    "PLANTS",
    "THESIS_RECIPE",
    "THESIS_RECIPE_WITH_BIASES",
    "AffineNeuralModel",
    "Circle",
    "CompilationError",
    "ComputedTorque",
    "ControlAffineSystem",
    "Controller",
    "Cubic",
    "FblError",
    "FeedbackLinearization",
    "Gains",
    "InvalidArgument",
    "InvalidRobot",
    "KernelError",
    "LiteralNeuroFeedbackLinearization",
    "MassChange",
    "Metrics",
    "MuJoCoPlant",
    "NetworkMismatch",
    "NetworkNotFound",
    "NeuralComputedTorque",
    "NeuralModel",
    "NeuroFeedbackLinearization",
    "OnlineNeuralComputedTorque",
    "OperatingEnvelope",
    "OutputLinearization",
    "PinocchioPlant",
    "Plant",
    "PlantChange",
    "PlantData",
    "Quintic",
    "Reference",
    "Results",
    "Robot",
    "RobotNotFound",
    "SchedulerUnreachable",
    "SimulationDiverged",
    "SingularDecoupling",
    "Sinusoid",
    "SymbolicComputedTorque",
    "SymbolicLaw",
    "TorqueDisturbance",
    "Trajectory",
    "__version__",
    "back_and_forth",
    "collect_plant_data",
    "load_network",
    "load_robot",
    "load_urdf",
    "make_controller",
    "make_plant",
    "nctc_data",
    "nfl_data",
    "plot_comparison",
    "plot_results",
    "simulate",
    "simulate_compiled",
    "train_literal_nfl",
    "train_nctc",
    "train_nfl",
]
