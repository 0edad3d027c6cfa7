"""Trajectories: thesis eq. (5.1), analytic derivatives, holding after the end."""

from __future__ import annotations

import numpy as np
import pytest

from fbl_pin import Circle, Cubic, InvalidArgument, Quintic, Sinusoid


def central_difference(trajectory, t: np.ndarray, h: float = 1e-5):
    forward, backward = trajectory.sample(t + h), trajectory.sample(t - h)
    return (
        (forward.position - backward.position) / (2 * h),
        (forward.velocity - backward.velocity) / (2 * h),
    )


def test_quintic_is_thesis_equation_5_1():
    qf, tf = 1.0, 2.0
    t = np.linspace(0, tf, 101)
    thesis = (10 * qf / tf**3 - 15 * qf / tf**4 * t + 6 * qf / tf**5 * t**2) * t**3
    reference = Quintic([0.0, 0.0], [qf, qf], tf).sample(t)
    np.testing.assert_allclose(reference.position, np.column_stack([thesis, thesis]), atol=1e-15)


@pytest.mark.parametrize(
    "trajectory",
    [
        Quintic([0.2, -1.0, 0.5], [1.0, 0.5, -0.5], 1.7),
        Cubic([0.0, 1.0], [1.0, -1.0], 2.0),
        Sinusoid([0.1, 0.2], [0.5, 0.3], [0.5, 1.2], [0.0, 0.4]),
        Circle([1.5, 1.0], 0.3, 2.0),
    ],
)
def test_derivatives_match_finite_differences(trajectory):
    # Central differences with h = 1e-5 are accurate to O(h^2 · third derivative) ~ 1e-8.
    t = np.linspace(0.05, trajectory.duration - 0.05, 40)
    velocity, acceleration = central_difference(trajectory, t)
    reference = trajectory.sample(t)
    np.testing.assert_allclose(reference.velocity, velocity, atol=1e-7)
    np.testing.assert_allclose(reference.acceleration, acceleration, atol=1e-6)


def test_rest_to_rest_boundaries_and_hold():
    for profile in (Quintic, Cubic):
        trajectory = profile([0.2, -0.3], [1.0, 0.7], 2.0)
        start, end, after, before = (trajectory.sample(t) for t in (0.0, 2.0, 3.5, -1.0))
        np.testing.assert_allclose(start.position, [0.2, -0.3], atol=1e-15)
        np.testing.assert_allclose(end.position, [1.0, 0.7], atol=1e-15)
        np.testing.assert_allclose(after.position, [1.0, 0.7], atol=1e-15)
        np.testing.assert_allclose(before.position, [0.2, -0.3], atol=1e-15)
        for ref in (start, end, after, before):
            np.testing.assert_allclose(ref.velocity, 0.0, atol=1e-15)
        np.testing.assert_allclose(after.acceleration, 0.0, atol=1e-15)
    quintic = Quintic([0.0], [1.0], 2.0)
    np.testing.assert_allclose(quintic.sample(0.0).acceleration, 0.0, atol=1e-15)
    np.testing.assert_allclose(quintic.sample(2.0).acceleration, 0.0, atol=1e-15)
    # Peak velocity of the quintic: 15/8 · (q_f − q_0)/t_f at mid-move.
    np.testing.assert_allclose(quintic.sample(1.0).velocity, [15 / 16], rtol=1e-14)


def test_circle_stays_on_circle():
    circle = Circle([1.5, 0.5], 0.4, 2.0)
    position = circle.sample(np.linspace(0, 2, 50)).position
    np.testing.assert_allclose(np.linalg.norm(position - [1.5, 0.5], axis=1), 0.4, atol=1e-14)


def test_bad_trajectories():
    with pytest.raises(InvalidArgument, match="goal has the wrong size; expected 2 instead of 3"):
        Quintic([0, 0], [1, 1, 1], 2.0)
    with pytest.raises(InvalidArgument, match="duration must be positive"):
        Quintic([0], [1], 0.0)
    with pytest.raises(InvalidArgument, match="duration must be positive"):
        Cubic([0], [1], -2.0)
    with pytest.raises(InvalidArgument, match="start must be finite"):
        Quintic([np.nan], [1], 1.0)
    with pytest.raises(InvalidArgument, match="frequency must be non-negative"):
        Sinusoid([0], [1], [-1])
    with pytest.raises(InvalidArgument, match="t must be finite"):
        Quintic([0], [1], 1.0).sample(np.inf)
    with pytest.raises(InvalidArgument, match="orthonormal"):
        Circle([0, 0], 1.0, 1.0, axes=([1, 0], [1, 1]))
