"""Network files: a :class:`NeuralModel` or an :class:`AffineNeuralModel` as one ``.npz``.

A file is a NumPy zip archive readable without pickle: one array per weight vector or
matrix and per scaler bound, and a ``metadata`` entry holding a JSON document whose
``"format"`` says which model it holds:

- ``"fbl_pin.neural_model"`` (NCTC networks, :func:`save_model`): architecture, scalers,
  input selection, names and a :class:`~fbl_pin.neural.ModelMetadata` record of the
  provenance (robot, joint count, role, seeds, fbl_pin version, creation time);
- ``"fbl_pin.affine_model"`` (control-affine NFL networks, :func:`save_affine_model`):
  architecture, seed, robot, joint count, role and training description.

Both are written to a temporary file in the same directory and then renamed over the
target, so an interrupted save never leaves a truncated network behind. JSON is written
with ``allow_nan=False`` (:func:`fbl_pin._files.json_text`): a non-finite number in the
free-form training record (e.g. the loss of a diverged training) is written as ``null``.

Network files may be hostile, and both kinds are read by one bounded reader
(:func:`_opened`, on :class:`fbl_pin._files.NpzReader`): the zip headers are checked first
(no entry above :data:`MAX_ENTRY_BYTES` uncompressed, at most :data:`MAX_FILE_BYTES` in
all, no entry name a network file cannot hold), then the JSON document (at most
:data:`MAX_METADATA_BYTES`, standard JSON, nested at most
:data:`fbl_pin._files.MAX_JSON_DEPTH` levels, every field of the right type), then the
architecture against stated limits (:data:`MAX_LAYER_WIDTH`, :data:`MAX_HIDDEN_LAYERS`,
:data:`MAX_FEATURES`, :data:`MAX_OUTPUTS`, :data:`MAX_PARAMETERS`), before any model is
built; only then are exactly the entries that architecture needs decompressed, each after
its ``.npy`` header shows the shape it must have, and checked to be finite. A malformed
file raises :class:`~fbl_pin.exceptions.InvalidArgument` naming the file and the field;
:func:`save_model` and :func:`save_affine_model` refuse to write a network these limits
would refuse to read. What a network was made for is checked by one check
(:func:`_check_made_for`); :func:`load_network` picks the loader from the controller's role.
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .._files import NpzReader, atomic_savez, finite_or_none, json_text, parse_json
from ..exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from .affine import AffineNeuralModel
from .metadata import FORMAT_VERSION, ModelMetadata
from .model import NeuralModel
from .scaling import MinMaxScaler

#: ``"format"`` of a :class:`NeuralModel` file (its version is ``metadata.FORMAT_VERSION``).
FORMAT_NAME = "fbl_pin.neural_model"
#: ``"format"`` and layout version of an :class:`AffineNeuralModel` file.
AFFINE_FORMAT_NAME = "fbl_pin.affine_model"
AFFINE_FORMAT_VERSION = 1

#: Widest hidden layer a network file may declare.
MAX_LAYER_WIDTH = 4096
#: Most hidden layers per sub-network a network file may declare.
MAX_HIDDEN_LAYERS = 16
#: Longest feature vector of a NeuralModel file.
MAX_FEATURES = 4096
#: Most outputs (sub-networks) of a NeuralModel file, or joints of an AffineNeuralModel file.
MAX_OUTPUTS = 256
#: Most weights and biases in all the sub-networks of a file (80 MB of float64).
MAX_PARAMETERS = 10_000_000
#: Largest JSON document of a file, as stored (a NumPy string: 4 bytes per character).
MAX_METADATA_BYTES = 1 << 24
#: Largest entry of a file, uncompressed [bytes]: one sub-network of MAX_PARAMETERS.
MAX_ENTRY_BYTES = 8 * MAX_PARAMETERS + (1 << 16)
#: Largest sum of the entries of a file, uncompressed [bytes].
MAX_FILE_BYTES = MAX_METADATA_BYTES + 8 * MAX_PARAMETERS + (1 << 24)
_MAX_ENTRIES = 7 + 2 * MAX_OUTPUTS * (MAX_HIDDEN_LAYERS + 1)
#: Every entry name either kind of network file can hold.
_ENTRY_NAME = re.compile(r"metadata|(input|output|state)_(low|high)|net\d+_[Wb]\d+|(alpha|beta)\d+")

_ROLE = re.compile(r"^[a-z][a-z0-9_\-]*$")
_MODEL_MISSING = "train a model and write it with save_model (or `fbl-pin train --out PATH`)"

_Arrays = dict[str, NDArray[Any]]


class _ModelLayout(NamedTuple):
    """Architecture and scaler limits of a NeuralModel file, checked."""

    n_features: int
    input_indices: tuple[tuple[int, ...], ...]
    hidden: tuple[int, ...]
    output_activation: str
    seed: int
    input_limit: float
    output_limit: float


class _AffineLayout(NamedTuple):
    """Architecture of an AffineNeuralModel file, checked."""

    n_joints: int
    hidden: tuple[int, ...]
    beta_hidden: tuple[int, ...]
    seed: int
    alpha_parameters: int
    beta_parameters: int


# -- reading and checking, for both kinds --------------------------------------------------
@contextmanager
def _opened(source: Path, missing: str, saver: str) -> Iterator[tuple[dict[str, Any], NpzReader]]:
    """The JSON document and the open, bounded archive of the network file ``source``.

    Parameters
    ----------
    source : pathlib.Path
        The ``.npz`` file.
    missing : str
        End of the message when there is no file (how to make one).
    saver : str
        Function that writes such a file, named in the message on an unreadable one.

    Raises
    ------
    NetworkNotFound
        If there is no file at ``source``.
    InvalidArgument
        If it is not a NumPy zip archive, breaks a size limit, holds an entry no network
        file holds, has no ``metadata`` entry, or its metadata is not a JSON object.
    """
    if not source.is_file():
        raise NetworkNotFound(f"no network file at {source}; {missing}")
    try:
        archive = NpzReader(
            source,
            max_entries=_MAX_ENTRIES,
            max_entry_bytes=MAX_ENTRY_BYTES,
            max_total_bytes=MAX_FILE_BYTES,
        )
    except InvalidArgument as error:
        raise InvalidArgument(
            f"{source} is not a readable fbl_pin network file ({error}); save it again with {saver}"
        ) from error
    with archive:
        if "metadata" not in archive.names:
            raise InvalidArgument(f"{source} is not an fbl_pin network file: no metadata entry")
        try:
            archive.refuse_unknown(lambda name: _ENTRY_NAME.fullmatch(name) is not None)
        except InvalidArgument as error:
            raise InvalidArgument(f"{source} is not an fbl_pin network file: {error}") from error
        try:
            header = archive.header("metadata", kinds="U", shape=())
            if header.nbytes > MAX_METADATA_BYTES:
                raise InvalidArgument(
                    f"entry 'metadata' holds {header.nbytes} bytes, above the limit of "
                    f"{MAX_METADATA_BYTES}"
                )
            text = str(archive.read("metadata", kinds="U", shape=())[()])
        except InvalidArgument as error:
            raise InvalidArgument(f"{source} has corrupted metadata: {error}") from error
        try:
            document = parse_json(text)
        except InvalidArgument as error:
            raise InvalidArgument(
                f"{source} has corrupted metadata: the entry 'metadata' {error}"
            ) from error
        if not isinstance(document, dict):
            raise InvalidArgument(f"{source} has corrupted metadata (not a JSON object)")
        yield document, archive


def _read_entries(
    source: Path, archive: NpzReader, shapes: dict[str, tuple[int, ...]], saver: str
) -> _Arrays:
    """Exactly the entries ``shapes`` names (besides ``metadata``), checked and finite.

    Raises
    ------
    InvalidArgument
        If the archive holds another entry, lacks one, or one has another shape, is not
        real floating point or holds NaN or infinity.
    """
    arrays: _Arrays = {}
    try:
        archive.refuse_unknown({"metadata", *shapes})
        for name, shape in shapes.items():  # every header first: nothing big is read
            archive.header(name, kinds="f", shape=shape)
        for name, shape in shapes.items():
            array = archive.read(name, kinds="f", shape=shape)
            if not np.isfinite(array).all():
                raise InvalidArgument(f"entry {name!r} holds NaN or infinity")
            arrays[name] = array
    except InvalidArgument as error:
        raise InvalidArgument(
            f"{source} is corrupted: {error}; save the network again with {saver}"
        ) from error
    return arrays


def _integer(source: Path, where: str, value: Any, low: int, high: int | None = None) -> int:
    """``value``, checked to be an integer (not a bool) in ``[low, high]``."""
    if (
        not isinstance(value, int)
        or isinstance(value, bool)
        or value < low
        or (high is not None and value > high)
    ):
        bounds = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise InvalidArgument(f"{source}: {where} must be an integer {bounds}; got {value!r:.80}")
    return value


def _text(source: Path, where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise InvalidArgument(f"{source}: {where} must be a string; got {value!r:.80}")
    return value


def _strings(source: Path, where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise InvalidArgument(f"{source}: {where} must be a list of strings; got {value!r:.80}")
    return tuple(value)


def _object(source: Path, where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InvalidArgument(f"{source}: {where} must be a JSON object; got {value!r:.80}")
    return value


def _widths(source: Path, where: str, value: Any) -> tuple[int, ...]:
    """Hidden-layer widths, checked against :data:`MAX_HIDDEN_LAYERS` and MAX_LAYER_WIDTH."""
    if not isinstance(value, list) or len(value) > MAX_HIDDEN_LAYERS:
        raise InvalidArgument(
            f"{source}: {where} must be a list of at most {MAX_HIDDEN_LAYERS} layer widths; "
            f"got {value!r:.80}"
        )
    return tuple(
        _integer(source, f"{where}[{i}]", width, 1, MAX_LAYER_WIDTH)
        for i, width in enumerate(value)
    )


def _layer_shapes(sizes: Sequence[int]) -> list[tuple[int, int]]:
    """(fan_out, fan_in) of each layer of an MLP with layer sizes ``sizes``."""
    return list(zip(sizes[1:], sizes[:-1], strict=True))


def _parameter_count(sizes: Sequence[int]) -> int:
    return sum(out * (fan_in + 1) for out, fan_in in _layer_shapes(sizes))


def _check_parameter_count(source: Path, count: int) -> None:
    if count > MAX_PARAMETERS:
        raise InvalidArgument(
            f"{source}: the architecture has {count} weights and biases, above the limit of "
            f"{MAX_PARAMETERS}"
        )


def _check_version(source: Path, version: Any, supported: int) -> None:
    """Reject a file layout newer than ``supported`` (or without an integer version)."""
    if not isinstance(version, int) or isinstance(version, bool) or version > supported:
        raise NetworkMismatch(
            f"{source} uses network file format {version!r}, this fbl_pin reads up to "
            f"{supported}; upgrade fbl_pin or retrain the network"
        )


def _check_made_for(
    source: Path,
    found: tuple[Any, Any, Any],
    expected: tuple[str | None, int | None, str | None],
) -> None:
    """Check the robot, joint count and role a network was saved for.

    Parameters
    ----------
    source : pathlib.Path
        The file, named in the message.
    found : (robot, n_joints, role)
        As read from the file.
    expected : (str or None, int or None, str or None)
        What the caller needs; None accepts anything.

    Raises
    ------
    NetworkMismatch
        At the first value that differs from an expected one.
    """
    for label, wanted, value in zip(("robot", "joint count", "role"), expected, found, strict=True):
        if wanted is not None and wanted != value:
            raise NetworkMismatch(
                f"network {source} was trained for {label} {value!r}, expected {wanted!r}; "
                f"load the network trained for {wanted!r} or train and save a new one"
            )


def _check_robot(robot: Any) -> None:
    """Reject a robot name that is not a non-empty string."""
    if not isinstance(robot, str) or not robot:
        raise InvalidArgument(f"robot must be a non-empty string; got {robot!r}")


def _checked_target(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path, checked to lie in an existing directory."""
    target = Path(path)
    if not target.parent.is_dir():
        raise InvalidArgument(f"cannot save the network: directory {target.parent} does not exist")
    return target


