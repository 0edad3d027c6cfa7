"""Exceptions raised by fbl_pin.

Every error the library raises derives from :class:`FblError`, so that a caller can catch
the library's errors apart from everything else. Each class also derives from the built-in
exception a Python programmer would expect (``ValueError`` for bad arguments,
``FileNotFoundError`` for a missing file, ...). Errors coming from Pinocchio, CasADi or the
system compiler are re-raised as one of these, chained with ``from``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class FblError(Exception):
    """Base class of every error raised by fbl_pin."""


class InvalidArgument(FblError, ValueError):
    """An argument has the wrong type, shape, sign or value."""


class RobotNotFound(FblError, FileNotFoundError):
    """A robot name or URDF path does not resolve to a robot description."""


class InvalidRobot(FblError, ValueError):
    """A robot description is malformed or cannot be controlled by fbl_pin."""


class TrainingDiverged(FblError, ArithmeticError):
    """A network's training produced non-finite weights or losses (lower the learning rate)."""


class SimulationDiverged(FblError, ArithmeticError):
    """The simulated state became non-finite or left the admissible range.

    Attributes
    ----------
    time : float
        Time at which the divergence was detected [s].
    q : numpy.ndarray
        Joint positions at that time [rad or m].
    v : numpy.ndarray
        Joint velocities at that time [rad/s or m/s].
    """

    def __init__(self, message: str, time: float, q: NDArray[np.float64], v: NDArray[np.float64]):
        super().__init__(message)
        self.time = time
        self.q = q
        self.v = v


class SingularDecoupling(FblError, ArithmeticError):
    """The decoupling matrix of feedback linearization is singular or ill-conditioned.

    Attributes
    ----------
    state : numpy.ndarray
        State ``x = [q; v]`` at which the matrix was evaluated.
    condition_number : float
        2-norm condition number of the decoupling matrix (``inf`` if exactly singular).
    """

    def __init__(self, message: str, state: NDArray[np.float64], condition_number: float):
        super().__init__(message)
        self.state = state
        self.condition_number = condition_number


class KernelError(FblError, RuntimeError):
    """The compiled symbolic-dynamics kernel could not be built, loaded or run."""


class CompilationError(FblError, RuntimeError):
    """The system C compiler is missing or failed; the message carries its output."""


class NetworkNotFound(FblError, FileNotFoundError):
    """A saved neural network file does not exist."""


class NetworkMismatch(FblError, ValueError):
    """A saved neural network does not fit the robot or controller it is used with."""


class SchedulerUnreachable(FblError, ConnectionError):
    """The Dask scheduler at the given address does not answer (a sweep's cluster)."""


class MissingDependency(FblError, ImportError):
    """An optional package a feature needs is not installed; the message says what to install."""
