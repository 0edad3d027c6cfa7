"""The record of one simulated run: arrays, tracking metrics, saving and loading.

A results folder holds two files that scripts may rely on: ``results.npz`` (the arrays,
:data:`ARRAYS_FILE`) and ``metrics.json`` (the run description and the metrics,
:data:`METRICS_FILE`). Other files in the folder (e.g. ``plots.png``) are left alone.

One unit
    ``metrics.json`` is the folder's manifest and is written last: its ``"manifest"`` entry
    records the format and the SHA-256 and size of ``results.npz``. :meth:`Results.save`
    writes the new ``results.npz`` to a temporary file, removes the old ``metrics.json``,
    renames the new arrays into place and then writes ``metrics.json`` (itself through a
    temporary file). Whatever point a crash or a full disk stops it at, the folder holds the
    old pair, the new pair, or a ``results.npz`` without ``metrics.json``; never a new
    ``results.npz`` beside an old ``metrics.json``. :meth:`Results.load` checks the
    SHA-256, so a folder mixed by other means (copying one file, two programs saving at
    once) is refused too.

Folders of earlier versions
    Folders written before the manifest existed (``metrics.json`` without ``"manifest"``)
    still load, with every check below; their pairing is checked through the metrics
    instead: the metrics stored in ``metrics.json`` must be the metrics of the arrays in
    ``results.npz`` (relative tolerance 1e-9), which arrays of another run practically
    never satisfy. Saving such a folder again adds the manifest.

Hostile files
    :meth:`Results.load` reads ``results.npz`` through :class:`fbl_pin._files.NpzReader`:
    only the eight known entries, none above :data:`MAX_ARRAY_BYTES` uncompressed, all
    together at most :data:`MAX_ARRAYS_BYTES`, with their shapes checked from the ``.npy``
    headers before any data are decompressed. It then checks the values: real floating
    point, finite, ``time`` strictly increasing with at least one sample, every history
    ``len(time)`` rows, ``q``, ``v``, ``tau`` one column per ``info["joint_names"]`` and the
    outputs one per ``info["output_names"]`` (when the run description names them).
    ``metrics.json`` must be a JSON object of standard JSON (no ``NaN``/``Infinity``), at
    most :data:`MAX_METRICS_BYTES` and nested at most
    :data:`fbl_pin._files.MAX_JSON_DEPTH` levels. Every refusal is an
    :class:`~fbl_pin.exceptions.InvalidArgument` naming the file and the field.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ._files import (
    NpzReader,
    atomic_write,
    json_text,
    output_folder,
    read_json,
    sha256_of,
    write_temporary,
)
from ._validation import check_matrix, check_time_grid
from .exceptions import InvalidArgument

#: File names inside a results folder; scripts may rely on ``metrics.json``.
ARRAYS_FILE = "results.npz"
METRICS_FILE = "metrics.json"
#: Key of ``metrics.json`` holding the manifest; ``info`` may not use it.
MANIFEST_KEY = "manifest"
#: ``"format"`` and version of the manifest (and of the folder's layout).
FORMAT_NAME = "fbl_pin.results"
FORMAT_VERSION = 1
#: Largest array of ``results.npz`` :meth:`Results.load` decompresses, uncompressed
#: [bytes] (1 GiB: 134 million samples of float64, e.g. 5 hours of a 7-joint arm at 1 kHz).
MAX_ARRAY_BYTES = 1 << 30
#: Largest sum of the arrays of ``results.npz``, uncompressed [bytes] (2 GiB).
MAX_ARRAYS_BYTES = 1 << 31
#: Largest ``metrics.json`` :meth:`Results.load` reads [bytes] (16 MiB).
MAX_METRICS_BYTES = 1 << 24
#: Relative tolerance between the stored metrics and the metrics of the stored arrays.
METRICS_RTOL = 1e-9

_ARRAY_FIELDS = ("time", "q", "v", "tau", "y", "y_desired", "dy_desired", "ddy_desired")
#: The histories of each group share their columns, named by this ``info`` key.
_GROUPS = (
    ("joint_names", ("q", "v", "tau")),
    ("output_names", ("y", "y_desired", "dy_desired", "ddy_desired")),
)
#: Entries the zip directory of ``results.npz`` may list (8 are read, others are refused by
#: name).
_MAX_ENTRIES = 64
#: Bytes a ``results.npz`` may hold beyond its arrays (zip and ``.npy`` headers, and
#: deflate's worst-case expansion of incompressible data).
_ARCHIVE_OVERHEAD = 1 << 24
_SHA256 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class Metrics:
    """Tracking metrics per output component (joint, or Cartesian axis).

    Attributes
    ----------
    max_abs_error : list of float
        ``max_t |e(t)|`` [rad or m].
    rms_error : list of float
        Root mean square of e(t) over the run [rad or m].
    final_error : list of float
        e at the last sample (signed) [rad or m].
    peak_time : list of float
        Time of the largest ``|e|`` [s].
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
        """Run description and metrics, as written to ``metrics.json`` (besides its manifest)."""
        return {**self.info, **asdict(self.metrics)}

    def save(self, folder: str | Path) -> Path:
        """Write ``results.npz`` (arrays) and ``metrics.json`` into ``folder``, as one unit.

        ``metrics.json`` is written last and records the SHA-256 of ``results.npz``; an
        interrupted save never leaves a truncated file, nor new arrays beside old metrics
        (see the module's documentation). Other files in ``folder`` are left alone.

        Parameters
        ----------
        folder : str or pathlib.Path
            Folder to write; created if missing. Existing results in it are replaced.

        Returns
        -------
        pathlib.Path
            The folder.

        Raises
        ------
        InvalidArgument
            If the results would not load back: an array is not real, finite or of the
            right shape, ``time`` does not strictly increase, or ``info`` uses the key
            ``"manifest"`` or holds something JSON cannot represent (NaN, infinity, an
            object).
        """
        folder = Path(folder)
        arrays = _checked_arrays(
            {name: getattr(self, name) for name in _ARRAY_FIELDS},
            self.info,
            "Results",
            "Results.info",
        )
        summary = self.summary()
        if MANIFEST_KEY in self.info:
            raise InvalidArgument(
                f"Results.info must not use the key {MANIFEST_KEY!r}: metrics.json keeps its "
                "manifest there"
            )
        try:
            json_text(summary)
        except InvalidArgument as error:
            raise InvalidArgument(f"cannot save the results: Results.info {error}") from error
        output_folder(folder)
        arrays_path, metrics_path = folder / ARRAYS_FILE, folder / METRICS_FILE
        entries: dict[str, Any] = dict(arrays)
        temporary = write_temporary(arrays_path, lambda f: np.savez_compressed(f, **entries))
        try:
            with open(temporary, "rb") as stream:
                digest, size = sha256_of(stream)
            manifest = {
                "format": FORMAT_NAME,
                "format_version": FORMAT_VERSION,
                ARRAYS_FILE: {"sha256": digest, "bytes": size},
            }
            text = json_text({**summary, MANIFEST_KEY: manifest}, indent=2) + "\n"
            metrics_path.unlink(missing_ok=True)  # never old metrics beside the new arrays
            os.replace(temporary, arrays_path)
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
        atomic_write(metrics_path, lambda f: f.write(text.encode()))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Results:
        """Read results written by :meth:`save` (or by an earlier version), checking them.

        Parameters
        ----------
        folder : str or pathlib.Path
            A folder holding ``results.npz`` and ``metrics.json``.

        Returns
        -------
        Results
            The saved results, bit-exact (float64 arrays, ``info`` as saved).

        Raises
        ------
        InvalidArgument
            If a file is missing or unreadable, ``results.npz`` does not match the SHA-256
            recorded in ``metrics.json`` (or, for a folder without manifest, the metrics
            stored do not match the arrays), or a check of the module's documentation
            fails; the message names the file and the field.
        """
        folder = Path(folder)
        arrays_path, metrics_path = folder / ARRAYS_FILE, folder / METRICS_FILE
        if not arrays_path.is_file():
            raise InvalidArgument(
                f"{str(arrays_path)!r} does not exist; is {str(folder)!r} a results folder?"
            )
        if not metrics_path.is_file():
            raise InvalidArgument(
                f"{str(metrics_path)!r} does not exist; is {str(folder)!r} a results folder, "
                "or was its save interrupted? Save the results again"
            )
        summary = read_json(metrics_path, max_bytes=MAX_METRICS_BYTES)
        if not isinstance(summary, dict):
            raise InvalidArgument(
                f"{metrics_path} must hold a JSON object (run description and metrics); "
                f"it holds a JSON {_json_kind(summary)}"
            )
        has_manifest = MANIFEST_KEY in summary  # a folder of an earlier version has none
        manifest = summary.pop(MANIFEST_KEY, None)
        metric_names = [item.name for item in fields(Metrics)]
        info = {key: value for key, value in summary.items() if key not in metric_names}
        try:
            with open(arrays_path, "rb") as stream:
                size = os.fstat(stream.fileno()).st_size
                if size > MAX_ARRAYS_BYTES + _ARCHIVE_OVERHEAD:  # bounds the time to hash it
                    raise InvalidArgument(
                        f"{arrays_path} is unreadable: it is {size} bytes, above the limit of "
                        f"{MAX_ARRAYS_BYTES + _ARCHIVE_OVERHEAD} bytes"
                    )
                if has_manifest:
                    _check_manifest(manifest, stream, arrays_path, metrics_path)
                arrays = _read_arrays(stream, info, arrays_path, metrics_path)
        except OSError as error:
            raise InvalidArgument(f"{arrays_path} is unreadable ({error})") from error
        results = cls(**arrays, info=info)
        _check_metrics(summary, results.metrics, arrays_path, metrics_path)
        return results