def _metadata_entry(target: Path, document: dict[str, Any]) -> NDArray[Any]:
    """The ``metadata`` entry of ``document``, refused if a reader would refuse it."""
    entry = np.array(json_text(document))
    if entry.nbytes > MAX_METADATA_BYTES:
        raise InvalidArgument(
            f"cannot save the network to {target}: its metadata ({entry.nbytes} bytes) is above "
            f"the limit of {MAX_METADATA_BYTES}; shorten the notes or the training record"
        )
    return entry


# -- NeuralModel (NCTC) files --------------------------------------------------------------
def _fbl_pin_version() -> str:
    try:
        return importlib.metadata.version("fbl_pin")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def save_model(
    model: NeuralModel,
    path: str | os.PathLike[str],
    *,
    robot: str,
    n_joints: int,
    role: str,
    notes: str = "",
) -> Path:
    """Write a fitted model and its provenance to ``path`` atomically.

    Parameters
    ----------
    model : NeuralModel
        A model with fitted scalers (i.e. trained).
    path : str or os.PathLike
        Target file, conventionally ``*.npz``; its directory must exist. An existing file
        is replaced.
    robot : str
        Robot name the network was trained for.
    n_joints : int
        Joint count of that robot.
    role : str
        Lower-case identifier of what the network computes, e.g. ``"nctc"`` or ``"nfl"``.
    notes : str, optional
        Free text stored with the network.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InvalidArgument
        If the model is not fitted, an argument is malformed, the directory does not
        exist, the model is beyond the limits a network file may declare (see the module's
        documentation), or its training record cannot be written as JSON.
    """
    input_scaler, output_scaler = model._scalers()
    _check_robot(robot)
    if not isinstance(n_joints, int) or isinstance(n_joints, bool) or n_joints < 1:
        raise InvalidArgument(f"n_joints must be a positive integer; got {n_joints!r}")
    if not isinstance(role, str) or not _ROLE.match(role):
        raise InvalidArgument(
            f"role must be a lower-case identifier such as 'nctc' or 'nfl'; got {role!r}"
        )
    target = _checked_target(path)
    metadata = ModelMetadata(
        robot=robot,
        n_joints=n_joints,
        role=role,
        feature_names=model.feature_names,
        output_names=model.output_names,
        fbl_pin_version=_fbl_pin_version(),
        created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        created_with=f"Python {platform.python_version()}, NumPy {np.__version__}",
        training=finite_or_none(dict(model.training_info)),
        notes=str(notes),
    )
    document = {
        "format": FORMAT_NAME,
        "metadata": asdict(metadata),
        "architecture": {
            "n_features": model.n_features,
            "input_indices": [list(idx) for idx in model.input_indices],
            "hidden": list(model.hidden),
            "output_activation": model.output_activation,
            "seed": model.seed,
        },
        "scalers": {"input_limit": input_scaler.limit, "output_limit": output_scaler.limit},
    }
    entry = _metadata_entry(target, document)
    try:  # refuse to write what load_model would refuse to read
        written = parse_json(str(entry[()]))
        _metadata(target, written)
        _model_layout(target, written)
    except InvalidArgument as error:
        raise InvalidArgument(f"cannot save the network: {error}") from error
    arrays: _Arrays = {
        "metadata": entry,
        "input_low": np.asarray(input_scaler.low),
        "input_high": np.asarray(input_scaler.high),
        "output_low": np.asarray(output_scaler.low),
        "output_high": np.asarray(output_scaler.high),
    }
    for k, net in enumerate(model.subnetworks):
        for layer in range(net.n_layers):
            arrays[f"net{k}_W{layer}"] = np.array(net.weights(layer))
            arrays[f"net{k}_b{layer}"] = np.array(net.biases(layer))
    return atomic_savez(target, arrays)


