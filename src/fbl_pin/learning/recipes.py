"""Training recipes of the neural controllers: from a plant to a trained network.

:func:`train_nctc` and :func:`train_nfl` go from a plant (a robot's Pinocchio plant, or any
:class:`~fbl_pin.Plant`) to a trained network in one call: measured data as in
``fbl_pin.learning.experiment``, then training. Their defaults reach, on the thesis's
two-link arm with the thesis's quintic, a maximum tracking error of about 3e-4 rad (NCTC)
and 3e-4 / 6e-4 rad (NFL with feed-forward).

Two recipes: ``recipe="default"`` (the library's: Levenberg–Marquardt, linear output layer,
biases, interval-centred differences) and ``recipe="thesis"`` (:data:`THESIS_RECIPE`, the
thesis's own training as far as the thesis states it; ``ThesisRecipe`` names every
choice it leaves open and where each was inferred from), for NCTC and for both readings of
NFL (:func:`train_nfl`, :func:`train_literal_nfl`: the thesis's black-box network
``(q, q̇, v) → τ``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from .._validation import check_choice, check_count
from ..controllers.literal_nfl import literal_nfl_feature_names
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import (
    AffineNeuralModel,
    NeuralModel,
    TrainingReport,
    joint_feature_names,
    nctc_input_indices,
    train_affine_levenberg_marquardt,
    train_backprop,
    train_levenberg_marquardt,
)
from ..neural.inputs import InputSelection
from ..neural.pattern_training import train_pattern_backprop
from ..robot import Robot
from ..sim import Plant
from .envelope import EnvelopeSpec, as_envelope, envelope_data
from .experiment import DEFAULT_SAMPLES, Differences, PlantData, nctc_data, nfl_data

Method = Literal["lm", "backprop"]
#: The training recipes: the library's default and the thesis's.
Recipe = Literal["default", "thesis"]
RECIPES: tuple[str, ...] = ("default", "thesis")


@dataclass(frozen=True)
class ThesisRecipe:
    """The thesis's training of NCTC and NFL (§3.3, §3.5, §4.5), each open choice named.

    The same settings train the thesis's NFL network (``thesis_nfl_model``,
    :func:`train_nfl` and :func:`train_literal_nfl` with ``recipe="thesis"``, whose
    docstrings name the NFL's own open choices: sub-networks, inputs, what v is). For
    NCTC, stated by the thesis:

    - two sub-networks, one per joint torque, each 10-5-1 (§3.3.1), with the inputs of
      eq. 3.21-3.22 (:func:`~fbl_pin.neural.nctc_input_indices`, §3.5);
    - the bipolar sigmoid Γ in every layer, the output layer included (eq. 3.6-3.7, 3.9);
      since Γ only reaches ±1 asymptotically, the torques are scaled to ±0.9, inside
      (−1, 1) (§3.5 says only "the approximate range of ±1");
    - pattern-by-pattern back-propagation, eq. 3.8-3.12, with a fixed learning rate until
      the error reaches "some specified value" (§3.3;
      :func:`~fbl_pin.neural.pattern_training.train_pattern_backprop`);
    - velocities and accelerations from backward differences at each sampling instant
      (§3.5: ``differences="backward"`` of :func:`~fbl_pin.learning.collect_plant_data`);
    - 10,000 training samples (§4.5, "ten thousand data points", read as the size of every
      training set).

    Left open, chosen here:

    ``biases``
        Eq. 3.6-3.7 have none, so none by default (False; §3.3). Without them the
        network cannot reach the thesis's accuracy (every layer is odd, so the network
        gives the middle of the torque range at the middle of the input box):
        :data:`THESIS_RECIPE_WITH_BIASES` brings link 1 within it (see its comment).
    ``learning_rate``, ``error_goal``, ``max_epochs``
        The thesis gives no values (§3.3): η = 0.05, an MSE goal of 5e-5 in scaled units,
        at most 100 epochs (the goal is not reached in 100 epochs on the two-link data, so
        the epoch budget is what ends training).
    ``shuffle``
        Pattern order: "repeated with a different set of training pair" (§3.3) is read
        as a seeded random order each epoch.
    excitation
        "An excitation function generator generates a trajectory" (§3.5, Fig. 3.5): the
        library's random quintic moves through the PD loop (:func:`nctc_data`).
    initial weights
        Not stated: the library's seeded Glorot-uniform draw.
    """

    hidden: tuple[int, ...] = (10, 5)
    learning_rate: float = 0.05
    error_goal: float = 5e-5
    max_epochs: int = 100
    biases: bool = False
    shuffle: bool = True
    differences: Differences = "backward"
    samples: int = DEFAULT_SAMPLES

    def to_dict(self) -> dict[str, Any]:
        """The recipe as JSON-ready values."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in asdict(self).items()
        }


