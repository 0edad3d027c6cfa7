"""Controllers by name, for the command line and the studies."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from .base import Controller
from .computed_torque import ComputedTorque, SymbolicComputedTorque
from .feedback_linearization import FeedbackLinearization
from .pd import PD

#: Names accepted by :func:`make_controller`, with what each is.
CONTROLLERS: dict[str, str] = {
    "pd": "PD on the joint error",
    "pd-gravity": "PD plus the model's gravity torque",
    "ctc": "computed torque, M(q) u + H(q, q̇) (thesis eq. 3.14)",
    "fl": "feedback linearization of q with feedforward q̈_d",
    "fl-thesis": "feedback linearization of q, outer loop K_D ė + K_p e (thesis eq. 4.42)",
    "fl-task": "feedback linearization of a frame's position (task space)",
    "nctc": "neural computed torque (a trained network replaces M u + H)",
    "nctc-online": "neural computed torque that keeps retraining on recent measurements",
    "nfl": "neuro feedback linearization (a network replaces α(x) + β(x) v), K_D ė + K_p e",
    "nfl-ff": "neuro feedback linearization with feedforward ÿ_d + K_D ė + K_p e",
}
_NEURAL = ("nctc", "nctc-online", "nfl", "nfl-ff")


def make_controller(
    name: str,
    robot: Robot,
    gains: Gains | None = None,
    *,
    compiled: bool | None = None,
    frame: str | None = None,
    network: str | Path | None = None,
    dt: float = 1e-3,
) -> Controller:
    """Build the controller called ``name`` on the model ``robot``.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    robot : Robot
        The controller's model of the arm (its estimate; pass the plant for an exact model).
    gains : Gains, optional
        Outer-loop gains; defaults of each law when ``None``.
    compiled : bool, optional
        For ``ctc`` and the ``fl`` family: evaluate the law through generated, compiled C.
        ``None`` keeps each law's default (numeric Pinocchio for ``ctc``, C for ``fl``).
    frame : str, optional
        Frame whose position ``fl-task`` controls; the model's last frame by default.
    network : str or Path, optional
        Trained network file (``fbl-pin train``), required by the neural laws.
    dt : float
        Sample time [s] of the loop (used by ``nctc-online``, which learns from samples).

    Raises
    ------
    InvalidArgument
        If ``name`` is unknown, or a network is missing or given where none is used.
    """
    if name not in CONTROLLERS:
        raise InvalidArgument(f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}")
    if name in _NEURAL:
        if network is None:
            raise InvalidArgument(f"controller {name!r} needs a trained network file (--network)")
        from ..neural.workflow import neural_controller

        return neural_controller(name, robot, gains, network, dt)
    if network is not None:
        raise InvalidArgument(f"controller {name!r} uses no network; drop --network")
    if name == "pd":
        return PD(robot, gains)
    if name == "pd-gravity":
        return PD(robot, gains, gravity_compensation=True)
    if name == "ctc":
        return (
            SymbolicComputedTorque(robot, gains, compiled=True)
            if compiled
            else ComputedTorque(robot, gains)
        )
    compile_law = True if compiled is None else compiled
    if name == "fl-task":
        return FeedbackLinearization(
            robot, gains, frame=frame or robot.frame_names()[-1], compiled=compile_law
        )
    return FeedbackLinearization(robot, gains, feedforward=name == "fl", compiled=compile_law)