def _check_model_file(source: Path, document: dict[str, Any]) -> None:
    """Check that ``document`` describes a NeuralModel file this version can read."""
    if document.get("format") != FORMAT_NAME:
        raise InvalidArgument(f"{source} is not an fbl_pin network file (format {FORMAT_NAME})")
    record = _object(source, "metadata", document.get("metadata"))
    _check_version(source, record.get("format_version"), FORMAT_VERSION)


def _metadata(source: Path, document: dict[str, Any]) -> ModelMetadata:
    """The :class:`ModelMetadata` of a NeuralModel document, every field checked."""
    record = _object(source, "metadata", document.get("metadata"))
    unknown = sorted(set(record) - set(ModelMetadata.__dataclass_fields__))
    if unknown:
        raise InvalidArgument(f"{source}: metadata has unknown field(s) {unknown!r:.120}")
    return ModelMetadata(
        robot=_text(source, "metadata.robot", record.get("robot")),
        n_joints=_integer(source, "metadata.n_joints", record.get("n_joints"), 1, MAX_OUTPUTS),
        role=_text(source, "metadata.role", record.get("role")),
        feature_names=_strings(source, "metadata.feature_names", record.get("feature_names")),
        output_names=_strings(source, "metadata.output_names", record.get("output_names")),
        fbl_pin_version=_text(source, "metadata.fbl_pin_version", record.get("fbl_pin_version")),
        created_utc=_text(source, "metadata.created_utc", record.get("created_utc")),
        created_with=_text(source, "metadata.created_with", record.get("created_with")),
        training=_object(source, "metadata.training", record.get("training", {})),
        notes=_text(source, "metadata.notes", record.get("notes", "")),
        format_version=_integer(
            source, "metadata.format_version", record.get("format_version", FORMAT_VERSION), 1
        ),
    )


