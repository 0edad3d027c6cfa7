"""A plant seen through something that stands between it and the controller.

A :class:`PlantWrapper` is itself a :class:`~fbl_pin.Plant` that drives another one (of any
engine) and changes what the controller measures (an encoder's quantisation) or when the
commanded torque reaches the arm (a computation delay). Wrappers compose:
``ComputationDelay(QuantisedEncoder(MuJoCoPlant(robot)))``.

What a run records
------------------
The loop records the state the plant returns, which through a wrapper is what the
controller *measured*. The wrapper also keeps the true state of the arm at every sample of
its last run (:meth:`PlantWrapper.true_states`, two vectors of ``nq`` floats per sample),
so that a study can report the true tracking error beside the measured one.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...exceptions import InvalidArgument
from ...robot import Robot
from ..plant import Plant, StageTorque


class PlantWrapper(Plant):
    """Base of the wrappers: delegates the physics to ``plant``, records the true state.

    Parameters
    ----------
    plant : Plant
        The plant that integrates the arm (Pinocchio's, MuJoCo's or another wrapper); it
        carries the sample period, substeps and integrator.

    Attributes
    ----------
    inner : Plant
        The wrapped plant.
    engine : str
        The inner engine's name followed by the wrapper's (``"mujoco+encoder"``), stored
        in the run's results.
    """

    #: Name of what the wrapper adds, appended to the inner engine's name.
    suffix: ClassVar[str] = "wrapper"
    #: A wrapper holds the torque over each sample: the controller is evaluated once per
    #: sample, as on the real arm whose measurement or delay the wrapper models.
    supports_stage_torque: ClassVar[bool] = False

    def __init__(self, plant: Plant):
        if not isinstance(plant, Plant):
            raise InvalidArgument(
                f"plant must be a fbl_pin.Plant (e.g. fbl_pin.MuJoCoPlant(robot)); got "
                f"{type(plant).__name__}"
            )
        super().__init__(plant.robot, dt=plant.dt, substeps=plant.substeps)
        self.inner = plant
        self.integrator = plant.integrator
        # Plant.engine is a class constant; a wrapper's depends on the plant it wraps.
        vars(self)["engine"] = f"{plant.engine}+{self.suffix}"
        # the innermost wrapper records the true states; the outer ones ask it
        self._records = not isinstance(plant, PlantWrapper)
        self._true_q: list[NDArray[np.float64]] = []
        self._true_v: list[NDArray[np.float64]] = []

    @property
    def true_q(self) -> NDArray[np.float64]:
        """The arm's true joint positions now [rad] (not what the controller measures)."""
        inner = self.inner
        return inner.true_q if isinstance(inner, PlantWrapper) else inner.q.copy()

    @property
    def true_v(self) -> NDArray[np.float64]:
        """The arm's true joint velocities now [rad/s]."""
        inner = self.inner
        return inner.true_v if isinstance(inner, PlantWrapper) else inner.v.copy()

    def true_states(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True positions [rad] and velocities [rad/s] at every sample of the last run.

        Returns
        -------
        q, v : numpy.ndarray, shape (samples + 1, nq)
            Row ``k`` is the state at ``t_k``, the row the run's results record as measured.

        Raises
        ------
        InvalidArgument
            If the plant has not been run (reset) yet.
        """
        if isinstance(self.inner, PlantWrapper):
            return self.inner.true_states()
        if not self._true_q:
            raise InvalidArgument(
                f"the {self.engine} plant has not run yet: simulate with it first"
            )
        return np.array(self._true_q), np.array(self._true_v)

    def reset(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        """Reset the inner plant to ``(q, v)`` and the wrapper's own state."""
        self._samples = 0
        self.inner.reset(q, v)
        self._start()
        if self._records:
            self._true_q, self._true_v = [self.inner.q.copy()], [self.inner.v.copy()]

    def _set_state(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        self.inner._set_state(q, v)  # only reached through Plant.reset, which is overridden

    def set_inertias(self, robot: Robot) -> None:
        """Pass the parameter change on to the inner plant."""
        self.inner.set_inertias(robot)

    def check_change(self, robot: Robot) -> None:
        """Refuse what the inner plant refuses."""
        self.inner.check_change(robot)

    def check_run(self, *, integrator: str, continuous: bool) -> None:
        """Refuse continuous evaluation, and what the inner plant refuses.

        Raises
        ------
        InvalidArgument
            If ``continuous`` (a wrapper models a sampled controller), or the inner plant
            lacks ``integrator``.
        """
        if continuous:
            raise InvalidArgument(
                f"the {self.engine} plant models what happens between a sampled controller "
                "and the arm; it cannot evaluate the controller at every integrator stage: "
                "use evaluation='sampled'"
            )
        self.inner.check_run(integrator=integrator, continuous=False)

    def advance(
        self, torque: NDArray[np.float64], stage_torque: StageTorque | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One sample period of the inner plant under ``_applied`` (``torque``).

        Returns
        -------
        (q, v) : tuple of numpy.ndarray
            What the controller measures at the end of the period (:attr:`q`, :attr:`v`).
        """
        if stage_torque is not None:
            raise InvalidArgument(f"the {self.engine} plant holds the torque over each sample")
        self.inner.advance(self._applied(torque))
        self._samples += 1
        self._measure()
        if self._records:
            self._true_q.append(self.inner.q.copy())
            self._true_v.append(self.inner.v.copy())
        return self.q, self.v

    def _applied(self, torque: NDArray[np.float64]) -> NDArray[np.float64]:
        """The torque the inner plant receives when ``torque`` is commanded [N m]."""
        return torque

    @abstractmethod
    def _start(self) -> None:
        """Start the wrapper's own state after the inner plant was reset."""

    def _measure(self) -> None:
        """Update the measurement after the inner plant advanced one period."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.inner!r})"
