"""Neural networks of the neural controllers: MLP, scaling, training, files (thesis §3.3, §3.5).

Models only, in pure numpy (plus a CasADi export): nothing here runs a plant. The NCTC and
NFL controllers are built on :class:`NeuralModel` and :class:`AffineNeuralModel`; measuring
data on a plant and the training recipes live in :mod:`fbl_pin.learning`.

Modules: :mod:`~fbl_pin.neural.network` (the MLP), :mod:`~fbl_pin.neural.scaling`,
:mod:`~fbl_pin.neural.inputs` (feature layout), :mod:`~fbl_pin.neural.envelope` (where a
network was trained), :mod:`~fbl_pin.neural.model` and
:mod:`~fbl_pin.neural.affine` (the two models), :mod:`~fbl_pin.neural.metadata`
(provenance of a saved model), :mod:`~fbl_pin.neural.training` (the protocol every trainer
follows and its report), :mod:`~fbl_pin.neural.levenberg_marquardt` (the shared LM
iteration), :mod:`~fbl_pin.neural.model_training` and
:mod:`~fbl_pin.neural.affine_training` (the trainers),
:mod:`~fbl_pin.neural.pattern_training` (the thesis's pattern-by-pattern back-propagation,
eq. 3.8-3.12), :mod:`~fbl_pin.neural.serialization`
(the network files of both models).
"""

from .affine import AffineNeuralModel
from .affine_training import train_affine_levenberg_marquardt
from .envelope import ENVELOPE_MARGIN, EnvelopeMonitor
from .inputs import joint_feature_names, nctc_input_indices
from .metadata import ModelMetadata
from .model import NeuralModel
from .model_training import train_backprop, train_levenberg_marquardt
from .network import MLP, bipolar_sigmoid
from .pattern_training import train_pattern_backprop
from .scaling import MinMaxScaler
from .serialization import (
    is_affine_file,
    load_affine_model,
    load_model,
    load_network,
    read_metadata,
    save_affine_model,
    save_model,
)
from .training import TrainingReport

__all__ = [  # noqa: RUF022 (plain sorted order, which tests/test_neural.py checks)
    "AffineNeuralModel",
    "ENVELOPE_MARGIN",
    "EnvelopeMonitor",
    "MLP",
    "MinMaxScaler",
    "ModelMetadata",
    "NeuralModel",
    "TrainingReport",
    "bipolar_sigmoid",
    "is_affine_file",
    "joint_feature_names",
    "load_affine_model",
    "load_model",
    "load_network",
    "nctc_input_indices",
    "read_metadata",
    "save_affine_model",
    "save_model",
    "train_affine_levenberg_marquardt",
    "train_backprop",
    "train_levenberg_marquardt",
    "train_pattern_backprop",
]