def _positive(source: Path, where: str, value: Any) -> float:
    if (
        not isinstance(value, int | float)
        or isinstance(value, bool)
        or not np.isfinite(value)
        or value <= 0
    ):
        raise InvalidArgument(f"{source}: {where} must be a positive number; got {value!r:.80}")
    return float(value)


def _model_layout(source: Path, document: dict[str, Any]) -> _ModelLayout:
    """The checked architecture and scaler limits of a NeuralModel document.

    Raises
    ------
    InvalidArgument
        Naming the first field of the wrong type or beyond the stated limits, or if the
        sub-networks together have more than :data:`MAX_PARAMETERS` weights and biases.
    """
    architecture = _object(source, "architecture", document.get("architecture"))
    n_features = _integer(
        source, "architecture.n_features", architecture.get("n_features"), 1, MAX_FEATURES
    )
    raw = architecture.get("input_indices")
    if not isinstance(raw, list) or not 1 <= len(raw) <= MAX_OUTPUTS:
        raise InvalidArgument(
            f"{source}: architecture.input_indices must be a list of 1 to {MAX_OUTPUTS} "
            f"lists of feature indices; got {raw!r:.80}"
        )
    indices = []
    for k, idx in enumerate(raw):
        where = f"architecture.input_indices[{k}]"
        if not isinstance(idx, list) or not 1 <= len(idx) <= n_features:
            raise InvalidArgument(
                f"{source}: {where} must be a list of 1 to {n_features} feature indices; "
                f"got {idx!r:.80}"
            )
        indices.append(
            tuple(
                _integer(source, f"{where}[{i}]", j, 0, n_features - 1) for i, j in enumerate(idx)
            )
        )
    hidden = _widths(source, "architecture.hidden", architecture.get("hidden"))
    _check_parameter_count(source, sum(_parameter_count([len(idx), *hidden, 1]) for idx in indices))
    scalers = _object(source, "scalers", document.get("scalers"))
    return _ModelLayout(
        n_features=n_features,
        input_indices=tuple(indices),
        hidden=hidden,
        output_activation=_text(
            source, "architecture.output_activation", architecture.get("output_activation")
        ),
        seed=_integer(source, "architecture.seed", architecture.get("seed"), 0),
        input_limit=_positive(source, "scalers.input_limit", scalers.get("input_limit")),
        output_limit=_positive(source, "scalers.output_limit", scalers.get("output_limit")),
    )


