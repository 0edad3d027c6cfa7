"""Computation delay: the torque computed at one sample reaches the arm samples later.

A digital controller reads the sensors at ``t_k``, computes, and writes the torque; if the
computation takes (up to) one sample period, the drive applies the torque computed from the
measurements of ``t_k`` over ``[t_{k+1}, t_{k+2})``, the usual one-sample delay of a real
controller that outputs at the next clock tick. :func:`fbl_pin.simulate` alone applies it
over ``[t_k, t_{k+1})`` (no computation time). This wrapper, for any plant, delays every
commanded torque by a whole number of samples.
"""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...exceptions import InvalidArgument
from ..plant import Plant
from .wrapper import PlantWrapper


class ComputationDelay(PlantWrapper):
    """The plant driven by torques that arrive ``samples`` sample periods late.

    Parameters
    ----------
    plant : Plant
        The arm (any engine, or another wrapper).
    samples : int
        Delay in sample periods, ≥ 1 (one: the computation takes one period).

    Notes
    -----
    Before the first command arrives (the first ``samples`` periods of a run), the drive
    applies the first command of the run: the arm is taken to have been held at its
    initial state by that torque before the run. The results record the *commanded*
    torques; the torque the arm received is the same history shifted by ``samples`` rows.
    """

    suffix: ClassVar[str] = "delay"

    def __init__(self, plant: Plant, samples: int = 1):
        super().__init__(plant)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise InvalidArgument(
                f"samples must be a positive integer (sample periods of delay); got {samples!r}"
            )
        self.delay = samples
        self._queue: deque[NDArray[np.float64]] = deque()

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions now [rad], as the inner plant measures them."""
        return self.inner.q

    @property
    def v(self) -> NDArray[np.float64]:
        """Joint velocities now [rad/s], as the inner plant measures them."""
        return self.inner.v

    def _start(self) -> None:
        self._queue.clear()

    def _applied(self, torque: NDArray[np.float64]) -> NDArray[np.float64]:
        queue = self._queue
        command = torque.copy()  # the controller may reuse its output buffer
        if not queue:  # the run's first command also held the arm before the run
            queue.extend(command for _ in range(self.delay))
        queue.append(command)
        return queue.popleft()


def command_delay(plant: Plant) -> int:
    """Sample periods between a commanded torque and the arm, through ``plant``'s wrappers.

    The sum of the :class:`ComputationDelay` wrappers' delays (0 for a bare plant): the
    commanded torque of row ``k`` of a run drives the arm over ``[t_{k+d}, t_{k+d+1})``.

    Raises
    ------
    InvalidArgument
        If ``plant`` is not a :class:`~fbl_pin.Plant` (a Robot has no delay to ask for).
    """
    if not isinstance(plant, Plant):
        raise InvalidArgument(
            f"plant must be a fbl_pin.Plant (e.g. fbl_pin.ComputationDelay(...)); got "
            f"{type(plant).__name__}"
        )
    delay = 0
    while isinstance(plant, PlantWrapper):
        if isinstance(plant, ComputationDelay):
            delay += plant.delay
        plant = plant.inner
    return delay