#: The thesis recipe (``fbl_pin.learning.recipes.ThesisRecipe``'s defaults).
THESIS_RECIPE = ThesisRecipe()
#: The thesis recipe with the one change that brings it near the thesis's NCTC accuracy
#: (4.5e-3 rad): biases, and a longer budget (300 epochs, MSE goal 1e-5). Bias-free, the
#: fit stalls at 13.5 / 8.8 N m RMS after 100 epochs (tracking 0.029 / 0.12 rad, seed 0).
#: With biases, 300 epochs: 1.6 / 0.8 N m RMS, tracking 3.7e-3 / 7.3e-3 rad: link 1 within
#: the thesis's figure, link 2 not. The tracking error is not monotone in the fit: one
#: 200-epoch run with other presentation orders reached 2.1e-3 / 3.9e-3 rad at a worse fit
#: (1.8 / 0.9 N m), because what the loop needs is the learned inertia ∂τ̂/∂q̈, which
#: pattern back-propagation on the torque error does not control. Over seeds (initial
#: weights and pattern order; studies.thesis.thesis_recipe_seeds) seeds 0-7 give a median
#: of 6.8e-3 / 1.1e-2 rad, the best 2.8e-3 / 5.4e-3: 0 of 8 within. The smallest named
#: change that reaches the figure: the same network trained by Levenberg–Marquardt on
#: interval-centred differences (1.35e-3 / 2.49e-3, seeds 0-2 all within); the library
#: default (also a linear output) gives 3.2e-4 / 4.3e-4.
THESIS_RECIPE_WITH_BIASES = ThesisRecipe(biases=True, max_epochs=300, error_goal=1e-5)


def check_recipe(recipe: Any) -> Recipe:
    """``recipe`` if it names a recipe, else :class:`~fbl_pin.exceptions.InvalidArgument`."""
    if recipe not in RECIPES:
        raise InvalidArgument(f"recipe must be one of {RECIPES}; got {recipe!r}")
    return recipe


def thesis_model(n: int, seed: int, recipe: ThesisRecipe = THESIS_RECIPE) -> NeuralModel:
    """An untrained NCTC model as the thesis builds it: bipolar throughout, biases zero."""
    return _thesis_network(n, nctc_input_indices(n), joint_feature_names(n), seed, recipe)


def thesis_nfl_model(n: int, seed: int, recipe: ThesisRecipe = THESIS_RECIPE) -> NeuralModel:
    """An untrained NFL network as the thesis states it (§4.5): ``(q, q̇, v) → τ``.

    One 10-5-1 sub-network per joint torque (the thesis's only stated architecture,
    §3.3.1), each seeing all ``3 n`` inputs ``q1 .. qn dq1 .. dqn v1 .. vn`` (§4.5 lists
    "the position, velocity and the external reference input v" with no per-link choice,
    unlike §3.5 for NCTC), the bipolar sigmoid in every layer and the biases zero
    (eq. 3.6-3.7); see :func:`train_nfl`.
    """
    return _thesis_network(n, [tuple(range(3 * n))] * n, literal_nfl_feature_names(n), seed, recipe)


