"""Reference trajectories with analytic derivatives.

A trajectory maps time to a :class:`Reference`: desired position, velocity and acceleration
of the controlled output (joint angles for joint-space control, a Cartesian point for
task-space control). Rest-to-rest profiles hold their goal after the end.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import check_positive, check_vector
from .exceptions import InvalidArgument


class Reference(NamedTuple):
    """Desired output and its first two time derivatives.

    Each field has shape ``(dimension,)`` for a scalar time, ``(N, dimension)`` for ``N``
    times. Units follow the output: [rad], [rad/s], [rad/s²] for joints, [m], [m/s],
    [m/s²] for a Cartesian point.
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]


class Trajectory(ABC):
    """A reference signal of fixed dimension with analytic derivatives."""

    #: Number of components of the output.
    dimension: int
    #: Natural length of the motion [s] (the end of a rest-to-rest move).
    duration: float

    @abstractmethod
    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        """Evaluate at a 1-D array of times; fields have shape ``(N, dimension)``."""

    def sample(self, t: float | ArrayLike) -> Reference:
        """Desired position, velocity and acceleration at time(s) ``t`` [s].

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time(s) [s]; times before 0 give the start, times after :attr:`duration` the goal
            of rest-to-rest profiles.
        """
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise InvalidArgument(f"t must be finite; got {times}")
        if times.ndim == 0:
            reference = self._evaluate(times.reshape(1))
            return Reference(*(field[0] for field in reference))
        if times.ndim != 1:
            raise InvalidArgument(f"t must be a scalar or 1-D array; got shape {times.shape}")
        return self._evaluate(times)


