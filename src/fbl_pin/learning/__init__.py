"""Experiments on a plant and the training recipes of the neural controllers.

Above the simulation layer: the data of a neural controller are *measured* by running a
model-free PD loop on a plant (:mod:`~fbl_pin.learning.experiment`, with the references of
:mod:`~fbl_pin.learning.excitation`), then a network is trained on them
(:mod:`~fbl_pin.learning.recipes`: the library's default recipe and the thesis's), and
trained networks are cached by recipe, seed and data (:mod:`~fbl_pin.learning.network_cache`).
"""

from .envelope import OperatingEnvelope, envelope_data
from .excitation import MultiSine, QuinticMoves, back_and_forth, noisy_sine
from .experiment import (
    DEFAULT_SAMPLES,
    MAX_TRAINING_SAMPLES,
    PlantData,
    collect_plant_data,
    default_excitation_gains,
    differentiate,
    nctc_data,
    nfl_data,
)
from .recipes import (
    DEFAULT_BACKPROP_EPOCHS,
    DEFAULT_NCTC_ITERATIONS,
    DEFAULT_NFL_ITERATIONS,
    THESIS_RECIPE,
    THESIS_RECIPE_WITH_BIASES,
    train_literal_nfl,
    train_nctc,
    train_nfl,
)

__all__ = [
    "DEFAULT_BACKPROP_EPOCHS",
    "DEFAULT_NCTC_ITERATIONS",
    "DEFAULT_NFL_ITERATIONS",
    "DEFAULT_SAMPLES",
    "MAX_TRAINING_SAMPLES",
    "THESIS_RECIPE",
    "THESIS_RECIPE_WITH_BIASES",
    "MultiSine",
    "OperatingEnvelope",
    "PlantData",
    "QuinticMoves",
    "back_and_forth",
    "collect_plant_data",
    "default_excitation_gains",
    "differentiate",
    "envelope_data",
    "nctc_data",
    "nfl_data",
    "noisy_sine",
    "train_literal_nfl",
    "train_nctc",
    "train_nfl",
]
