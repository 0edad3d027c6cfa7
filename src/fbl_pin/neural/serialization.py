"""Saving and loading a :class:`~fbl_pin.neural.NeuralModel` as one ``.npz`` file.

The file is a NumPy zip archive readable without pickle: one array per weight matrix and
bias vector, and a ``metadata`` entry holding a JSON document with the architecture,
scalers, input selection, names and provenance (robot, joint count, role, seeds, fbl_pin
version, creation time). It is written to a temporary file in the same directory and then
renamed over the target, so an interrupted save never leaves a truncated network behind.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import re
import zipfile
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_savez
from ..exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from .model import NeuralModel
from .scaling import MinMaxScaler

FORMAT_NAME = "fbl_pin.neural_model"
FORMAT_VERSION = 1
_ROLE = re.compile(r"^[a-z][a-z0-9_\-]*$")


@dataclass(frozen=True)
class ModelMetadata:
    """What a saved network was made for, and by what.

    Attributes
    ----------
    robot : str
        Name of the robot whose data trained the network.
    n_joints : int
        Number of joints of that robot.
    role : str
        What the network computes, e.g. ``"nctc"`` (neural computed torque, features
        ``[q, q̇, q̈]``) or ``"nfl"`` (neuro feedback linearization, ``[q, q̇, v]``).
    feature_names, output_names : tuple of str
        Input layout and outputs of the model.
    fbl_pin_version : str
        Version of fbl_pin that wrote the file.
    created_utc : str
        ISO 8601 creation time (UTC).
    created_with : str
        Python and NumPy versions that wrote the file.
    training : dict
        The model's ``training_info`` (method, training seed, model seed, losses, ...).
    notes : str
        Free text given to :func:`save_model`.
    format_version : int
        Version of the file layout.
    """

    robot: str
    n_joints: int
    role: str
    feature_names: tuple[str, ...]
    output_names: tuple[str, ...]
    fbl_pin_version: str
    created_utc: str
    created_with: str
    training: dict[str, Any] = field(default_factory=dict)
    notes: str = ""
    format_version: int = FORMAT_VERSION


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
        If the model is not fitted, an argument is malformed, or the directory does not
        exist.
    """
    input_scaler, output_scaler = model._scalers()
    if not isinstance(robot, str) or not robot:
        raise InvalidArgument(f"robot must be a non-empty string; got {robot!r}")
    if not isinstance(n_joints, int) or isinstance(n_joints, bool) or n_joints < 1:
        raise InvalidArgument(f"n_joints must be a positive integer; got {n_joints!r}")
    if not isinstance(role, str) or not _ROLE.match(role):
        raise InvalidArgument(
            f"role must be a lower-case identifier such as 'nctc' or 'nfl'; got {role!r}"
        )
    target = Path(path)
    if not target.parent.is_dir():
        raise InvalidArgument(f"cannot save the network: directory {target.parent} does not exist")
    metadata = ModelMetadata(
        robot=robot,
        n_joints=n_joints,
        role=role,
        feature_names=model.feature_names,
        output_names=model.output_names,
        fbl_pin_version=_fbl_pin_version(),
        created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        created_with=f"Python {platform.python_version()}, NumPy {np.__version__}",
        training=dict(model.training_info),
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
    arrays: dict[str, np.ndarray] = {
        "metadata": np.array(json.dumps(document)),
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


def _read(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    source = Path(path)
    if not source.is_file():
        raise NetworkNotFound(
            f"no network file at {source}; train a model and write it with save_model "
            "(or `fbl-pin train --out PATH`)"
        )
    try:
        with np.load(source, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise InvalidArgument(
            f"{source} is not a readable fbl_pin network file ({error}); save it again with "
            f"save_model"
        ) from error
    if not isinstance(arrays, dict) or "metadata" not in arrays:
        raise InvalidArgument(f"{source} is not an fbl_pin network file: no metadata entry")
    try:
        document = json.loads(str(arrays["metadata"][()]))
    except (ValueError, TypeError, IndexError) as error:
        raise InvalidArgument(f"{source} has corrupted metadata ({error})") from error
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise InvalidArgument(f"{source} is not an fbl_pin network file (format {FORMAT_NAME})")
    version = document.get("metadata", {}).get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise NetworkMismatch(
            f"{source} uses network file format {version!r}, this fbl_pin reads up to "
            f"{FORMAT_VERSION}; upgrade fbl_pin or retrain the network"
        )
    return document, arrays


def _metadata(document: dict[str, Any]) -> ModelMetadata:
    raw = dict(document["metadata"])
    raw["feature_names"] = tuple(raw["feature_names"])
    raw["output_names"] = tuple(raw["output_names"])
    return ModelMetadata(**raw)


def read_metadata(path: str | os.PathLike[str]) -> ModelMetadata:
    """Read what a saved network was made for, without building the model.

    Raises
    ------
    NetworkNotFound
        If the file does not exist.
    InvalidArgument
        If the file is unreadable or not an fbl_pin network file.
    NetworkMismatch
        If the file was written in a newer format.
    """
    document, _ = _read(path)
    try:
        return _metadata(document)
    except (KeyError, TypeError) as error:
        raise InvalidArgument(f"{path} has corrupted metadata ({error!r})") from error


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
    document, arrays = _read(path)
    try:
        metadata = _metadata(document)
        architecture = document["architecture"]
        scalers = document["scalers"]
    except (KeyError, TypeError) as error:
        raise InvalidArgument(f"{path} has corrupted metadata ({error!r})") from error
    for label, expected, found in (
        ("robot", expected_robot, metadata.robot),
        ("joint count", expected_joints, metadata.n_joints),
        ("role", expected_role, metadata.role),
    ):
        if expected is not None and expected != found:
            raise NetworkMismatch(
                f"network {path} was trained for {label} {found!r}, expected {expected!r}; "
                f"load the network trained for {expected!r} or train and save a new one"
            )
    try:
        model = NeuralModel(
            int(architecture["n_features"]),
            architecture["input_indices"],
            hidden=tuple(architecture["hidden"]),
            output_activation=architecture["output_activation"],
            seed=int(architecture["seed"]),
            feature_names=metadata.feature_names,
            output_names=metadata.output_names,
        )
        for k, net in enumerate(model.subnetworks):
            parts = []
            for layer in range(net.n_layers):
                weights, bias = arrays[f"net{k}_W{layer}"], arrays[f"net{k}_b{layer}"]
                if weights.shape != net.weights(layer).shape or bias.shape != (weights.shape[0],):
                    raise InvalidArgument(
                        f"layer {layer} of sub-network {k} has shape {weights.shape}, expected "
                        f"{net.weights(layer).shape}"
                    )
                parts += [weights.ravel(), bias]
            net.set_parameters(np.concatenate(parts))
        model.input_scaler = MinMaxScaler(
            arrays["input_low"], arrays["input_high"], float(scalers["input_limit"])
        )
        model.output_scaler = MinMaxScaler(
            arrays["output_low"], arrays["output_high"], float(scalers["output_limit"])
        )
        if (model.input_scaler.n_features, model.output_scaler.n_features) != (
            model.n_features,
            model.n_outputs,
        ):
            raise InvalidArgument("scaler sizes do not match the architecture")
    except (KeyError, TypeError, ValueError) as error:
        raise InvalidArgument(
            f"{path} is corrupted: {error}; save the network again with save_model"
        ) from error
    model.training_info = dict(metadata.training)
    model.metadata = metadata
    return model