def _thesis_network(
    n: int,
    input_indices: Sequence[tuple[int, ...]],
    feature_names: Sequence[str],
    seed: int,
    recipe: ThesisRecipe,
) -> NeuralModel:
    """``n`` bipolar sub-networks of ``3 n`` features, biases zero unless the recipe has them."""
    model = NeuralModel(
        3 * n,
        input_indices,
        hidden=recipe.hidden,
        output_activation="bipolar",
        seed=seed,
        feature_names=feature_names,
        output_names=[f"tau{i + 1}" for i in range(n)],
    )
    if not recipe.biases:
        for net in model.subnetworks:
            theta = net.parameters
            for layer in range(net.n_layers):
                start = sum(
                    a * b + b
                    for a, b in zip(
                        net.layer_sizes[:layer], net.layer_sizes[1 : layer + 1], strict=True
                    )
                )
                fan_in, fan_out = net.layer_sizes[layer], net.layer_sizes[layer + 1]
                theta[start + fan_in * fan_out : start + fan_in * fan_out + fan_out] = 0.0
            net.set_parameters(theta)
    return model


def train_thesis_nctc(
    model: NeuralModel,
    data: PlantData,
    *,
    seed: int = 0,
    recipe: ThesisRecipe = THESIS_RECIPE,
    max_epochs: int | None = None,
    progress: bool = False,
) -> TrainingReport:
    """Train ``model`` on ``data`` by the thesis's pattern back-propagation (in place).

    Also the fine-tuning of a trained thesis network on new data (thesis §5.1, "after
    training on new mass change data"): the model keeps its weights and scalers and
    training continues from them.
    """
    return _train_thesis(
        model,
        data.nctc_features(),
        data,
        seed=seed,
        recipe=recipe,
        max_epochs=max_epochs,
        progress=progress,
    )


#: What ``v`` is in the NFL data (thesis §4.5, :func:`train_nfl`): the acceleration each
#: torque realised (the library's reading, role ``nfl``) or the PD output (the literal one).
NflReading = Literal["acceleration", "pd-output"]


def thesis_nfl_features(data: PlantData, reading: NflReading) -> NDArray[np.float64]:
    """Inputs ``[q, q̇, v]`` of the thesis's NFL network for the reading of ``v``.

    ``"acceleration"``: ``v = q̈``, the acceleration each torque realised (from the data's
    differences); ``"pd-output"``: ``v`` the PD loop's output (= τ, the thesis's literal
    "the output of the PD controller v is taken to be equal to the torque value", §4.5).
    """
    if reading == "acceleration":
        return np.hstack([data.q, data.dq, data.ddq])
    if reading == "pd-output":
        return literal_nfl_features(data)
    raise InvalidArgument(f"reading must be 'acceleration' or 'pd-output'; got {reading!r}")


def train_thesis_nfl(
    model: NeuralModel,
    data: PlantData,
    reading: NflReading,
    *,
    seed: int = 0,
    recipe: ThesisRecipe = THESIS_RECIPE,
    max_epochs: int | None = None,
    progress: bool = False,
) -> TrainingReport:
    """Train the thesis's NFL network ``thesis_nfl_model`` on ``data`` (in place).

    The same pattern back-propagation as :func:`train_thesis_nctc` on the inputs
    :func:`thesis_nfl_features` (``reading`` says what ``v`` is) and the torques.
    """
    report = _train_thesis(
        model,
        thesis_nfl_features(data, reading),
        data,
        seed=seed,
        recipe=recipe,
        max_epochs=max_epochs,
        progress=progress,
    )
    model.training_info["reading"] = (
        "literal: v = PD output = tau" if reading == "pd-output" else "v = realised acceleration"
    )
    return report


def _train_thesis(
    model: NeuralModel,
    features: NDArray[np.float64],
    data: PlantData,
    *,
    seed: int,
    recipe: ThesisRecipe,
    max_epochs: int | None,
    progress: bool,
) -> TrainingReport:
    """Pattern back-propagation of ``recipe`` on ``features`` → ``data.tau``, recorded."""
    report = train_pattern_backprop(
        model,
        features,
        data.tau,
        learning_rate=recipe.learning_rate,
        error_goal=recipe.error_goal,
        max_epochs=recipe.max_epochs if max_epochs is None else max_epochs,
        biases=recipe.biases,
        shuffle=recipe.shuffle,
        seed=seed,
        progress=progress,
    )
    model.training_info["recipe"] = {"name": "thesis", **recipe.to_dict()}
    model.training_info["data"] = dict(data.info)
    return report