def _model_from(
    source: Path,
    document: dict[str, Any],
    archive: NpzReader,
    expected: tuple[str | None, int | None, str | None],
) -> NeuralModel:
    """Build the NeuralModel of a checked NeuralModel file, after the robot/joints/role check."""
    metadata = _metadata(source, document)
    layout = _model_layout(source, document)
    _check_made_for(source, (metadata.robot, metadata.n_joints, metadata.role), expected)
    n_features, indices, hidden = layout.n_features, layout.input_indices, layout.hidden
    shapes: dict[str, tuple[int, ...]] = {
        "input_low": (n_features,),
        "input_high": (n_features,),
        "output_low": (len(indices),),
        "output_high": (len(indices),),
    }
    for k, idx in enumerate(indices):
        for layer, shape in enumerate(_layer_shapes([len(idx), *hidden, 1])):
            shapes[f"net{k}_W{layer}"] = shape
            shapes[f"net{k}_b{layer}"] = shape[:1]
    arrays = _read_entries(source, archive, shapes, "save_model")
    try:
        model = NeuralModel(
            n_features,
            indices,
            hidden=hidden,
            output_activation=layout.output_activation,  # type: ignore[arg-type]
            seed=layout.seed,
            feature_names=metadata.feature_names,
            output_names=metadata.output_names,
        )
        for k, net in enumerate(model.subnetworks):
            parts = []
            for layer in range(net.n_layers):
                parts += [arrays[f"net{k}_W{layer}"].ravel(), arrays[f"net{k}_b{layer}"]]
            net.set_parameters(np.concatenate(parts))
        model.input_scaler = MinMaxScaler(
            arrays["input_low"], arrays["input_high"], layout.input_limit
        )
        model.output_scaler = MinMaxScaler(
            arrays["output_low"], arrays["output_high"], layout.output_limit
        )
    except (KeyError, TypeError, ValueError) as error:  # InvalidArgument is a ValueError
        raise InvalidArgument(
            f"{source} is corrupted: {error}; save the network again with save_model"
        ) from error
    model.training_info = dict(metadata.training)
    model.metadata = metadata
    return model


