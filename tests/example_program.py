"""Running a generated law's C example on recorded states (not a test module)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def example_torques(
    executable: Path, rows: NDArray[np.float64], folder: Path, timeout: float = 60.0
) -> NDArray[np.float64]:
    """The torques the example program prints for ``rows`` of [q, v, y_d, dy_d, ddy_d].

    The rows go through a text file at ``%.17g`` (which round-trips doubles) and the
    program runs with rate 0 (one evaluation per row, no timing loop).
    """
    states = folder / "states.txt"
    np.savetxt(states, rows, fmt="%.17g")
    printed = subprocess.run(
        [str(executable), str(states), "0"],
        capture_output=True,
        text=True,
        check=True,
        timeout=timeout,
    ).stdout.splitlines()
    return np.loadtxt(printed, ndmin=2)
