"""Zero-phase smoothing of recorded positions before they are differenced.

A measured-data experiment estimates accelerations as second differences of the recorded
positions (:mod:`fbl_pin.learning.experiment`), which amplifies any error in them by
``1 / dt²``: an encoder's quantisation of ``r`` rad per count gives accelerations wrong by
up to ``r / dt²`` (15 rad/s² for the small arm's 1.53e-5 rad at 1 ms; 4.4 rad/s² RMS),
more than the excitation's own accelerations (1.1 rad/s² RMS). The data are processed
after the experiment, so the positions may be smoothed with a non-causal, zero-phase
filter first.

The filter is Savitzky-Golay's: each position is replaced by the value at its own instant
of the least-squares cubic through the ``window`` samples centred on it. A cubic motion
passes unchanged (no lag, and the acceleration and its slope keep no bias), and the noise
that reaches the second differences falls steeply with the window. At the ends, where no
centred window fits, the positions come from the cubic through the first (last)
``window`` samples; an experiment records :func:`smoothing_margin` samples more at each
end instead, so that it never keeps those.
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
#: per count) at 1 ms, in samples: 0.2 s. Measured on ``drive-full`` (worst tracking
#: error of NCTC / NFL with feed-forward trained on its data, the study's defaults; CTC
#: with the URDF model 1.68e-2 rad): 2.1e-3 / 1.5e-3 rad at 41, 2.0e-3 / 1.3e-3 at 121,
#: 1.2e-3 / 1.1e-3 at 161, 1.0e-3 / 9.9e-4 at 201, 8.1e-4 / 1.3e-3 at 241, 1.1e-3 / 1.5e-3
#: at 301; NCTC unsmoothed 12 rad. 201 is the best for both excitations together.
ENCODER_SMOOTHING_WINDOW = 201


def smoothing_margin(window: int) -> int:
    """Samples at each end of a record whose smoothed value no centred window gives.

    An experiment smoothed with ``window`` records this many extra samples before and
    after the ones it keeps, so that every kept position is smoothed by a centred cubic:
    the end fits cannot follow a start from rest or the end of a run (their rows' labels
    would be off by newtons).
    """
    return int(window) // 2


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
    try:
        positions = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"q must be an (L, n) array of positions; got {q!r:.80}") from error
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