def read_metadata(path: str | os.PathLike[str]) -> ModelMetadata:
    """Read what a saved network was made for, without building the model.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_model`.

    Returns
    -------
    ModelMetadata

    Raises
    ------
    NetworkNotFound
        If the file does not exist.
    InvalidArgument
        If the file is unreadable or not an fbl_pin network file.
    NetworkMismatch
        If the file was written in a newer format.
    """
    source = Path(path)
    with _opened(source, _MODEL_MISSING, "save_model") as (document, _):
        _check_model_file(source, document)
        return _metadata(source, document)


def load_model(
    path: str | os.PathLike[str],
    *,
    expected_robot: str | None = None,
    expected_joints: int | None = None,
    expected_role: str | None = None,
) -> NeuralModel:
    """Load a model written by :func:`save_model` and check what it was made for.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    expected_robot, expected_joints, expected_role : optional
        When given, the saved robot name, joint count and role must equal them.

    Returns
    -------
    NeuralModel
        The model, bit-identical to the saved one, with ``metadata`` (a
        :class:`ModelMetadata`) and ``training_info`` filled in.

    Raises
    ------
    NetworkNotFound
        If the file does not exist.
    InvalidArgument
        If the file is unreadable, corrupted or not an fbl_pin network file.
    NetworkMismatch
        If the robot, joint count or role differs from what is expected, or the file was
        written in a newer format.
    """
    source = Path(path)
    expected = (expected_robot, expected_joints, expected_role)
    with _opened(source, _MODEL_MISSING, "save_model") as (document, archive):
        _check_model_file(source, document)
        return _model_from(source, document, archive, expected)


