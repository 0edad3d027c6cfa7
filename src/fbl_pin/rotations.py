"""Rotations: validation of rotation matrices, and SO(3)'s exp and log on CasADi symbols.

Task-space orientation references are rotation matrices; the laws carry an orientation as
its *rotation vector* r = log3(R) [rad] (axis times angle, in the world frame), so that a
reference is three numbers with ordinary time derivatives ṙ, r̈ (see
:mod:`fbl_pin.controllers.task_space`). :func:`rotation_vector` turns a checked rotation
matrix into that vector with Pinocchio's ``log3``; :func:`exp3_sx` and :func:`log3_sx` are
the same maps on CasADi symbols (Rodrigues' formula and its inverse, with Taylor series
near the identity so that they and their derivatives stay finite there, and, for the log,
the axis taken from R + Rᵀ near a half turn, where the skew part vanishes).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .exceptions import InvalidArgument

#: Largest admissible ‖RᵀR − I‖ (max abs entry) and |det R − 1| of a rotation matrix.
ROTATION_TOLERANCE = 1e-9
#: Below this squared angle [rad²] the Taylor series replace the closed forms.
_SMALL_ANGLE_SQUARED = 1e-8


def check_rotation(name: str, value: Any) -> NDArray[np.float64]:
    """Return ``value`` as a 3 x 3 rotation matrix, or raise with what is wrong.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : array_like, shape (3, 3)
        A proper rotation: RᵀR = I and det R = +1, to :data:`ROTATION_TOLERANCE`.

    Raises
    ------
    InvalidArgument
        If ``value`` is not a finite 3 x 3 matrix, not orthonormal, or a reflection.
    """
    try:
        matrix = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgument(
            f"{name} must be a 3 x 3 rotation matrix; got {type(value).__name__}"
        ) from None
    if matrix.shape != (3, 3):
        raise InvalidArgument(f"{name} must be a 3 x 3 rotation matrix; got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise InvalidArgument(f"{name} must be a finite rotation matrix; got {matrix.tolist()}")
    deviation = float(np.abs(matrix.T @ matrix - np.eye(3)).max())
    if deviation > ROTATION_TOLERANCE:
        raise InvalidArgument(
            f"{name} is not a rotation matrix: max |RᵀR − I| = {deviation:.3g} > "
            f"{ROTATION_TOLERANCE:g}; give an orthonormal matrix (e.g. pinocchio.exp3 of a "
            "rotation vector, or the orthonormal factor of its polar decomposition)"
        )
    determinant = float(np.linalg.det(matrix))
    if determinant < 0.0:
        raise InvalidArgument(
            f"{name} is a reflection (det = {determinant:.6g}), not a rotation: flip the "
            "sign of one axis"
        )
    return matrix


def rotation_vector(rotation: Any, name: str = "rotation") -> NDArray[np.float64]:
    """The rotation vector log3(R) [rad] of a checked rotation matrix (Pinocchio's ``log3``).

    Raises
    ------
    InvalidArgument
        If ``rotation`` is not a rotation matrix (``check_rotation``).

    Examples
    --------
    A quarter turn about z is the rotation vector (0, 0, π/2):

    >>> import numpy as np
    >>> from fbl_pin import rotation_vector
    >>> quarter_turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> print(rotation_vector(quarter_turn).round(6), round(np.pi / 2, 6))
    [0.       0.       1.570796] 1.570796
    """
    return np.asarray(pin.log3(check_rotation(name, rotation)), dtype=float)


def _skew(vector: ca.SX) -> ca.SX:
    x, y, z = vector[0], vector[1], vector[2]
    return ca.vertcat(ca.horzcat(0, -z, y), ca.horzcat(z, 0, -x), ca.horzcat(-y, x, 0))


def vee(matrix: ca.SX) -> ca.SX:
    """The vector of the skew-symmetric part of a 3 x 3 matrix: vee((M − Mᵀ) / 2)."""
    half = 0.5 * (matrix - matrix.T)
    return ca.vertcat(half[2, 1], half[0, 2], half[1, 0])


def exp3_sx(r: ca.SX) -> ca.SX:
    """R = exp([r]×) on symbols (Rodrigues), r the rotation vector [rad], shape (3,)."""
    squared = ca.dot(r, r)
    small = squared < _SMALL_ANGLE_SQUARED
    angle = ca.sqrt(ca.if_else(small, 1.0, squared))
    sinc = ca.if_else(small, 1.0 - squared / 6.0 + squared**2 / 120.0, ca.sin(angle) / angle)
    versine = ca.if_else(
        small, 0.5 - squared / 24.0 + squared**2 / 720.0, (1.0 - ca.cos(angle)) / angle**2
    )
    skew = _skew(r)
    return ca.SX.eye(3) + sinc * skew + versine * ca.mtimes(skew, skew)


def log3_sx(rotation: ca.SX) -> ca.SX:
    """The rotation vector r = log3(R) [rad] on symbols, for rotation angles in [0, π].

    With s = vee(R) = sin θ · axis and c = (tr R − 1) / 2 = cos θ, θ = atan2(|s|, c):

    - θ below π/2 (c ≥ 0): r = (θ / |s|) s, with θ / |s| = 1 + |s|² / 6 when |s|² is below
      1e-8 (the series' next term, 3|s|⁴/40, is under 1e-16);
    - θ from π/2 to π (c < 0): |s| → 0 at a half turn, so the axis comes from the
      symmetric part instead, (R + Rᵀ)/2 − c I = (1 − c) · axis axisᵀ: the largest
      diagonal entry (at least 1/3 of 1 − c) gives one component, its sign that of the
      same component of s (sin θ > 0), the off-diagonal entries of its row the others;
      r = θ · axis. At θ = π exactly s carries no sign and +axis is taken (±π axis is
      the same rotation).

    The branches are ``if_else`` selections, so the expression generates plain C.
    """
    s = vee(rotation)
    cosine = 0.5 * (rotation[0, 0] + rotation[1, 1] + rotation[2, 2] - 1.0)
    squared = ca.dot(s, s)
    small = squared < _SMALL_ANGLE_SQUARED
    norm = ca.sqrt(ca.if_else(small, 1.0, squared))
    factor = ca.if_else(small, 1.0 + squared / 6.0, ca.atan2(norm, cosine) / norm)
    near_zero = factor * s
    angle = ca.atan2(ca.sqrt(squared), cosine)  # only taken for c < 0, where θ > π/2
    # near a half turn: axis axisᵀ = ((R + Rᵀ)/2 − c I) / (1 − c), 1 − c in (1, 2]
    outer = (0.5 * (rotation + rotation.T) - cosine * ca.SX.eye(3)) / (1.0 - cosine)
    candidates = []
    for pivot in range(3):
        magnitude = ca.sqrt(ca.fmax(outer[pivot, pivot], 0.0))
        component = ca.if_else(s[pivot] < 0.0, -magnitude, magnitude)
        # the guard only matters in an unselected candidate (a pivot of size >= 1/√3 is used)
        divisor = ca.if_else(s[pivot] < 0.0, -1.0, 1.0) * ca.fmax(magnitude, 1e-3)
        axis = ca.vertcat(
            *(component if j == pivot else outer[pivot, j] / divisor for j in range(3))
        )
        candidates.append(axis)
    d0, d1, d2 = outer[0, 0], outer[1, 1], outer[2, 2]
    axis = ca.if_else(
        ca.logic_and(d0 >= d1, d0 >= d2),
        candidates[0],
        ca.if_else(d1 >= d2, candidates[1], candidates[2]),
    )
    return ca.if_else(cosine < 0.0, angle * axis, near_zero)
