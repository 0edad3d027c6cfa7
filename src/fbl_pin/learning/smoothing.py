"""Zero-phase smoothing of recorded positions before they are differenced.

A measured-data experiment estimates accelerations as second differences of the recorded
positions (:mod:`fbl_pin.learning.experiment`), which amplifies any error in them by
``1 / dt²``: an encoder's quantisation of ``r`` rad per count gives accelerations noisy by
about ``r / dt²`` (15 rad/s² for the small arm's 1.53e-5 rad at 1 ms), more than the
excitation's own accelerations. The data are processed after the experiment, so the
positions may be smoothed with a non-causal, zero-phase filter first.

The filter is Savitzky-Golay's: each position is replaced by the value at its own instant
of the least-squares cubic through the ``window`` samples centred on it. A cubic motion
passes unchanged (no lag, and the acceleration and its slope keep no bias), and the noise
that reaches the second differences falls steeply with the window. At the ends, where no
centred window fits, the positions come from the cubic through the first (last)
``window`` samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_count
from ..exceptions import InvalidArgument

#: Degree of the local polynomials: a cubic keeps the acceleration and its slope unbiased.
ORDER = 3

#: Window for the small arm's encoders (:data:`~fbl_pin.sim.SMALL_ARM_DRIVE`: 1.53e-5 rad
#: per count) at 1 ms under the default NCTC excitation, in samples: 0.2 s. Measured on
#: ``drive-full`` (NCTC trained on its data, worst tracking error over windows 41-401):
#: 3.5e-3 rad at 41, 1.3e-3 at 121, 5.5e-4 at 201, 1.0e-3 at 301; 12 rad unsmoothed.
ENCODER_SMOOTHING_WINDOW = 201


def check_smoothing_window(window: Any, samples: int | None = None) -> int:
    """Return ``window`` checked: 1 (no smoothing) or odd and above :data:`ORDER`.

    ``samples``: the number of positions it will smooth, which it must not exceed.

    Raises
    ------
    InvalidArgument
        For anything else.
    """
    meaning = f"an odd number of samples above {ORDER}, or 1 for no smoothing"
    window = check_count("smoothing_window", window, 1, meaning)
    if window != 1 and (window % 2 == 0 or window <= ORDER):
        raise InvalidArgument(f"smoothing_window must be {meaning}; got {window}")
    if samples is not None and window > samples:
        raise InvalidArgument(
            f"smoothing_window ({window}) must not exceed the {samples} recorded positions"
        )
    return window


def savitzky_golay_weights(window: int) -> NDArray[np.float64]:
    """Weights of a window's samples in its least-squares cubic's value at each of them.

    Parameters
    ----------
    window : int
        Odd number of samples, above :data:`ORDER`.

    Returns
    -------
    numpy.ndarray, shape (window, window)
        Row ``i`` gives the cubic's value at the window's sample ``i`` from its ``window``
        samples; the middle row is the centred filter.
    """
    # offsets scaled to [-1, 1] keep the Vandermonde matrix well conditioned
    vandermonde = np.vander(np.linspace(-1.0, 1.0, window), ORDER + 1, increasing=True)
    weights: NDArray[np.float64] = vandermonde @ np.linalg.pinv(vandermonde)
    return weights


def smooth_positions(q: ArrayLike, window: int) -> NDArray[np.float64]:
    """Savitzky-Golay smoothing of sampled positions, column by column (module docstring).

    Parameters
    ----------
    q : array_like, shape (L, n)
        Positions at equal spacing [rad], L >= ``window``.
    window : int
        Samples each cubic spans (its duration is ``window · dt``): odd, above
        :data:`ORDER`; 1 returns a copy of ``q``.

    Returns
    -------
    numpy.ndarray, shape (L, n)
        The smoothed positions [rad].

    Raises
    ------
    InvalidArgument
        For a bad window, or positions that are not a finite (L, n) array with
        L >= ``window``.
    """
    positions = np.asarray(q, dtype=float)
    if positions.ndim != 2:
        raise InvalidArgument(f"q must have shape (L, n); got {positions.shape}")
    window = check_smoothing_window(window, positions.shape[0])
    if not np.all(np.isfinite(positions)):
        raise InvalidArgument("q must be finite")
    if window == 1:
        return positions.copy()
    weights = savitzky_golay_weights(window)
    half, length = window // 2, positions.shape[0]
    windows = np.lib.stride_tricks.sliding_window_view(positions, window, axis=0)
    smoothed = np.empty_like(positions)
    smoothed[half : length - half] = windows @ weights[half]
    smoothed[:half] = weights[:half] @ positions[:window]
    smoothed[length - half :] = weights[half + 1 :] @ positions[-window:]
    return smoothed
