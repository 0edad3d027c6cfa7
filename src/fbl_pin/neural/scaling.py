"""Affine min–max scaling of network inputs and outputs to a symmetric range (thesis §3.5)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import check_matrix, check_positive, check_vector
from ..exceptions import InvalidArgument

#: Relative width below which a feature is treated as constant.
_ZERO_RANGE = 1e-12


@dataclass(frozen=True, eq=False)
class MinMaxScaler:
    """Per-feature affine map of ``[low, high]`` onto ``[-limit, +limit]``.

    ``transform(x) = (x - offset) * gain`` with ``offset = (low + high) / 2`` and
    ``gain = limit / ((high - low) / 2)``. A feature whose range is zero (constant in the
    training data, relative width below 1e-12) gets ``gain = limit``, so that it maps to 0 on
    the training data and keeps its deviations unamplified elsewhere, instead of a division
    by zero.

    Build one with :meth:`fit`; instances are immutable.

    Parameters
    ----------
    low, high : numpy.ndarray
        Per-feature minimum and maximum of the data the scaler was fitted on, in the
        feature's physical unit.
    limit : float
        Half-width of the target range (1.0 maps onto ±1).
    """

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    limit: float = 1.0
    offset: NDArray[np.float64] = field(init=False, repr=False)
    gain: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        low = check_vector("low", self.low)
        high = check_vector("high", self.high, low.size)
        limit = check_positive("limit", self.limit)
        if np.any(high < low):
            raise InvalidArgument(f"high must not be below low; got low={low}, high={high}")
        half_range = 0.5 * (high - low)
        scale = np.maximum(1.0, np.maximum(np.abs(low), np.abs(high)))
        constant = half_range <= _ZERO_RANGE * scale
        gain = np.where(constant, limit, limit / np.where(constant, 1.0, half_range))
        for name, value in (
            ("low", low),
            ("high", high),
            ("limit", limit),
            ("offset", 0.5 * (low + high)),
            ("gain", gain),
        ):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def fit(cls, data: Any, *, limit: float = 1.0, name: str = "data") -> MinMaxScaler:
        """Fit a scaler on the per-column range of ``data``.

        Parameters
        ----------
        data : array_like, shape (n_samples, n_features)
            Training data in physical units.
        limit : float, optional
            Half-width of the target range.
        name : str, optional
            Name of the array, used in error messages.

        Raises
        ------
        InvalidArgument
            If ``data`` is not a finite, non-empty 2-D array.
        """
        array = check_matrix(name, data)
        return cls(array.min(axis=0), array.max(axis=0), limit)

    @property
    def n_features(self) -> int:
        """Number of features the scaler maps."""
        return int(self.low.size)

    def transform(self, data: Any) -> NDArray[np.float64]:
        """Map physical values ``(..., n_features)`` to scaled values in about ±limit."""
        return (np.asarray(data, dtype=np.float64) - self.offset) * self.gain

    def inverse_transform(self, data: Any) -> NDArray[np.float64]:
        """Map scaled values ``(..., n_features)`` back to physical units."""
        return np.asarray(data, dtype=np.float64) / self.gain + self.offset
