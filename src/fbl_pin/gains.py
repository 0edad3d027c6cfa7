"""Proportional-derivative gains of the outer linear loop (thesis eq. 3.24-3.27)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import check_nonnegative_vector
from .exceptions import InvalidArgument

#: Natural frequency and damping the thesis's reported numbers point to (K_p = 100, K_v = 20).
DEFAULT_NATURAL_FREQUENCY = 10.0
DEFAULT_DAMPING = 1.0


@dataclass(frozen=True)
class Gains:
    """Diagonal PD gains: the error obeys ë + K_v ė + K_p e = 0 under exact linearization.

    Attributes
    ----------
    kp : numpy.ndarray, shape (n,)
        Proportional gains K_p [1/s²].
    kv : numpy.ndarray, shape (n,)
        Derivative gains K_v [1/s].
    """

    kp: NDArray[np.float64]
    kv: NDArray[np.float64]

    def __post_init__(self) -> None:
        kp = check_nonnegative_vector("kp", self.kp)
        kv = check_nonnegative_vector("kv", self.kv, kp.shape[0])
        if kp.shape[0] == 0:
            raise InvalidArgument("gains need at least one output")
        for array in (kp, kv):
            array.setflags(write=False)  # shared by the laws that use them: keep them fixed
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kv", kv)

    @classmethod
    def from_natural_frequency(
        cls,
        dimension: int,
        natural_frequency: ArrayLike = DEFAULT_NATURAL_FREQUENCY,
        damping: ArrayLike = DEFAULT_DAMPING,
    ) -> Gains:
        """Gains K_p = ω_n², K_v = 2 ρ ω_n (thesis eq. 3.26-3.27).

        Parameters
        ----------
        dimension : int
            Number of controlled outputs.
        natural_frequency : float or array_like, shape (n,)
            Undamped natural frequency ω_n [rad/s], positive.
        damping : float or array_like, shape (n,)
            Damping ratio ρ, non-negative (1 is critical damping).

        Examples
        --------
        The thesis's gains (§5.1), ω_n = 10 rad/s, critically damped: K_p = 10² = 100,
        K_v = 2 · 1 · 10 = 20.

        >>> from fbl_pin import Gains
        >>> gains = Gains.from_natural_frequency(2, natural_frequency=10.0, damping=1.0)
        >>> gains.kp, gains.kv
        (array([100., 100.]), array([20., 20.]))
        """
        _check_dimension(dimension)
        omega = check_nonnegative_vector("natural_frequency", natural_frequency, dimension)
        if np.any(omega == 0.0):
            raise InvalidArgument(f"natural_frequency must be positive; got {omega}")
        rho = check_nonnegative_vector("damping", damping, dimension)
        return cls(kp=omega**2, kv=2.0 * rho * omega)

    @classmethod
    def from_values(cls, dimension: int, kp: ArrayLike, kv: ArrayLike) -> Gains:
        """Gains from explicit K_p [1/s²] and K_v [1/s] (scalars broadcast), both ≥ 0."""
        _check_dimension(dimension)
        return cls(
            kp=check_nonnegative_vector("kp", kp, dimension),
            kv=check_nonnegative_vector("kv", kv, dimension),
        )

    @property
    def dimension(self) -> int:
        """Number of controlled outputs."""
        return int(self.kp.shape[0])


def _check_dimension(dimension: int) -> None:
    if isinstance(dimension, bool) or not isinstance(dimension, int) or dimension < 1:
        raise InvalidArgument(f"dimension must be a positive integer; got {dimension!r}")
