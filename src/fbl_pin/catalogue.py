"""The arms a user can name: fbl_pin's built-in robots and example-robot-data's catalogue.

:func:`robot_catalogue` describes each robot by its Pinocchio model (sizes, joint types)
and says whether :func:`fbl_pin.load_robot` accepts it, and if not why, with the same
checks (and the same messages) as loading. It builds the kinematic and inertial model
only, from the URDF with the root joint the example-robot-data loader would add, and reads
no mesh: the whole catalogue takes about a second, where loading every robot with its
geometry takes minutes.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from .exceptions import InvalidRobot, RobotNotFound
from .robot import (
    BUILTIN_ROBOTS,
    DESK_MOUNTED_ARMS,
    FLOATING_BASE_JOINTS,
    JOINT_TYPES,
    MAX_JOINTS,
    load_robot,
    massless_joints,
)

#: Where a catalogue entry comes from.
BUILTIN = "built-in"
EXAMPLE_ROBOT_DATA = "example-robot-data"


@dataclass(frozen=True)
class RobotEntry:
    """One robot of the catalogue.

    Attributes
    ----------
    name : str
        The name :func:`fbl_pin.load_robot` takes.
    origin : str
        ``"built-in"`` or ``"example-robot-data"``.
    nq : int
        Number of joint angles, as :attr:`fbl_pin.Robot.nq` (Pinocchio's ``model.nv``; 0
        when no model could be built): a continuous joint is one angle.
    configuration_size : int
        Size of Pinocchio's configuration vector (its ``model.nq``): a continuous joint
        counts 2, its (cos, sin) pair, so kinova has ``nq = 6`` and ``configuration_size = 9``.
    joint_types : tuple of (str, int)
        How many joints of each type the model has (revolute, continuous, prismatic,
        free-flyer, ...), most frequent first.
    supported : bool
        Whether :func:`fbl_pin.load_robot` accepts the robot.
    reason : str
        Why not (the loader's own message), or notes on a supported one ("" if none).
    """

    name: str
    origin: str
    nq: int
    configuration_size: int
    joint_types: tuple[tuple[str, int], ...]
    supported: bool
    reason: str

    @property
    def joint_summary(self) -> str:
        """The joint types as text, e.g. ``"3 continuous, 3 revolute"``."""
        return ", ".join(f"{count} {kind}" for kind, count in self.joint_types) or "-"


def robot_catalogue(origin: str | None = None) -> list[RobotEntry]:
    """Every built-in and example-robot-data robot, described (see the module notes).

    Parameters
    ----------
    origin : {"built-in", "example-robot-data"}, optional
        Only the robots of this origin; all by default.

    Returns
    -------
    list of RobotEntry
        Built-in robots first, then example-robot-data's in alphabetical order.
    """
    from example_robot_data.robots_loader import ROBOTS

    entries = []
    if origin in (None, BUILTIN):
        entries += [describe_robot(name) for name in BUILTIN_ROBOTS]
    if origin in (None, EXAMPLE_ROBOT_DATA):
        entries += [describe_robot(name) for name in sorted(ROBOTS)]
    return entries


def describe_robot(name: str) -> RobotEntry:
    """The catalogue entry of one built-in or example-robot-data robot.

    Raises
    ------
    RobotNotFound
        If ``name`` is neither.
    """
    if name in BUILTIN_ROBOTS:
        robot = load_robot(name)
        return _entry(name, BUILTIN, robot.model, None)
    from example_robot_data.robots_loader import ROBOTS

    from .robot import _check_example_robot, _example_robot_urdf, example_robot_model

    if name not in ROBOTS:
        raise RobotNotFound(f"no built-in or example-robot-data robot {name!r}")
    loader = ROBOTS[name]
    urdf = _example_robot_urdf(loader)
    if urdf is None:
        return RobotEntry(
            name, EXAMPLE_ROBOT_DATA, 0, 0, (), False,
            "no URDF file (an SDF model, or its files are missing); fbl_pin loads URDF",
        )  # fmt: skip
    try:
        model = example_robot_model(name, urdf)
    except InvalidRobot as error:
        return RobotEntry(name, EXAMPLE_ROBOT_DATA, 0, 0, (), False, str(error))
    try:
        _check_example_robot(model, name, urdf, MAX_JOINTS)
    except InvalidRobot as error:
        return _entry(name, EXAMPLE_ROBOT_DATA, model, str(error))
    return _entry(name, EXAMPLE_ROBOT_DATA, model, None, urdf)


def _entry(
    name: str, origin: str, model: pin.Model, problem: str | None, urdf: Path | None = None
) -> RobotEntry:
    kinds = Counter(_joint_kind(model.joints[i].shortname()) for i in range(1, model.njoints))
    notes = []
    if name in DESK_MOUNTED_ARMS:
        notes.append("built fixed to the world (example-robot-data adds a free-flyer)")
    if urdf is not None and problem is None:
        text = urdf.read_text(encoding="utf-8", errors="replace")
        mimics = text.count("<mimic")
        if mimics:
            notes.append(f"{mimics} <mimic> joint(s) kept independent and actuated")
        locked = massless_joints(model)
        if locked:
            notes.append(f"{len(locked)} joint(s) that move no mass locked")
    return RobotEntry(
        name=name,
        origin=origin,
        nq=int(model.nv),
        configuration_size=int(model.nq),
        joint_types=tuple(kinds.most_common()),
        supported=problem is None,
        reason=problem if problem is not None else "; ".join(notes),
    )


def _joint_kind(shortname: str) -> str:
    """The URDF-like type of a Pinocchio joint model (its shortname if none)."""
    return JOINT_TYPES.get(shortname) or FLOATING_BASE_JOINTS.get(shortname) or shortname


__all__ = ["BUILTIN", "EXAMPLE_ROBOT_DATA", "RobotEntry", "describe_robot", "robot_catalogue"]