# -- AffineNeuralModel (NFL) files ---------------------------------------------------------
def save_affine_model(
    model: AffineNeuralModel,
    path: str | os.PathLike[str],
    *,
    robot: str,
    role: str = "nfl",
) -> Path:
    """Write a trained :class:`AffineNeuralModel` to ``path`` (``.npz``) atomically.

    Parameters
    ----------
    model : AffineNeuralModel
        A model with fitted scalers (i.e. trained).
    path : str or os.PathLike
        Target file; its directory must exist. An existing file is replaced.
    robot : str
        Robot name the network was trained for (its joint count is the model's).
    role : str, optional
        What the network is for, stored with it.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    InvalidArgument
        If the model is not fitted, ``robot`` is empty, the directory does not exist, the
        model is beyond the limits a network file may declare (see the module's
        documentation), or its training record cannot be written as JSON.
    """
    sx, sv, st = model._scalers()
    _check_robot(robot)
    target = _checked_target(path)
    document = {
        "format": AFFINE_FORMAT_NAME,
        "format_version": AFFINE_FORMAT_VERSION,
        "robot": robot,
        "n_joints": model.n_joints,
        "role": role,
        "hidden": list(model.hidden),
        "beta_hidden": list(model.beta_hidden),
        "seed": model.seed,
        "training": finite_or_none(dict(model.training_info)),
    }
    entry = _metadata_entry(target, document)
    try:  # refuse to write what load_affine_model would refuse to read
        _affine_layout(target, parse_json(str(entry[()])))
    except InvalidArgument as error:
        raise InvalidArgument(f"cannot save the network: {error}") from error
    arrays: _Arrays = {"metadata": entry}
    for name, scaler in (("state", sx), ("input", sv), ("output", st)):
        arrays[f"{name}_low"] = np.asarray(scaler.low)
        arrays[f"{name}_high"] = np.asarray(scaler.high)
    for i in range(model.n_joints):
        arrays[f"alpha{i}"] = model.alphas[i].parameters
        arrays[f"beta{i}"] = model.betas[i].parameters
    return atomic_savez(target, arrays)


def _affine_missing(source: Path) -> str:
    return f"train one with `fbl-pin train --role nfl --out {source}`"


def is_affine_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a readable file written by :func:`save_affine_model`.

    Parameters
    ----------
    path : str or os.PathLike
        Any path; a missing or unreadable file is not an affine file.
    """
    source = Path(path)
    try:
        with _opened(source, _affine_missing(source), "save_affine_model") as (document, _):
            return document.get("format") == AFFINE_FORMAT_NAME
    except (NetworkNotFound, InvalidArgument):
        return False


def _affine_layout(source: Path, document: dict[str, Any]) -> _AffineLayout:
    """The checked joint count, layer widths and seed of an AffineNeuralModel document.

    Raises
    ------
    InvalidArgument
        Naming the first field of the wrong type or beyond the stated limits, or if the
        networks together have more than :data:`MAX_PARAMETERS` weights and biases.
    """
    n = _integer(source, "n_joints", document.get("n_joints"), 1, MAX_OUTPUTS)
    hidden = _widths(source, "hidden", document.get("hidden"))
    beta_hidden = _widths(source, "beta_hidden", document.get("beta_hidden"))
    layout = _AffineLayout(
        n_joints=n,
        hidden=hidden,
        beta_hidden=beta_hidden,
        seed=_integer(source, "seed", document.get("seed"), 0),
        alpha_parameters=_parameter_count([2 * n, *hidden, 1]),
        beta_parameters=_parameter_count([n, *beta_hidden, n]),
    )
    _check_parameter_count(source, n * (layout.alpha_parameters + layout.beta_parameters))
    return layout


def _affine_model_from(
    source: Path,
    document: dict[str, Any],
    archive: NpzReader,
    expected: tuple[str | None, int | None, str | None],
) -> AffineNeuralModel:
    """Check an affine file's format, version and robot/joints/role, then build the model."""
    if document.get("format") != AFFINE_FORMAT_NAME:
        raise NetworkMismatch(
            f"{source} holds a {document.get('format')!r} network, not the control-affine NFL "
            "network (α(x) + β(x) v) this controller needs; train one with "
            "`fbl-pin train --role nfl`"
        )
    _check_version(source, document.get("format_version", 0), AFFINE_FORMAT_VERSION)
    robot = _text(source, "robot", document.get("robot"))
    role = _text(source, "role", document.get("role"))
    training = _object(source, "training", document.get("training", {}))
    layout = _affine_layout(source, document)
    n = layout.n_joints
    _check_made_for(source, (robot, n, role), expected)
    shapes: dict[str, tuple[int, ...]] = {
        "state_low": (2 * n,),
        "state_high": (2 * n,),
        "input_low": (n,),
        "input_high": (n,),
        "output_low": (n,),
        "output_high": (n,),
    }
    for i in range(n):
        shapes[f"alpha{i}"] = (layout.alpha_parameters,)
        shapes[f"beta{i}"] = (layout.beta_parameters,)
    arrays = _read_entries(source, archive, shapes, "save_affine_model")
    try:
        model = AffineNeuralModel(
            n, hidden=layout.hidden, beta_hidden=layout.beta_hidden, seed=layout.seed
        )
        for i in range(n):
            model.alphas[i].set_parameters(arrays[f"alpha{i}"])
            model.betas[i].set_parameters(arrays[f"beta{i}"])
        model.state_scaler = MinMaxScaler(arrays["state_low"], arrays["state_high"])
        model.input_scaler = MinMaxScaler(arrays["input_low"], arrays["input_high"])
        model.output_scaler = MinMaxScaler(arrays["output_low"], arrays["output_high"])
    except (KeyError, TypeError, ValueError) as error:  # InvalidArgument is a ValueError
        raise InvalidArgument(
            f"{source} is corrupted: {error}; save the network again with save_affine_model"
        ) from error
    model.training_info = dict(training)
    model.metadata = {"robot": robot, "n_joints": n, "role": role}
    return model