#: LM iterations of the NCTC default (200 leaves ~1.5e-3 rad of tracking error, 500 ~3e-4).
DEFAULT_NCTC_ITERATIONS = 500
#: Back-propagation epochs of the NCTC default (1000: tracking 7.8e-3 / 1.3e-2 rad).
DEFAULT_BACKPROP_EPOCHS = 1000
#: LM iterations of the NFL default.
DEFAULT_NFL_ITERATIONS = 300


def _checked_iterations(iterations: int | None) -> int | None:
    """``iterations`` of a recipe: None (the recipe's default) or an integer of at least 1.

    Raises
    ------
    InvalidArgument
        For 0, a negative number or a non-integer (0 would otherwise train nothing).
    """
    return None if iterations is None else check_count("iterations", iterations, 1)


def train_nctc(
    plant: Robot | Plant,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    method: Method = "lm",
    hidden: Sequence[int] = (10, 5),
    iterations: int | None = None,
    data: PlantData | None = None,
    excitation_gains: Gains | None = None,
    progress: bool = False,
    envelope: EnvelopeSpec | None = None,
    recipe: Recipe = "default",
    start_from: NeuralModel | None = None,
    inputs: InputSelection = "thesis",
) -> tuple[NeuralModel, TrainingReport]:
    """Measure NCTC data on ``plant`` and train the network (thesis §3.5).

    Parameters
    ----------
    plant : Robot or Plant
        The true arm (a robot stands for its Pinocchio plant; a :class:`~fbl_pin.Plant`,
        e.g. :class:`~fbl_pin.MuJoCoPlant`, measures the data on its own engine); for
        retraining after a mass change pass the changed plant.
    seed : int
        Seed of the excitation, the initial weights and the validation split.
    samples : int
        Training samples (the thesis uses 10,000).
    method : {"lm", "backprop"}
        Levenberg–Marquardt (default) or back-propagation with momentum.
    hidden : sequence of int
        Hidden layers of each joint's sub-network; the thesis's (10, 5) by default.
    iterations : int, optional
        LM iterations (500 by default) or back-propagation epochs (1000 by default: at
        300 epochs the network's torque error, ~3 N m RMS, still destabilises the loop).
    data : PlantData, optional
        Use these measurements instead of running :func:`~fbl_pin.nctc_data`.
    excitation_gains : Gains, optional
        PD gains of the data experiment; by default
        ``default_excitation_gains``: ω_n = 30 rad/s on the
        two-link arm, scaled per joint by the joint's inertia on arms with small link
        inertias such as the UR5's wrist (the sampled PD loop needs K_v dt < 2 λ_min(M)).
    progress : bool
        Show a progress bar.
    envelope : OperatingEnvelope, Trajectory or sequence of Trajectory, optional
        The operating envelope the data must cover: per-joint ranges of q [rad], q̇ [rad/s]
        and q̈ [rad/s²] (:class:`~fbl_pin.OperatingEnvelope`), or the
        trajectories to serve (their box, :meth:`OperatingEnvelope.covering
        <fbl_pin.OperatingEnvelope.covering>`). The data then come from
        ``envelope_data`` (unless ``data`` is given) and
        ``model.training_info["envelope"]`` holds the box and the coverage of each input
        (:meth:`OperatingEnvelope.coverage
        <fbl_pin.OperatingEnvelope.coverage>`, plus ``"box"``). Without
        it the default excitation of :func:`~fbl_pin.nctc_data` is used.
    recipe : {"default", "thesis"}
        ``"thesis"``: the thesis's network and training (``ThesisRecipe``): bipolar
        output, no biases, pattern back-propagation, backward-difference data of
        ``samples`` samples; ``method``, ``hidden`` and ``envelope`` must then keep their
        defaults and ``iterations`` is the epoch budget.
    start_from : NeuralModel, optional
        Fine-tune instead of training from scratch: a copy of this trained network (its
        weights *and* its input/output scaling, so that the weights keep their meaning)
        is trained further on the new data by the recipe's method (LM, back-propagation or
        the thesis's pattern back-propagation). This is the thesis's reading of
        retraining, "after training on new mass change data" (§5.1); ``start_from`` is
        not modified. Its architecture must be the recipe's.
    inputs : {"thesis", "all"}
        The features each joint's network sees (``fbl_pin.neural.nctc_input_indices``):
        the thesis's selection, which hides the last joint's own velocity from its network
        (rigid-body dynamics do not depend on it), or all ``[q, q̇, q̈]``, for an arm whose
        last joint has friction (it depends on that velocity) or another structure the
        selection assumes away. Default recipe only, and not with ``start_from`` (whose
        inputs are its own).

    Returns
    -------
    model : NeuralModel
    report : TrainingReport
    """
    if method not in ("lm", "backprop"):
        raise InvalidArgument(f"method must be 'lm' or 'backprop'; got {method!r}")
    iterations = _checked_iterations(iterations)
    n = plant.nq
    check_choice("inputs", inputs, ("thesis", "all"), "the features of each joint's network")
    indices = nctc_input_indices(n, inputs)
    if inputs != "thesis" and start_from is not None:
        raise InvalidArgument(
            "inputs applies to a network trained from scratch; start_from keeps its own "
            "inputs: leave inputs='thesis'"
        )
    if check_recipe(recipe) == "thesis":
        if method != "lm" or tuple(hidden) != (10, 5) or envelope is not None:
            raise InvalidArgument(
                "recipe='thesis' fixes the method, the hidden layers and the excitation: "
                "leave method, hidden and envelope at their defaults"
            )
        if inputs != "thesis":
            raise InvalidArgument("recipe='thesis' fixes the inputs: leave inputs='thesis'")
        if data is None:
            data = nctc_data(
                plant,
                seed=seed,
                samples=samples,
                gains=excitation_gains,
                differences=THESIS_RECIPE.differences,
            )
        if data.n_joints != n:
            raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
        thesis = thesis_model(n, seed) if start_from is None else _copy_of(start_from, n)
        return thesis, train_thesis_nctc(
            thesis, data, seed=seed, max_epochs=iterations, progress=progress
        )
    box = None if envelope is None else as_envelope(envelope, n)
    if data is None and box is not None:
        data = envelope_data(plant, box, seed=seed, samples=samples, gains=excitation_gains)
    elif data is None:
        data = nctc_data(plant, seed=seed, samples=samples, gains=excitation_gains)
    if data.n_joints != n:
        raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
    model = (
        NeuralModel(
            3 * n,
            indices,
            hidden=hidden,
            seed=seed,
            feature_names=joint_feature_names(n),
            output_names=[f"tau{i + 1}" for i in range(n)],
        )
        if start_from is None
        else _copy_of(start_from, n)
    )
    if method == "lm":
        report = train_levenberg_marquardt(
            model,
            data.nctc_features(),
            data.tau,
            max_iterations=DEFAULT_NCTC_ITERATIONS if iterations is None else iterations,
            seed=seed,
            progress=progress,
        )
    else:
        report = train_backprop(
            model,
            data.nctc_features(),
            data.tau,
            epochs=DEFAULT_BACKPROP_EPOCHS if iterations is None else iterations,
            learning_rate=0.01,
            batch_size=32,
            momentum=0.9,
            patience=30,
            seed=seed,
            progress=progress,
        )
    model.training_info["data"] = dict(data.info)
    if box is not None:
        model.training_info["envelope"] = {
            "box": box.to_dict(),
            **box.coverage(data.nctc_features()),
        }
    return model, report


