"""Shared offline fixtures: the thesis arm from urdf/ and arms from example-robot-data."""

from __future__ import annotations

import numpy as np
import pytest

from fbl_pin import Quintic, Robot, load_robot

#: The thesis's arm (section 3.2): point masses at the link ends, angles from the horizontal.
M1, M2, L1, L2, G = 2.0, 3.0, 1.0, 1.5, 9.81


@pytest.fixture(scope="session")
def two_link() -> Robot:
    return load_robot("two_link")


@pytest.fixture(scope="session")
def ur5() -> Robot:
    return load_robot("ur5")


@pytest.fixture(scope="session")
def panda() -> Robot:
    return load_robot("panda")


@pytest.fixture
def thesis_quintic() -> Quintic:
    """Thesis eq. (5.1): both joints 0 -> 1 rad in 2 s."""
    return Quintic([0.0, 0.0], [1.0, 1.0], 2.0)


def thesis_dynamics(
    q: np.ndarray, v: np.ndarray, m1: float = M1, m2: float = M2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form M(q), V(q, q̇), G(q) of thesis eq. (4.6)-(4.8): a test oracle only."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m12 = m2 * L2**2 + m2 * L1 * L2 * c2
    mass = np.array(
        [[(m1 + m2) * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * c2, m12], [m12, m2 * L2**2]]
    )
    coriolis = np.array(
        [
            -m2 * L1 * L2 * (2 * v[0] * v[1] + v[1] ** 2) * s2,
            m2 * L1 * L2 * v[0] ** 2 * s2,
        ]
    )
    gravity = np.array(
        [
            (m1 + m2) * G * L1 * np.cos(q[0]) + m2 * G * L2 * np.cos(q[0] + q[1]),
            m2 * G * L2 * np.cos(q[0] + q[1]),
        ]
    )
    return mass, coriolis, gravity
