"""The engines a run can drive, one file each, and the registry that names them.

A new plant is one file here implementing :class:`~fbl_pin.sim.plant.Plant`, plus one
entry in :data:`PLANTS`. Wrappers (:class:`PlantWrapper`: :class:`QuantisedEncoder`,
:class:`ComputationDelay`) stand between any plant and the controller; :mod:`.drives`
holds the geared-drive dynamics a URDF does not state. MuJoCo is imported when a MuJoCo
plant is first built (or ``MuJoCoPlant`` or a drive first named), not with this package.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..._lazy import lazy_names
from ...exceptions import InvalidArgument
from ...robot import Robot
from ..plant import Plant
from .pinocchio import PinocchioPlant

if TYPE_CHECKING:
    from .delay import ComputationDelay, command_delay
    from .drives import SMALL_ARM_DRIVE, GearedDrive, unmodelled_plant
    from .encoder import QuantisedEncoder
    from .mujoco import MuJoCoPlant
    from .wrapper import PlantWrapper


def _mujoco(robot: Robot, **options: Any) -> Plant:
    """A :class:`~fbl_pin.sim.plants.mujoco.MuJoCoPlant` (imports MuJoCo on first use)."""
    from .mujoco import MuJoCoPlant

    return MuJoCoPlant(robot, **options)


#: Plant builders by name (``--plant`` on the command line): ``builder(robot, dt=, substeps=)``.
PLANTS: dict[str, Callable[..., Plant]] = {
    "pinocchio": PinocchioPlant,
    "mujoco": _mujoco,
}


def make_plant(name: str, robot: Robot, *, dt: float = 1e-3, substeps: int = 1) -> Plant:
    """The plant called ``name`` (see :data:`PLANTS`) of ``robot``.

    Raises
    ------
    InvalidArgument
        If no plant has that name.
    """
    if name not in PLANTS:
        raise InvalidArgument(f"unknown plant {name!r}; choose one of {list(PLANTS)}")
    return PLANTS[name](robot, dt=dt, substeps=substeps)


__all__ = [
    "PLANTS",
    "SMALL_ARM_DRIVE",
    "ComputationDelay",
    "GearedDrive",
    "MuJoCoPlant",
    "PinocchioPlant",
    "PlantWrapper",
    "QuantisedEncoder",
    "command_delay",
    "make_plant",
    "unmodelled_plant",
]

#: Public name -> the module that defines it (imported on first use).
_PUBLIC: dict[str, str] = {
    "SMALL_ARM_DRIVE": "drives",
    "ComputationDelay": "delay",
    "GearedDrive": "drives",
    "MuJoCoPlant": "mujoco",
    "PlantWrapper": "wrapper",
    "QuantisedEncoder": "encoder",
    "command_delay": "delay",
    "unmodelled_plant": "drives",
}

__getattr__, __dir__ = lazy_names(__name__, _PUBLIC, __all__)
