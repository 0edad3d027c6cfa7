"""Private validators for the arrays of the neural layer; each names the array it checks."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import InvalidArgument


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