def _copy_of(model: Any, n: int) -> NeuralModel:
    """A deep copy of a trained NCTC network of ``n`` joints to fine-tune."""
    if not isinstance(model, NeuralModel) or not model.is_fitted:
        raise InvalidArgument(
            f"start_from must be a trained NeuralModel; got {type(model).__name__}"
        )
    if model.n_outputs != n or model.n_features != 3 * n:
        raise InvalidArgument(
            f"start_from has {model.n_outputs} outputs and {model.n_features} inputs; "
            f"an NCTC network of this plant has {n} and {3 * n}"
        )
    return copy.deepcopy(model)


@overload
def train_nfl(
    plant: Robot | Plant,
    *,
    seed: int = ...,
    samples: int = ...,
    iterations: int | None = ...,
    hidden: Sequence[int] = ...,
    beta_hidden: Sequence[int] = ...,
    data: PlantData | None = ...,
    progress: bool = ...,
    recipe: Literal["default"] = ...,
) -> tuple[AffineNeuralModel, TrainingReport]: ...


@overload
def train_nfl(
    plant: Robot | Plant,
    *,
    seed: int = ...,
    samples: int = ...,
    iterations: int | None = ...,
    hidden: Sequence[int] = ...,
    beta_hidden: Sequence[int] = ...,
    data: PlantData | None = ...,
    progress: bool = ...,
    recipe: Literal["thesis"],
) -> tuple[NeuralModel, TrainingReport]: ...


