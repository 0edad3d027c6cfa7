"""fbl_pin: trajectory-tracking control of URDF manipulators on Pinocchio and CasADi.

The public API is named here (``import fbl_pin as fp`` is enough for the README and every
notebook); the sub-packages :mod:`fbl_pin.codegen` and :mod:`fbl_pin.viz` hold the C export
and the 3-D views. Everything else is an implementation detail. The layers, from the
bottom: ``toolchain`` → ``symbolic`` → ``robot``, ``trajectory`` → ``neural`` →
``controllers`` → ``sim`` → ``learning`` → ``codegen`` → ``studies`` → ``cli``.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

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
    MissingDependency,
    NetworkMismatch,
    NetworkNotFound,
    RobotNotFound,
    SchedulerUnreachable,
    SimulationDiverged,
    SingularDecoupling,
)
from .formulas import LieFormulas, casadi_to_sympy, lie_formulas, simplify_trig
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
    ComputationDelay,
    GearedDrive,
    MassChange,
    MuJoCoPlant,
    PinocchioPlant,
    Plant,
    PlantChange,
    PlantWrapper,
    QuantisedEncoder,
    TorqueDisturbance,
    make_plant,
    simulate,
    simulate_compiled,
    unmodelled_plant,
)
from .trajectory import Circle, Cubic, Quintic, Reference, Sinusoid, Trajectory

#: Public names imported on first use: the studies layer (with its report, viz and storage
#: dependencies) costs ~3 s to import, which ``import fbl_pin`` should not pay.
_LAZY = {"Comparison": "fbl_pin.studies.compare", "compare": "fbl_pin.studies.compare"}


def __getattr__(name: str) -> Any:
    """The public names of :data:`_LAZY`, imported when first asked for."""
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fbl_pin' has no attribute {name!r}")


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
    "Comparison",
    "CompilationError",
    "ComputationDelay",
    "ComputedTorque",
    "ControlAffineSystem",
    "Controller",
    "Cubic",
    "FblError",
    "FeedbackLinearization",
    "Gains",
    "GearedDrive",
    "InvalidArgument",
    "InvalidRobot",
    "KernelError",
    "LieFormulas",
    "LiteralNeuroFeedbackLinearization",
    "MassChange",
    "Metrics",
    "MissingDependency",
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
    "PlantWrapper",
    "QuantisedEncoder",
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
    "casadi_to_sympy",
    "collect_plant_data",
    "compare",
    "lie_formulas",
    "load_network",
    "load_robot",
    "load_urdf",
    "make_controller",
    "make_plant",
    "nctc_data",
    "nfl_data",
    "plot_comparison",
    "plot_results",
    "simplify_trig",
    "simulate",
    "simulate_compiled",
    "train_literal_nfl",
    "train_nctc",
    "train_nfl",
    "unmodelled_plant",
]
