"""Task-space references: orientations from rotation matrices, poses, rest-to-rest circles.

The task-space laws (:mod:`fbl_pin.controllers.task_space`) carry an orientation as its
rotation vector r = log3(R) [rad] with the ordinary derivatives ṙ [rad/s], r̈ [rad/s²];
a pose as [p; r] (6). The classes here build such references from rotation matrices,
which are checked to be rotations (:func:`fbl_pin.rotations.check_rotation`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import check_positive, check_vector
from .exceptions import InvalidArgument
from .rotations import check_rotation, rotation_vector
from .trajectory import Quintic, Reference, Trajectory


class OrientationTrajectory(Trajectory):
    """A rest-to-rest rotation from ``start`` to ``goal`` (rotation matrices).

    The rotation vector moves on a quintic, r(t) = r₀ + (r_f − r₀) σ(t / t_f) with
    r = log3(R), so R(t) = exp3(r(t)) goes from R₀ to R_f with zero angular velocity and
    acceleration at both ends (not along the geodesic unless r₀ and r_f are parallel).

    Parameters
    ----------
    start, goal : array_like, shape (3, 3)
        World rotations of the frame at the start and the end; each must be a rotation
        (orthonormal, det +1) whose angle is below π, so that its rotation vector is
        unique.
    duration : float
        Move time t_f [s].

    Raises
    ------
    InvalidArgument
        If ``start`` or ``goal`` is not a rotation matrix or turns by π (a half turn has two
        rotation vectors), or ``duration`` is not positive.
    """

    def __init__(self, start: ArrayLike, goal: ArrayLike, duration: float):
        vectors = []
        for name, rotation in (("start", start), ("goal", goal)):
            vector = rotation_vector(rotation, name)
            if np.linalg.norm(vector) > np.pi - 1e-6:
                raise InvalidArgument(
                    f"{name} turns by π from the world axes: its rotation vector is not "
                    "unique; choose an orientation less than a half turn from the identity"
                )
            vectors.append(vector)
        self._profile = Quintic(vectors[0], vectors[1], check_positive("duration", duration))
        self.start, self.goal = check_rotation("start", start), check_rotation("goal", goal)
        self.dimension, self.duration = 3, self._profile.duration

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        return self._profile._evaluate(t)


class PoseTrajectory(Trajectory):
    """A pose reference [p; r]: a position trajectory beside an orientation trajectory.

    Parameters
    ----------
    position : Trajectory
        Of dimension 3 [m].
    orientation : OrientationTrajectory
        Of the frame's rotation.

    Raises
    ------
    InvalidArgument
        If ``position`` is not a 3-D trajectory or ``orientation`` not an
        :class:`OrientationTrajectory`.
    """

    def __init__(self, position: Trajectory, orientation: OrientationTrajectory):
        if not isinstance(position, Trajectory) or position.dimension != 3:
            raise InvalidArgument("position must be a Trajectory of dimension 3 [m]")
        if not isinstance(orientation, OrientationTrajectory):
            raise InvalidArgument(
                "orientation must be an OrientationTrajectory (built from rotation matrices)"
            )
        self.position, self.orientation = position, orientation
        self.dimension = 6
        self.duration = max(position.duration, orientation.duration)

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        p, o = self.position._evaluate(t), self.orientation._evaluate(t)
        return Reference(*(np.hstack([a, b]) for a, b in zip(p, o, strict=True)))


class RestToRestCircle(Trajectory):
    """A point going once round a circle, starting and stopping at rest.

    p(t) = centre + r (cos θ u + sin θ w), θ(t) = θ₀ + 2π σ(t / t_f), σ the quintic
    profile: zero velocity and acceleration at both ends, so that an arm at rest on the
    start point can follow it from t = 0 without a transient.

    Parameters
    ----------
    centre : array_like, shape (3,)
        Centre [m].
    radius : float
        Radius [m].
    duration : float
        Time of the revolution t_f [s].
    axes : tuple of array_like, optional
        Orthonormal in-plane directions (u, w); world x and y by default.
    start_angle : float
        θ₀ [rad]; the point starts at centre + r (cos θ₀ u + sin θ₀ w).
    """

    def __init__(
        self,
        centre: ArrayLike,
        radius: float,
        duration: float,
        axes: tuple[ArrayLike, ArrayLike] | None = None,
        start_angle: float = 0.0,
    ):
        self.centre = check_vector("centre", centre, 3)
        self.radius = check_positive("radius", radius)
        self.duration = check_positive("duration", duration)
        u, w = axes if axes is not None else (np.eye(3)[0], np.eye(3)[1])
        self.u, self.w = check_vector("axes[0]", u, 3), check_vector("axes[1]", w, 3)
        gram = np.array([[self.u @ self.u, self.u @ self.w], [self.w @ self.u, self.w @ self.w]])
        if not np.allclose(gram, np.eye(2), atol=1e-9):
            raise InvalidArgument("axes must be two orthonormal vectors")
        self.start_angle = float(check_vector("start_angle", [start_angle], 1)[0])
        start = self.start_angle
        self._angle = Quintic([start], [start + 2.0 * np.pi], self.duration)
        self.dimension = 3

    def _evaluate(self, t: NDArray[np.float64]) -> Reference:
        angle, rate, acceleration = (field[:, :1] for field in self._angle._evaluate(t))
        cosine, sine = np.cos(angle), np.sin(angle)
        radial = cosine * self.u + sine * self.w
        tangent = -sine * self.u + cosine * self.w
        return Reference(
            self.centre + self.radius * radial,
            self.radius * rate * tangent,
            self.radius * (acceleration * tangent - rate**2 * radial),
        )