# -- checks shared by save and load --------------------------------------------------------
def _json_kind(value: Any) -> str:
    for kind, name in ((dict, "object"), (list, "array"), (str, "string"), (bool, "boolean")):
        if isinstance(value, kind):
            return name
    return "null" if value is None else "number"


def _check_shapes(
    shapes: Mapping[str, tuple[int, ...]],
    info: Mapping[str, Any],
    where: str,
    info_where: str,
) -> None:
    """Check the shapes of the eight histories, against each other and ``info``'s names.

    Parameters
    ----------
    shapes : mapping of str to tuple of int
        Shape of each history.
    info : mapping
        The run description; ``joint_names`` and ``output_names``, when present, set the
        number of columns of the joint and output histories.
    where : str
        Where the histories are, beginning a message (e.g. ``"/run/results.npz"``).
    info_where : str
        Where ``info`` is, beginning a message.

    Raises
    ------
    InvalidArgument
        Naming the first history with a wrong shape, or the malformed names.
    """
    time = shapes["time"]
    if len(time) != 1 or time[0] < 1:
        raise InvalidArgument(
            f"{where}: time must have shape (N,) with N >= 1 samples; it has shape {time}"
        )
    samples = time[0]
    for key, names in _GROUPS:
        listed = info.get(key)
        if listed is not None:
            if (
                not isinstance(listed, list)
                or not listed
                or not all(isinstance(name, str) for name in listed)
            ):
                raise InvalidArgument(
                    f"{info_where}: {key} must be a non-empty list of strings; got {listed!r:.200}"
                )
            columns, columns_text = len(listed), f"len(info[{key!r}])"
        else:
            first = shapes[names[0]]
            columns, columns_text = (first[1] if len(first) == 2 else 1), f"{names[0]} columns"
        for name in names:
            if shapes[name] != (samples, columns) or columns < 1:
                raise InvalidArgument(
                    f"{where}: {name} has shape {shapes[name]}; expected (len(time), "
                    f"{columns_text}) = {(samples, columns)}"
                )


