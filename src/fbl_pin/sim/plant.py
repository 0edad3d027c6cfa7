"""The plant interface: the true arm a controller drives, whatever engine integrates it.

A :class:`Plant` holds the arm's state and advances it by one sample period under a torque
held over the period (zero-order hold) or, where the engine allows it, under a torque the
loop evaluates at every integrator stage. Parameter changes (masses, a payload, any edit of
the inertias) reach it as a :class:`~fbl_pin.Robot` with the same kinematics, from the run's
events. The loop (:func:`fbl_pin.simulate`) never knows which engine it drives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .._validation import check_positive
from ..exceptions import InvalidArgument
from ..robot import Robot

#: A torque evaluated inside a sample period: ``stage_torque(t, q, v) -> tau`` at time
#: ``t`` [s] and state ``(q, v)`` [rad, rad/s], in [N m].
StageTorque = Callable[[float, NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]


class Plant(ABC):
    """The true arm: its state, one sample period of integration, its parameter changes.

    Parameters
    ----------
    robot : Robot
        The arm the plant is built from: its joints, its nominal inertias (restored by
        :meth:`reset`) and its effort limits.
    dt : float
        Sample period [s]: :meth:`advance` integrates over one.
    substeps : int
        Integrator steps per sample period.

    Attributes
    ----------
    engine : str
        Name of the engine (``"pinocchio"``, ``"mujoco"``), stored in the run's results.
    integrators : tuple of str
        Integration methods the engine offers; the first is the default.
    supports_stage_torque : bool
        Whether :meth:`advance` can evaluate the torque at every integrator stage
        (``evaluation="continuous"`` in :func:`fbl_pin.simulate`).
    integrator : str
        The integration method of this plant.
    """

    engine: ClassVar[str] = "plant"
    integrators: ClassVar[tuple[str, ...]] = ("rk4",)
    supports_stage_torque: ClassVar[bool] = False

    def __init__(self, robot: Robot, *, dt: float = 1e-3, substeps: int = 1):
        if not isinstance(robot, Robot):
            raise InvalidArgument(f"robot must be a fbl_pin.Robot; got {type(robot).__name__}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InvalidArgument(f"substeps must be a positive integer; got {substeps!r}")
        self.robot = robot
        self.dt = check_positive("dt", dt)
        self.substeps = substeps
        self.integrator = self.integrators[0]
        self._samples = 0

    @property
    def name(self) -> str:
        """Name of the arm."""
        return self.robot.name

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self.robot.nq

    @property
    def time(self) -> float:
        """Time since :meth:`reset` [s]: the number of periods advanced times ``dt``."""
        return self._samples * self.dt

    @property
    @abstractmethod
    def q(self) -> NDArray[np.float64]:
        """Joint positions now [rad or m] (the loop copies them; do not keep the array)."""

    @property
    @abstractmethod
    def v(self) -> NDArray[np.float64]:
        """Joint velocities now [rad/s or m/s]."""

    def reset(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Start a run: the nominal inertias of ``robot``, state ``(q, v)``, time 0.

        Parameters
        ----------
        q, v : numpy.ndarray, shape (nq,)
            Initial joint positions [rad] and velocities [rad/s] (checked by the loop).
        """
        self._samples = 0
        self.set_inertias(self.robot)
        self._set_state(q, v)

    @abstractmethod
    def advance(
        self, torque: NDArray[np.float64], stage_torque: StageTorque | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Integrate over one sample period, from :attr:`time` to :attr:`time` + ``dt``.

        Parameters
        ----------
        torque : numpy.ndarray, shape (nq,)
            Joint torque [N m] held over the period; with ``stage_torque``, the torque of
            the period's first integrator stage only.
        stage_torque : callable, optional
            ``stage_torque(t, q, v)``: the torque at every later integrator stage
            (continuous evaluation). Needs :attr:`supports_stage_torque`.

        Returns
        -------
        (q, v) : tuple of numpy.ndarray
            The state at the end of the period [rad, rad/s] (:attr:`q`, :attr:`v`).

        Raises
        ------
        SimulationDiverged
            If the engine's integrator fails (the error carries the time and state).

        Notes
        -----
        Implementations add one to the sample count behind :attr:`time`.
        """

    @abstractmethod
    def _set_state(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Set the state without touching the parameters."""

    @abstractmethod
    def set_inertias(self, robot: Robot) -> None:
        """From now on, integrate with the inertial parameters of ``robot``.

        Parameters
        ----------
        robot : Robot
            The same arm with edited inertias (:meth:`Robot.with_masses`,
            :meth:`Robot.with_payload`, ...); checked by :meth:`check_change`.
        """

    def check_change(self, robot: Robot) -> None:
        """Refuse, before a run starts, a parameter change this plant cannot apply.

        The default accepts any ``robot`` with the same kinematics as ``robot``.

        Raises
        ------
        InvalidArgument
            If ``robot`` changes more than the inertias.
        """
        if robot.nq != self.nq:
            raise InvalidArgument(
                f"a plant change to {robot.name!r} ({robot.nq} joints) cannot apply to the "
                f"{self.engine} plant of {self.name!r} ({self.nq} joints)"
            )
        if robot.kinematic_signature() != self.robot.kinematic_signature():
            raise InvalidArgument(
                f"a plant change to {robot.name!r} alters the kinematics of {self.name!r}; the "
                f"{self.engine} plant applies changes of the inertial parameters only"
            )

    def check_run(self, *, integrator: str, continuous: bool) -> None:
        """Refuse, before a run starts, an integrator or an evaluation this plant lacks.

        Raises
        ------
        InvalidArgument
            If ``integrator`` is not ``integrator``, or ``continuous`` is asked of a
            plant without :attr:`supports_stage_torque`.
        """
        if integrator != self.integrator:
            choice = (
                f"build the plant with integrator={integrator!r}"
                if integrator in self.integrators
                else f"it offers {', '.join(map(repr, self.integrators))} only"
            )
            raise InvalidArgument(
                f"the {self.engine} plant integrates with {self.integrator!r}, not "
                f"{integrator!r}: {choice}"
            )
        if continuous and not self.supports_stage_torque:
            raise InvalidArgument(
                f"the {self.engine} plant holds the torque over each sample; it cannot "
                "evaluate the controller at every integrator stage: use evaluation='sampled'"
            )

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(robot={self.name!r}, dt={self.dt}, "
            f"substeps={self.substeps}, integrator={self.integrator!r})"
        )