def train_nfl(
    plant: Robot | Plant,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    iterations: int | None = None,
    hidden: Sequence[int] = (10, 5),
    beta_hidden: Sequence[int] = (10,),
    data: PlantData | None = None,
    progress: bool = False,
    recipe: Recipe = "default",
) -> tuple[AffineNeuralModel | NeuralModel, TrainingReport]:
    """Measure NFL data on ``plant`` (thesis §4.5) and train the NFL network.

    ``v`` is the acceleration each torque realised (the reading of
    ``fbl_pin.learning.experiment``; :func:`train_literal_nfl` is the thesis's literal
    one, v the PD output).

    Parameters
    ----------
    plant, seed, samples, data, progress
        As for :func:`train_nctc`; the data are :func:`~fbl_pin.nfl_data`.
    iterations : int, optional
        LM iterations (``DEFAULT_NFL_ITERATIONS`` by default) or, with the thesis
        recipe, pattern back-propagation epochs (the recipe's ``max_epochs`` by default).
    hidden, beta_hidden : sequence of int
        Hidden layers of the α and β networks (see
        :class:`~fbl_pin.neural.affine.AffineNeuralModel`); default recipe only.
    recipe : {"default", "thesis"}
        ``"default"``: the structured τ = α(x) + β(x) v (an
        :class:`~fbl_pin.AffineNeuralModel`) trained by Levenberg–Marquardt on
        interval-centred differences. ``"thesis"``: the thesis's network and training
        (:data:`THESIS_RECIPE`), a :class:`~fbl_pin.NeuralModel`
        (``thesis_nfl_model``) driven by the black-box law
        :class:`~fbl_pin.controllers.literal_nfl.LiteralNeuroFeedbackLinearization`
        (``fbl-pin simulate --controller nfl-literal``). Stated by the thesis:

        - a network mapping ``(v, q, q̇)`` to the torque vector τ (§4.5); the data: a sine
          with random noise as the reference of a PD loop on the plant, ten thousand
          samples (§4.5), the inputs and outputs scaled to about ±1 (§3.5);
        - the bipolar sigmoid in every layer and no biases (eq. 3.6-3.7), pattern
          back-propagation with a fixed learning rate until an error goal (§3.3,
          eq. 3.8-3.12) — the thesis's only network and training description.

        Left open, chosen here (each from the section named):

        - *sub-networks*: two (one per joint torque), each 10-5-1, as §3.3.1 states for
          "the network used in this work"; §4.5 names no other;
        - *inputs of each sub-network*: all ``3 n`` of ``[q, q̇, v]`` (§4.5 gives no
          per-link selection, where §3.5 does for NCTC);
        - *what v is*: the realised acceleration ``q̈_k`` (this reading; §4.1's
          linearised ``ÿ = v``), not the PD output of §4.5's last sentence;
        - *velocities and accelerations*: the causal backward differences of the measured
          positions at each sampling instant (``differences="backward"``, §3.5's rule for
          measured data; §4.5 saves the plant's velocity, which a real arm measures only
          through its encoder's differences);
        - *η, error goal, epochs, pattern order, initial weights*: those of NCTC
          (``ThesisRecipe``, §3.3 gives no values);
        - *the sine, its noise and the PD gains*: those of
          :func:`~fbl_pin.nfl_data` (§4.5 gives no values).
    """
    iterations = _checked_iterations(iterations)
    n = plant.nq
    thesis = check_recipe(recipe) == "thesis"
    if thesis and (tuple(hidden) != (10, 5) or tuple(beta_hidden) != (10,)):
        raise InvalidArgument(
            "recipe='thesis' fixes the network (two 10-5-1 sub-networks of (q, q̇, v)): "
            "leave hidden and beta_hidden at their defaults"
        )
    if data is None:
        differences: Differences = THESIS_RECIPE.differences if thesis else "interval"
        data = nfl_data(plant, seed=seed, samples=samples, differences=differences)
    if data.n_joints != n:
        raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
    if thesis:
        network = thesis_nfl_model(n, seed)
        return network, train_thesis_nfl(
            network, data, "acceleration", seed=seed, max_epochs=iterations, progress=progress
        )
    model = AffineNeuralModel(n, hidden=hidden, beta_hidden=beta_hidden, seed=seed)
    report = train_affine_levenberg_marquardt(
        model,
        data.nfl_state(),
        data.nfl_input(),
        data.tau,
        max_iterations=DEFAULT_NFL_ITERATIONS if iterations is None else iterations,
        seed=seed,
        progress=progress,
    )
    model.training_info["data"] = dict(data.info)
    return model, report


