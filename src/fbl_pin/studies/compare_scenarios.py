"""The comparison study's scenarios: an arm, a reference, what changes, which plants.

:data:`SCENARIOS` lists them in the order of the comparison's table
(:func:`fbl_pin.studies.compare.compare`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..learning import back_and_forth
from ..robot import Robot
from ..sim import Event, MassChange, PlantChange
from ..trajectory import Quintic, Trajectory
from .thesis import THESIS_CHANGED_MASSES

#: The plants a scenario can run on.
PLANT_NAMES = ("pinocchio", "mujoco")


@dataclass(frozen=True)
class Scenario:
    """One test case of the comparison: an arm, a reference, what changes, which plants.

    Attributes
    ----------
    name : str
        Identifier (lower case, digits and ``-``: also the figure's file name).
    description : str
        One line for the table and the figures.
    robot : str
        The arm (:func:`~fbl_pin.load_robot`).
    trajectory : callable
        ``trajectory(robot) -> Trajectory``: the reference.
    events : callable
        ``events(robot) -> tuple of Event``: the changes of the plant during the run.
    true_robot : callable
        ``true_robot(robot) -> Robot``: the arm after the change (the retraining target).
    change : str
        What ``true_robot`` changes (``"masses 2.5/1 kg"``): scenarios with the same
        change share their retrained networks.
    drive : tuple of str
        Drive effects of the MuJoCo plant (``"friction"``, ``"armature"``, ``"encoder"``,
        ``"delay"``; see :func:`~fbl_pin.sim.unmodelled_plant`); empty for none.
    plants : tuple of str
        The plants the scenario runs on (among :data:`PLANT_NAMES`).
    """

    name: str
    description: str
    robot: str
    trajectory: Callable[[Robot], Trajectory]
    events: Callable[[Robot], tuple[Event, ...]] = lambda robot: ()
    true_robot: Callable[[Robot], Robot] = lambda robot: robot
    change: str = "none"
    drive: tuple[str, ...] = ()
    plants: tuple[str, ...] = PLANT_NAMES


def _thesis_move(robot: Robot) -> Trajectory:
    return Quintic(np.zeros(robot.nq), np.ones(robot.nq), 2.0)


def _thesis_change(at: float) -> Callable[[Robot], tuple[Event, ...]]:
    return lambda robot: (MassChange(at, THESIS_CHANGED_MASSES),)


def _thesis_changed(robot: Robot) -> Robot:
    return robot.with_masses(THESIS_CHANGED_MASSES)


def _back_and_forth(robot: Robot) -> Trajectory:
    # the thesis move there and back, twice: 4 moves of 2 s
    return back_and_forth(np.zeros(robot.nq), np.ones(robot.nq), 2.0, 4)


#: Payload the UR5 picks up [kg], and when [s].
PAYLOAD_MASS, PAYLOAD_TIME = 1.0, 1.0


def _payload(robot: Robot) -> Robot:
    return robot.with_payload(PAYLOAD_MASS, robot.frame_names()[-1])


def _payload_event(robot: Robot) -> tuple[Event, ...]:
    return (PlantChange(PAYLOAD_TIME, _payload(robot)),)


#: The scenarios, by name, in the order of the table.
SCENARIOS: dict[str, Scenario] = {
    scenario.name: scenario
    for scenario in (
        Scenario(
            "mass-change-0",
            "two-link, thesis quintic, masses 2/3 -> 2.5/1 kg from t = 0",
            "two_link",
            _thesis_move,
            _thesis_change(0.0),
            _thesis_changed,
            "masses 2.5/1 kg",
        ),
        Scenario(
            "mass-change-1s",
            "two-link, thesis quintic, masses 2/3 -> 2.5/1 kg at t = 1 s",
            "two_link",
            _thesis_move,
            _thesis_change(1.0),
            _thesis_changed,
            "masses 2.5/1 kg",
        ),
        Scenario(
            "payload-ur5",
            f"UR5, quintic 0 -> 1 rad in 2 s, {PAYLOAD_MASS:g} kg payload at the tool "
            f"from t = {PAYLOAD_TIME:g} s",
            "ur5",
            _thesis_move,
            _payload_event,
            _payload,
            f"{PAYLOAD_MASS:g} kg payload at the tool",
        ),
        Scenario(
            "back-and-forth",
            "two-link, 8 s: the thesis move there and back twice, masses 2.5/1 kg from t = 0",
            "two_link",
            _back_and_forth,
            _thesis_change(0.0),
            _thesis_changed,
            "masses 2.5/1 kg",
        ),
        Scenario(
            "drive-friction",
            "two-link, thesis quintic, MuJoCo with geared drives: viscous + Coulomb "
            "friction, rotor inertia",
            "two_link",
            _thesis_move,
            drive=("friction", "armature"),
            plants=("mujoco",),
        ),
        Scenario(
            "drive-full",
            "two-link, thesis quintic, MuJoCo with geared drives: friction, rotor inertia, "
            "encoder quantisation, one-sample delay",
            "two_link",
            _thesis_move,
            drive=("friction", "armature", "encoder", "delay"),
            plants=("mujoco",),
        ),
    )
}
