"""Simulation: the plant interface and its engines, the sampled-data loop, the compiled loop.

:class:`Plant` is what a controller drives: :class:`PinocchioPlant` (the default, RK4 or
RK45 over Pinocchio's ABA) or :class:`MuJoCoPlant` (MuJoCo's own RK4, an independent
engine built from the same URDF). :func:`simulate` runs any controller against any plant;
:func:`simulate_compiled` runs a law with a CasADi form on the Pinocchio plant as one call of
generated C. Events change the plant during a run.
"""

from .compiled_loop import CompiledClosedLoop, compiled_closed_loop, simulate_compiled
from .divergence import DEFAULT_DIVERGENCE_LIMIT
from .events import Event, MassChange, PlantChange, TorqueDisturbance
from .loop import as_plant, simulate
from .plant import Plant, StageTorque
from .plants import (
    PLANTS,
    SMALL_ARM_DRIVE,
    ComputationDelay,
    GearedDrive,
    MuJoCoPlant,
    PinocchioPlant,
    PlantWrapper,
    QuantisedEncoder,
    make_plant,
    unmodelled_plant,
)
from .setup import MAX_HISTORY_BYTES, MAX_SAMPLES, MAX_SUBSTEPS, check_run_size

__all__ = [
    "DEFAULT_DIVERGENCE_LIMIT",
    "MAX_HISTORY_BYTES",
    "MAX_SAMPLES",
    "MAX_SUBSTEPS",
    "PLANTS",
    "SMALL_ARM_DRIVE",
    "CompiledClosedLoop",
    "ComputationDelay",
    "Event",
    "GearedDrive",
    "MassChange",
    "MuJoCoPlant",
    "PinocchioPlant",
    "Plant",
    "PlantChange",
    "PlantWrapper",
    "QuantisedEncoder",
    "StageTorque",
    "TorqueDisturbance",
    "as_plant",
    "check_run_size",
    "compiled_closed_loop",
    "make_plant",
    "simulate",
    "simulate_compiled",
    "unmodelled_plant",
]