class _RestToRest(Trajectory):
    """Polynomial move from ``start`` to ``goal`` in ``duration`` seconds, then hold."""

    def __init__(self, start: ArrayLike, goal: ArrayLike, duration: float):
        self.start = check_vector("start", start)
        self.goal = check_vector("goal", goal, self.start.shape[0])
        self.duration = check_positive("duration", duration)
        self.dimension = self.start.shape[0]

    @staticmethod
    @abstractmethod
    def _profile(s: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """Normalised profile σ(s) and its derivatives dσ/ds, d²σ/ds² for s in [0, 1]."""

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        s = np.clip(t / self.duration, 0.0, 1.0)
        sigma, dsigma, ddsigma = self._profile(s)
        moving = (t > 0.0) & (t < self.duration)
        dsigma = np.where(moving, dsigma, 0.0) / self.duration
        ddsigma = np.where(moving, ddsigma, 0.0) / self.duration**2
        delta = self.goal - self.start
        return Reference(
            self.start + np.outer(sigma, delta),
            np.outer(dsigma, delta),
            np.outer(ddsigma, delta),
        )


class Quintic(_RestToRest):
    """Quintic rest-to-rest move, zero velocity and acceleration at both ends.

    q_d(t) = q₀ + (q_f − q₀)(10 s³ − 15 s⁴ + 6 s⁵), s = t / t_f: thesis eq. (5.1)
    generalised to any start (the thesis has q₀ = 0), goal, duration and dimension.

    Parameters
    ----------
    start, goal : array_like, shape (n,)
        Start and goal positions [rad] (or [m] for a Cartesian straight line).
    duration : float
        Move time t_f [s].

    Examples
    --------
    The thesis's move, 0 → 1 rad in 2 s: at rest at both ends; at mid-time halfway, at
    the peak velocity 30 s²(1 − s)² (q_f − q₀) / t_f = 30 / 16 / 2 = 0.9375 rad/s:

    >>> from fbl_pin import Quintic
    >>> move = Quintic([0, 0], [1, 1], 2.0)
    >>> move.sample(0.0).position, move.sample(0.0).velocity
    (array([0., 0.]), array([0., 0.]))
    >>> move.sample(2.0).position, move.sample(2.0).acceleration
    (array([1., 1.]), array([0., 0.]))
    >>> move.sample(1.0).position, move.sample(1.0).velocity
    (array([0.5, 0.5]), array([0.9375, 0.9375]))
    """

    @staticmethod
    def _profile(s: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        return (
            s**3 * (10.0 - 15.0 * s + 6.0 * s**2),
            30.0 * s**2 * (1.0 - s) ** 2,
            60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
        )


class Cubic(_RestToRest):
    """Cubic rest-to-rest move: q₀ + (q_f − q₀)(3 s² − 2 s³), zero end velocities.

    Parameters
    ----------
    start, goal : array_like, shape (n,)
        Start and goal positions [rad].
    duration : float
        Move time [s].
    """

    @staticmethod
    def _profile(s: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        return s**2 * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s), 6.0 - 12.0 * s


class Sinusoid(Trajectory):
    """Sinusoid per component: offset + amplitude · sin(2π f t + phase).

    Parameters
    ----------
    offset, amplitude : array_like, shape (n,)
        Centre and amplitude [rad].
    frequency : array_like, shape (n,) or float
        Frequency [Hz], non-negative.
    phase : array_like, shape (n,) or float
        Phase [rad].
    duration : float
        Nominal length of the run [s].
    """

    def __init__(
        self,
        offset: ArrayLike,
        amplitude: ArrayLike,
        frequency: ArrayLike,
        phase: ArrayLike = 0.0,
        duration: float = 2.0,
    ):
        self.offset = check_vector("offset", offset)
        self.dimension = self.offset.shape[0]
        self.amplitude = check_vector("amplitude", amplitude, self.dimension)
        self.frequency = check_vector("frequency", frequency, self.dimension)
        if np.any(self.frequency < 0.0):
            raise InvalidArgument(f"frequency must be non-negative; got {self.frequency}")
        self.phase = check_vector("phase", phase, self.dimension)
        self.duration = check_positive("duration", duration)

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        omega = 2.0 * np.pi * self.frequency
        angle = np.outer(t, omega) + self.phase
        sine, cosine = np.sin(angle), np.cos(angle)
        return Reference(
            self.offset + self.amplitude * sine,
            self.amplitude * omega * cosine,
            -self.amplitude * omega**2 * sine,
        )


class Circle(Trajectory):
    """A point moving on a circle at constant angular rate (for task-space control).

    p(t) = centre + r (cos θ(t) u + sin θ(t) w), θ(t) = θ₀ + 2π t / period.

    Parameters
    ----------
    centre : array_like, shape (n,)
        Centre [m].
    radius : float
        Radius [m].
    period : float
        Time of one revolution [s].
    axes : tuple of array_like, optional
        Orthonormal in-plane directions (u, w); the first two coordinate axes by default.
    start_angle : float
        θ₀ [rad].
    duration : float, optional
        Nominal length of the run [s]; one period by default.
    """

    def __init__(
        self,
        centre: ArrayLike,
        radius: float,
        period: float,
        axes: tuple[ArrayLike, ArrayLike] | None = None,
        start_angle: float = 0.0,
        duration: float | None = None,
    ):
        self.centre = check_vector("centre", centre)
        self.dimension = self.centre.shape[0]
        if self.dimension < 2:
            raise InvalidArgument("centre must have at least 2 components for a circle")
        self.radius = check_positive("radius", radius)
        self.period = check_positive("period", period)
        identity = np.eye(self.dimension)
        u, w = axes if axes is not None else (identity[0], identity[1])
        self.u = check_vector("axes[0]", u, self.dimension)
        self.w = check_vector("axes[1]", w, self.dimension)
        gram = np.array([[self.u @ self.u, self.u @ self.w], [self.w @ self.u, self.w @ self.w]])
        if not np.allclose(gram, np.eye(2), atol=1e-9):
            raise InvalidArgument("axes must be two orthonormal vectors")
        self.start_angle = float(check_vector("start_angle", [start_angle], 1)[0])
        self.duration = self.period if duration is None else check_positive("duration", duration)

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        rate = 2.0 * np.pi / self.period
        angle = self.start_angle + rate * t
        cosine, sine = np.cos(angle)[:, None], np.sin(angle)[:, None]
        radial = cosine * self.u + sine * self.w
        tangent = -sine * self.u + cosine * self.w
        return Reference(
            self.centre + self.radius * radial,
            self.radius * rate * tangent,
            -self.radius * rate**2 * radial,
        )
