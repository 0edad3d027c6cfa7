"""Simulation: the plant interface and its engines, the sampled-data loop, the compiled loop.

:class:`Plant` is what a controller drives: :class:`PinocchioPlant` (the default, RK4 or
RK45 over Pinocchio's ABA) or :class:`MuJoCoPlant` (MuJoCo's own RK4, an independent
engine built from the same URDF). :func:`simulate` runs any controller against any plant;
:func:`simulate_compiled` runs a law with a CasADi form on the Pinocchio plant as one call of
generated C. Events change the plant during a run.

The names load on first use (:mod:`fbl_pin._lazy`), so ``fbl_pin.sim.loop`` does not
import the compiled loop or MuJoCo. A new public name is one entry in ``_PUBLIC``,
one in ``__all__`` and one import under ``TYPE_CHECKING``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

#: Public name -> the module that defines it (imported on first use).
_PUBLIC: dict[str, str] = {
    "DEFAULT_DIVERGENCE_LIMIT": "divergence",
    "MAX_HISTORY_BYTES": "setup",
    "MAX_SAMPLES": "setup",
    "MAX_SUBSTEPS": "setup",
    "PLANTS": "plants",
    "CompiledClosedLoop": "compiled_loop",
    "Event": "events",
    "MassChange": "events",
    "MuJoCoPlant": "plants",
    "PinocchioPlant": "plants",
    "Plant": "plant",
    "PlantChange": "events",
    "StageTorque": "plant",
    "TorqueDisturbance": "events",
    "as_plant": "loop",
    "check_run_size": "setup",
    "compiled_closed_loop": "compiled_loop",
    "make_plant": "plants",
    "simulate": "loop",
    "simulate_compiled": "compiled_loop",
    "SMALL_ARM_DRIVE": "plants",
    "ComputationDelay": "plants",
    "GearedDrive": "plants",
    "PlantWrapper": "plants",
    "QuantisedEncoder": "plants",
    "command_delay": "plants",
    "unmodelled_plant": "plants",
}

if TYPE_CHECKING:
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
        command_delay,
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
    "command_delay",
    "compiled_closed_loop",
    "make_plant",
    "simulate",
    "simulate_compiled",
    "unmodelled_plant",
]

__getattr__, __dir__ = lazy_names(__name__, _PUBLIC, __all__)
