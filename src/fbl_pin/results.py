"""The record of one simulated run: arrays, tracking metrics, saving and loading."""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._files import atomic_write
from .exceptions import InvalidArgument

#: File names inside a results folder; scripts may rely on ``metrics.json``.
ARRAYS_FILE = "results.npz"
METRICS_FILE = "metrics.json"
_ARRAY_FIELDS = ("time", "q", "v", "tau", "y", "y_desired", "dy_desired", "ddy_desired")


@dataclass(frozen=True)
class Metrics:
    """Tracking metrics per output component (joint, or Cartesian axis).

    Attributes
    ----------
    max_abs_error : list of float
        max_t |e(t)| [rad or m].
    rms_error : list of float
        Root mean square of e(t) over the run [rad or m].
    final_error : list of float
        e at the last sample (signed) [rad or m].
    peak_time : list of float
        Time of the largest |e| [s].
    """

    max_abs_error: list[float]
    rms_error: list[float]
    final_error: list[float]
    peak_time: list[float]

    @classmethod
    def from_error(cls, time: NDArray[np.float64], error: NDArray[np.float64]) -> Metrics:
        """Metrics of an error history ``error`` (N, m) sampled at ``time`` (N,)."""
        magnitude = np.abs(error)
        peak = np.argmax(magnitude, axis=0)
        return cls(
            max_abs_error=magnitude.max(axis=0).tolist(),
            rms_error=np.sqrt(np.mean(error**2, axis=0)).tolist(),
            final_error=error[-1].tolist(),
            peak_time=time[peak].tolist(),
        )


@dataclass
class Results:
    """Time histories of a run, sampled at the controller's sampling instants.

    Attributes
    ----------
    time : numpy.ndarray, shape (N,)
        Sampling instants [s].
    q, v : numpy.ndarray, shape (N, nq)
        Plant joint positions [rad] and velocities [rad/s] (true, not measured).
    tau : numpy.ndarray, shape (N, nq)
        Torque commanded at each sample [N m] (held over the following period when sampled).
    y : numpy.ndarray, shape (N, m)
        Controlled output (joint positions for joint-space laws) [rad or m].
    y_desired, dy_desired, ddy_desired : numpy.ndarray, shape (N, m)
        Reference and its first two derivatives.
    info : dict
        Run description: ``robot``, ``controller``, ``dt``, ``duration``, ``evaluation``,
        ``integrator``, events, ... (JSON-serialisable).
    """

    time: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    tau: NDArray[np.float64]
    y: NDArray[np.float64]
    y_desired: NDArray[np.float64]
    dy_desired: NDArray[np.float64]
    ddy_desired: NDArray[np.float64]
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error e = y_d − y, shape (N, m)."""
        return self.y_desired - self.y

    @property
    def metrics(self) -> Metrics:
        """Tracking metrics of the whole run."""
        return Metrics.from_error(self.time, self.error)

    def metrics_between(self, start: float, stop: float | None = None) -> Metrics:
        """Tracking metrics over the window start ≤ t ≤ stop [s]."""
        stop = float(self.time[-1]) if stop is None else stop
        window = (self.time >= start - 1e-12) & (self.time <= stop + 1e-12)
        if not np.any(window):
            raise InvalidArgument(f"no sample in the window [{start}, {stop}] s")
        return Metrics.from_error(self.time[window], self.error[window])

    def summary(self) -> dict[str, Any]:
        """Run description and metrics, as written to ``metrics.json``."""
        return {**self.info, **asdict(self.metrics)}

    def save(self, folder: str | Path) -> Path:
        """Write ``results.npz`` (arrays) and ``metrics.json`` into ``folder``.

        Both files are written to a temporary name first and renamed, so an interrupted save
        never leaves a truncated file behind.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        atomic_write(folder / ARRAYS_FILE, lambda f: np.savez_compressed(f, **arrays))
        text = json.dumps(self.summary(), indent=2) + "\n"
        atomic_write(folder / METRICS_FILE, lambda f: f.write(text.encode()))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Results:
        """Read results written by :meth:`save`.

        Raises
        ------
        InvalidArgument
            If the folder or one of its files is missing or unreadable.
        """
        folder = Path(folder)
        arrays_path, metrics_path = folder / ARRAYS_FILE, folder / METRICS_FILE
        for path in (arrays_path, metrics_path):
            if not path.is_file():
                raise InvalidArgument(
                    f"{str(path)!r} does not exist; is {str(folder)!r} a results folder?"
                )
        try:
            with np.load(arrays_path) as data:
                arrays = {name: data[name] for name in _ARRAY_FIELDS}
            summary = json.loads(metrics_path.read_text())
        except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as error:
            raise InvalidArgument(f"results in {str(folder)!r} are unreadable: {error}") from error
        metric_names = set(Metrics.__dataclass_fields__)
        info = {key: value for key, value in summary.items() if key not in metric_names}
        return cls(**arrays, info=info)
