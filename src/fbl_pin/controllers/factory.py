"""Controllers by name, for the command line and the studies."""

from __future__ import annotations

from collections.abc import Callable

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from .base import Controller
from .computed_torque import ComputedTorque
from .pd import PD

ControllerFactory = Callable[[Robot, Gains | None], Controller]

#: Model-based laws built from the controller's robot model and gains.
CONTROLLERS: dict[str, ControllerFactory] = {
    "pd": lambda robot, gains: PD(robot, gains),
    "pd-gravity": lambda robot, gains: PD(robot, gains, gravity_compensation=True),
    "ctc": lambda robot, gains: ComputedTorque(robot, gains),
}


def make_controller(name: str, robot: Robot, gains: Gains | None = None) -> Controller:
    """Build the controller called ``name`` on the model ``robot``.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    robot : Robot
        The controller's model of the arm (its estimate; pass the plant for an exact model).
    gains : Gains, optional
        Outer-loop gains; defaults of each law when ``None``.

    Raises
    ------
    InvalidArgument
        If ``name`` is not a known controller.
    """
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise InvalidArgument(
            f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}"
        ) from None
    return factory(robot, gains)