def _checked_arrays(
    arrays: Mapping[str, Any],
    info: Mapping[str, Any],
    where: str,
    info_where: str,
) -> dict[str, NDArray[np.float64]]:
    """The eight histories as float64 arrays, checked: real, shapes, finite, time increasing.

    Raises
    ------
    InvalidArgument
        Naming the first history that fails a check.
    """
    real: dict[str, NDArray[Any]] = {}
    for name in _ARRAY_FIELDS:
        array = np.asarray(arrays[name])
        if array.dtype.kind not in "fiu":
            raise InvalidArgument(
                f"{where}: {name} must hold real numbers; it has dtype {array.dtype}"
            )
        real[name] = array
    _check_shapes({name: array.shape for name, array in real.items()}, info, where, info_where)
    try:
        checked = {"time": check_time_grid("time", real["time"], min_samples=1)}
        for name in _ARRAY_FIELDS[1:]:
            checked[name] = check_matrix(name, real[name])
    except InvalidArgument as error:
        raise InvalidArgument(f"{where}: {error}") from error
    return checked


# -- load ----------------------------------------------------------------------------------
def _check_manifest(manifest: Any, stream: BinaryIO, arrays_path: Path, metrics_path: Path) -> None:
    """Check that ``results.npz`` (open as ``stream``) is the file the manifest records."""
    where = f"{metrics_path}: {MANIFEST_KEY}"
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise InvalidArgument(f"{where} must be an object with format {FORMAT_NAME!r}")
    version = manifest.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise InvalidArgument(f"{where}.format_version must be a positive integer")
    if version > FORMAT_VERSION:
        raise InvalidArgument(
            f"{where}.format_version is {version}; this fbl_pin reads results up to version "
            f"{FORMAT_VERSION}: upgrade fbl_pin"
        )
    record = manifest.get(ARRAYS_FILE)
    digest = record.get("sha256") if isinstance(record, dict) else None
    size = record.get("bytes") if isinstance(record, dict) else None
    if not isinstance(digest, str) or not _SHA256.match(digest) or not isinstance(size, int):
        raise InvalidArgument(
            f"{where}[{ARRAYS_FILE!r}] must hold the sha256 (64 hex digits) and bytes of "
            f"{ARRAYS_FILE}"
        )
    found, found_size = sha256_of(stream)
    if (found, found_size) != (digest, size):
        raise InvalidArgument(
            f"{arrays_path} is not the file {metrics_path} was saved with (SHA-256 {found[:12]}… "
            f"of {found_size} bytes, the manifest records {digest[:12]}… of {size} bytes): the "
            "folder mixes two saves (an interrupted save, or a file copied in); save the "
            "results again"
        )


