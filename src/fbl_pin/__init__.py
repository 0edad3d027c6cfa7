"""fbl_pin: trajectory-tracking control of URDF manipulators on Pinocchio and CasADi.

The public API is named here (``import fbl_pin as fp`` is enough for the README and every
notebook); the sub-packages :mod:`fbl_pin.codegen` and :mod:`fbl_pin.viz` hold the C export
and the 3-D views. Everything else is an implementation detail. The layers, from the
bottom: ``toolchain`` → ``symbolic`` → ``robot``, ``trajectory`` → ``neural`` →
``controllers`` → ``sim`` → ``learning`` → ``codegen`` → ``studies`` → ``cli``.

The names are loaded lazily: ``import fbl_pin`` imports no sub-module, and the first use
of a name (``fp.simulate``, ``from fbl_pin import Robot``) imports the module that defines
it (:data:`_PUBLIC`), so that a command line or a script that needs Pinocchio does not
pay for Matplotlib, SciPy or MuJoCo. A new public name is one entry in :data:`_PUBLIC`,
one in ``__all__`` and one import under ``TYPE_CHECKING`` (for type checkers; a test
checks that the three agree).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_names

#: Every public name and the module (relative to this package) that defines it.
_PUBLIC: dict[str, str] = {
    "LAWS": "controllers",
    "MAX_JOINTS": "robot",
    "PD": "controllers",
    "PLANTS": "sim",
    "AffineNeuralModel": "neural",
    "Circle": "trajectory",
    "CompilationError": "exceptions",
    "ComputedTorque": "controllers",
    "ControlAffineSystem": "lie",
    "Controller": "controllers",
    "Cubic": "trajectory",
    "FblError": "exceptions",
    "FeedbackLinearization": "controllers",
    "Gains": "gains",
    "InvalidArgument": "exceptions",
    "InvalidRobot": "exceptions",
    "KernelError": "exceptions",
    "MassChange": "sim",
    "Metrics": "results",
    "MuJoCoPlant": "sim",
    "NetworkMismatch": "exceptions",
    "NetworkNotFound": "exceptions",
    "NeuralComputedTorque": "controllers",
    "NeuralModel": "neural",
    "NeuroFeedbackLinearization": "controllers",
    "OnlineNeuralComputedTorque": "controllers",
    "OperatingEnvelope": "learning",
    "OutputLinearization": "lie",
    "PinocchioPlant": "sim",
    "Plant": "sim",
    "PlantChange": "sim",
    "PlantData": "learning",
    "Quintic": "trajectory",
    "Reference": "trajectory",
    "Results": "results",
    "Robot": "robot",
    "RobotNotFound": "exceptions",
    "SchedulerUnreachable": "exceptions",
    "SimulationDiverged": "exceptions",
    "SingularDecoupling": "exceptions",
    "Sinusoid": "trajectory",
    "SymbolicComputedTorque": "controllers",
    "SymbolicLaw": "controllers",
    "TorqueDisturbance": "sim",
    "Trajectory": "trajectory",
    "back_and_forth": "learning",
    "collect_plant_data": "learning",
    "load_network": "neural",
    "load_robot": "robot",
    "load_urdf": "robot",
    "make_controller": "controllers",
    "make_plant": "sim",
    "nctc_data": "learning",
    "nfl_data": "learning",
    "plot_comparison": "plotting",
    "plot_results": "plotting",
    "simulate": "sim",
    "simulate_compiled": "sim",
    "train_nctc": "learning",
    "train_nfl": "learning",
    "__version__": "_version",
}

if TYPE_CHECKING:
    from ._version import __version__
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


__all__ = [
    "LAWS",
    "MAX_JOINTS",
    "PD",
    "PLANTS",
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
    "train_nctc",
    "train_nfl",
]

__getattr__, __dir__ = lazy_names(__name__, _PUBLIC, __all__)
