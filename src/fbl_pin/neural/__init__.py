"""Neural networks of the neural controllers: MLP, scaling, training, save/load (thesis §3.3, §3.5).

Pure numpy (plus a CasADi export); the NCTC and NFL controllers are built on top of
:class:`NeuralModel`.
"""

from .inputs import joint_feature_names, nctc_input_indices
from .model import NeuralModel
from .network import MLP, bipolar_sigmoid
from .scaling import MinMaxScaler
from .serialization import ModelMetadata, load_model, read_metadata, save_model
from .training import TrainingReport, train_backprop, train_levenberg_marquardt

__all__ = [
    "MLP",
    "MinMaxScaler",
    "ModelMetadata",
    "NeuralModel",
    "TrainingReport",
    "bipolar_sigmoid",
    "joint_feature_names",
    "load_model",
    "nctc_input_indices",
    "read_metadata",
    "save_model",
    "train_backprop",
    "train_levenberg_marquardt",
]