def load_affine_model(
    path: str | os.PathLike[str],
    *,
    expected_robot: str | None = None,
    expected_joints: int | None = None,
    expected_role: str | None = "nfl",
) -> AffineNeuralModel:
    """Load a model written by :func:`save_affine_model` and check what it was made for.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.npz`` file.
    expected_robot, expected_joints, expected_role : optional
        When not None, the saved robot name, joint count and role must equal them.

    Returns
    -------
    AffineNeuralModel
        The model, bit-identical to the saved one, with ``metadata`` (robot, joint count,
        role) and ``training_info`` filled in.

    Raises
    ------
    NetworkNotFound
        If there is no file at ``path``.
    NetworkMismatch
        If the file holds another kind of network (e.g. an NCTC network), or the robot,
        joint count or role differs from the expected one, or the file was written in a
        newer format.
    InvalidArgument
        If the file is unreadable or corrupted.
    """
    source = Path(path)
    expected = (expected_robot, expected_joints, expected_role)
    with _opened(source, _affine_missing(source), "save_affine_model") as (document, archive):
        return _affine_model_from(source, document, archive, expected)


# -- either kind ---------------------------------------------------------------------------
def load_network(
    path: Path, *, robot: str, n_joints: int, role: Literal["nctc", "nfl", "nfl-literal"]
) -> NeuralModel | AffineNeuralModel:
    """The network saved at ``path``, checked to be a ``role`` network for ``robot``.

    Parameters
    ----------
    path : Path
        File written by ``fbl-pin train`` (or ``save_model``, ``save_affine_model``).
    robot : str
        Name of the robot the network must have been trained for.
    n_joints : int
        Its number of joints.
    role : {"nctc", "nfl", "nfl-literal"}
        An NCTC network (a :class:`NeuralModel`), a control-affine NFL network (an
        :class:`AffineNeuralModel`) or the literal NFL's black-box network (a
        :class:`NeuralModel` on ``[q, q̇, v]``).

    Returns
    -------
    NeuralModel or AffineNeuralModel
        The loaded model, of the kind ``role`` needs.

    Raises
    ------
    NetworkNotFound
        If there is no file at ``path`` (the message says how to train one).
    NetworkMismatch
        If the file holds the other kind of network, or one trained for another robot.
    InvalidArgument
        If the file is unreadable or corrupted.
    """
    source = Path(path)
    expected = (robot, n_joints, role)
    missing = f"train one with `fbl-pin train --robot {robot} --role {role} --out {source}`"
    if role == "nfl":
        with _opened(source, missing, "save_affine_model") as (document, archive):
            return _affine_model_from(source, document, archive, expected)
    with _opened(source, missing, "save_model") as (document, archive):
        if document.get("format") == AFFINE_FORMAT_NAME:
            raise NetworkMismatch(
                f"{source} holds a control-affine NFL network; an NCTC controller needs an NCTC "
                "network: use --controller nfl with it, or train one with "
                "`fbl-pin train --role nctc`"
            )
        _check_model_file(source, document)
        return _model_from(source, document, archive, expected)
