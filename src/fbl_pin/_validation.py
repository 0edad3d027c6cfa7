"""Private validators for user input; each names the argument in its message."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidArgument


def check_vector(name: str, value: Any, size: int | None = None) -> NDArray[np.float64]:
    """Return ``value`` as a finite 1-D float array of length ``size``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like or float
        Value to check. A scalar is broadcast to ``size`` entries.
    size : int, optional
        Expected length; any length is accepted when ``None``.

    Raises
    ------
    InvalidArgument
        If the value is not numeric, has the wrong shape or holds NaN or infinity.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be numeric; got {value!r}") from error
    if array.ndim == 0 and size is not None:
        array = np.full(size, float(array))
    if array.ndim != 1:
        raise InvalidArgument(f"{name} must be a 1-D vector; got an array of shape {array.shape}")
    if size is not None and array.shape[0] != size:
        raise InvalidArgument(
            f"{name} has the wrong size; expected {size} instead of {array.shape[0]}"
        )
    if not np.all(np.isfinite(array)):
        raise InvalidArgument(f"{name} must be finite; got {array}")
    return array


def check_choice(name: str, value: Any, choices: Sequence[str], meaning: str = "") -> str:
    """Return ``value`` if it is one of the strings ``choices``.

    Raises
    ------
    InvalidArgument
        Otherwise, naming the choices and, in parentheses, what they mean (``meaning``).
    """
    if not isinstance(value, str) or value not in choices:
        explained = f" ({meaning})" if meaning else ""
        raise InvalidArgument(f"{name} must be one of {list(choices)}; got {value!r}{explained}")
    return value


def check_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float, greater than zero (or equal if allowed).

    Raises
    ------
    InvalidArgument
        If the value is not a real number, not finite, or not positive.
    """
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be a number; got {value!r}") from error
    if not math.isfinite(number):
        raise InvalidArgument(f"{name} must be finite; got {number}")
    if number < 0.0 or (number == 0.0 and not allow_zero):
        bound = "non-negative" if allow_zero else "positive"
        raise InvalidArgument(f"{name} must be {bound}; got {number}")
    return number


def check_count(name: str, value: Any, minimum: int = 0, meaning: str = "") -> int:
    """Return ``value`` as an ``int`` of at least ``minimum`` (epochs, samples, a delay).

    ``meaning``: what the number counts, added to the message. A ``bool`` is refused.

    Raises
    ------
    InvalidArgument
        If the value is not an integer, or is below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        what = f" ({meaning})" if meaning else ""
        raise InvalidArgument(f"{name} must be an integer >= {minimum}{what}; got {value!r}")
    return int(value)


def check_nonnegative_vector(name: str, value: Any, size: int | None = None) -> NDArray[np.float64]:
    """Return ``value`` as a finite, non-negative vector (of length ``size`` if given)."""
    array = check_vector(name, value, size)
    if np.any(array < 0.0):
        raise InvalidArgument(f"{name} must be non-negative; got {array}")
    return array


def check_matrix(
    name: str, value: Any, columns: int | None = None, *, min_rows: int = 1
) -> NDArray[np.float64]:
    """Return ``value`` as a finite 2-D float array with ``columns`` columns.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        Value to check, shaped ``(n_samples, columns)``.
    columns : int, optional
        Expected number of columns; any number is accepted when ``None``.
    min_rows : int, optional
        Minimum number of rows (samples).

    Raises
    ------
    InvalidArgument
        If the value is not numeric, has the wrong shape, too few rows, or holds NaN or
        infinity (the message gives the first offending row).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be numeric; got {type(value).__name__}") from error
    if array.ndim != 2:
        expected = f"(n_samples, {columns})" if columns is not None else "(n_samples, n)"
        raise InvalidArgument(
            f"{name} must be a 2-D array; expected shape {expected} instead of {array.shape}"
        )
    if columns is not None and array.shape[1] != columns:
        raise InvalidArgument(
            f"{name} has the wrong number of columns; expected {columns} instead of "
            f"{array.shape[1]} (shape {array.shape})"
        )
    if array.shape[0] < min_rows:
        raise InvalidArgument(
            f"{name} needs at least {min_rows} rows (samples); got {array.shape[0]}"
        )
    finite = np.isfinite(array)
    if not finite.all():
        bad_rows = np.flatnonzero(~finite.all(axis=1))
        raise InvalidArgument(
            f"{name} must be finite; {bad_rows.size} row(s) hold NaN or infinity, the first "
            f"is row {int(bad_rows[0])}: {array[bad_rows[0]]}"
        )
    return array


def check_time_grid(name: str, value: Any, *, min_samples: int = 2) -> NDArray[np.float64]:
    """Return ``value`` as a finite, strictly increasing 1-D array of sample times [s].

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like, shape (N,)
        Sample times to check [s].
    min_samples : int, optional
        Minimum number of samples ``N``.

    Raises
    ------
    InvalidArgument
        If the value is not numeric, is not 1-D, has fewer than ``min_samples`` samples,
        holds NaN or infinity, or does not strictly increase (the message gives the first
        pair of samples out of order).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be numeric; got {value!r}") from error
    if array.ndim != 1 or array.shape[0] < min_samples:
        raise InvalidArgument(
            f"{name} must have shape (N,) with N >= {min_samples} samples [s]; "
            f"got shape {array.shape}"
        )
    array = check_vector(name, array)
    steps = np.diff(array)
    if np.any(steps <= 0.0):
        index = int(np.argmax(steps <= 0.0))
        raise InvalidArgument(
            f"{name} must be strictly increasing; "
            f"{name}[{index + 1}] = {array[index + 1]} <= {name}[{index}] = {array[index]}"
        )
    return array


def check_history(
    name: str,
    value: Any,
    time: NDArray[np.float64],
    columns: int,
    *,
    time_name: str = "time",
    columns_name: str = "n",
) -> NDArray[np.float64]:
    """Return ``value`` as a finite 2-D float array holding one row per sample of ``time``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like, shape (len(time), columns)
        Samples to check, row ``k`` taken at ``time[k]`` (e.g. joint positions [rad or m]).
    time : numpy.ndarray, shape (N,)
        The sample times, already checked (e.g. by :func:`check_time_grid`) [s].
    columns : int
        Expected number of columns.
    time_name, columns_name : str, optional
        How the message names the time vector and the number of columns (e.g.
        ``"robot.nq"``).

    Raises
    ------
    InvalidArgument
        If the value is not numeric, its shape is not ``(len(time), columns)``, or it holds
        NaN or infinity (the message gives the first offending row).
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be numeric; got {type(value).__name__}") from error
    shape = (time.shape[0], columns)
    if array.shape != shape:
        raise InvalidArgument(
            f"{name} has the wrong shape; expected (len({time_name}), {columns_name}) = "
            f"{shape} instead of {array.shape}"
        )
    return check_matrix(name, array, columns)