def _read_arrays(
    stream: BinaryIO, info: Mapping[str, Any], arrays_path: Path, metrics_path: Path
) -> dict[str, NDArray[np.float64]]:
    """The checked histories of ``results.npz``, shapes checked before decompression."""
    try:
        archive = NpzReader(
            stream,
            max_entries=_MAX_ENTRIES,
            max_entry_bytes=MAX_ARRAY_BYTES,
            max_total_bytes=MAX_ARRAYS_BYTES,
            known=_ARRAY_FIELDS,
        )
    except InvalidArgument as error:
        raise InvalidArgument(f"{arrays_path} is unreadable: {error}") from error
    with archive:
        try:
            shapes = {name: archive.header(name, kinds="f").shape for name in _ARRAY_FIELDS}
        except InvalidArgument as error:
            raise InvalidArgument(f"{arrays_path}: {error}") from error
        _check_shapes(shapes, info, str(arrays_path), str(metrics_path))
        try:  # bounded now: every entry's size is its checked shape's
            raw = {name: archive.read(name, kinds="f") for name in _ARRAY_FIELDS}
        except InvalidArgument as error:
            raise InvalidArgument(f"{arrays_path}: {error}") from error
    return _checked_arrays(raw, info, str(arrays_path), str(metrics_path))


def _check_metrics(
    summary: Mapping[str, Any], computed: Metrics, arrays_path: Path, metrics_path: Path
) -> None:
    """Check that the metrics stored in ``metrics.json`` are those of the arrays."""
    for item in fields(Metrics):
        stored = summary.get(item.name)
        expected = getattr(computed, item.name)
        if (
            not isinstance(stored, list)
            or len(stored) != len(expected)
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in stored)
        ):
            raise InvalidArgument(
                f"{metrics_path}: {item.name} must be a list of {len(expected)} numbers (one "
                f"per output); got {stored!r:.200}"
            )
        if not np.allclose(stored, expected, rtol=METRICS_RTOL, atol=0.0):
            raise InvalidArgument(
                f"{metrics_path}: {item.name} = {stored!r:.200} is not the metric of the arrays "
                f"in {arrays_path} ({expected!r:.200}): the two files come from different "
                "saves; save the results again"
            )