def literal_nfl_features(data: PlantData) -> Any:
    """Inputs ``[q, q̇, v]`` of the literal NFL with v the PD output (thesis §4.5)."""
    return np.hstack([data.q, data.dq, data.pd_output])


def train_literal_nfl(
    plant: Robot | Plant,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    iterations: int | None = None,
    data: PlantData | None = None,
    progress: bool = False,
    recipe: Recipe = "default",
) -> tuple[NeuralModel, TrainingReport]:
    """Train the thesis's NFL as stated: a network ``(q, q̇, v) → τ``, v the PD output.

    The data are :func:`~fbl_pin.nfl_data` (the thesis's noisy-sine PD
    experiment, §4.5) and ``v`` is the PD loop's output, which equals the applied torque
    ("the output of the PD controller v is taken to be equal to the torque value"; behind
    a :class:`~fbl_pin.ComputationDelay` the torque applied is the command of ``d``
    samples earlier, so the network then learns that shift as well). One
    10-5-1 sub-network per joint sees all ``3 n`` inputs. ``recipe="default"``:
    Levenberg–Marquardt (``iterations``, ``DEFAULT_NCTC_ITERATIONS`` by default), a
    linear output layer and biases, so that what the controller does is the reading's
    doing, not a training shortfall: the network learns ``τ ≈ v`` (see
    :class:`~fbl_pin.LiteralNeuroFeedbackLinearization`). ``recipe="thesis"``: the thesis's network
    and training (``thesis_nfl_model``, ``train_thesis_nfl``; every choice as
    for :func:`train_nfl`'s thesis recipe, with ``v`` the PD output; ``iterations`` is the
    epoch budget). ``τ = v`` is odd in the scaled inputs (``v`` and ``τ`` have the same
    range), so the bias-free network can represent it.
    """
    iterations = _checked_iterations(iterations)
    n = plant.nq
    thesis = check_recipe(recipe) == "thesis"
    if data is None:
        differences: Differences = THESIS_RECIPE.differences if thesis else "interval"
        data = nfl_data(plant, seed=seed, samples=samples, differences=differences)
    if data.n_joints != n:
        raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
    if thesis:
        network = thesis_nfl_model(n, seed)
        return network, train_thesis_nfl(
            network, data, "pd-output", seed=seed, max_epochs=iterations, progress=progress
        )
    model = NeuralModel(
        3 * n,
        [tuple(range(3 * n))] * n,
        hidden=(10, 5),
        seed=seed,
        feature_names=literal_nfl_feature_names(n),
        output_names=[f"tau{i + 1}" for i in range(n)],
    )
    report = train_levenberg_marquardt(
        model,
        literal_nfl_features(data),
        data.tau,
        max_iterations=DEFAULT_NCTC_ITERATIONS if iterations is None else iterations,
        seed=seed,
        progress=progress,
    )
    model.training_info["data"] = dict(data.info)
    model.training_info["reading"] = "literal: v = PD output = tau"
    return model, report
