"""High-level training of the neural controllers, and the ``fbl-pin train`` command.

:func:`train_nctc` and :func:`train_nfl` go from a plant to a trained network in one call
(measured data as in :mod:`fbl_pin.neural.data`, then training); their defaults reach, on
the thesis's two-link arm with the thesis's quintic, a maximum tracking error of about
3e-4 rad (NCTC) and 3e-4 / 6e-4 rad (NFL with feed-forward). :func:`neural_controller`
builds a controller from a saved network for the command line.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .._cli_arguments import floats
from .._validation import check_positive, check_vector
from ..controllers.base import Controller
from ..exceptions import InvalidArgument, NetworkMismatch, NetworkNotFound
from ..gains import Gains
from ..robot import Robot, load_robot
from .affine import (
    AffineNeuralModel,
    is_affine_file,
    load_affine_model,
    save_affine_model,
    train_affine_levenberg_marquardt,
)
from .data import DEFAULT_SAMPLES, PlantData, QuinticMoves, nctc_data, nfl_data
from .inputs import joint_feature_names, nctc_input_indices
from .model import NeuralModel
from .serialization import load_model, save_model
from .training import TrainingReport, train_backprop, train_levenberg_marquardt

Method = Literal["lm", "backprop"]

#: LM iterations of the NCTC default (200 leaves ~1.5e-3 rad of tracking error, 500 ~3e-4).
DEFAULT_NCTC_ITERATIONS = 500
#: Back-propagation epochs of the NCTC default (1000: tracking 7.8e-3 / 1.3e-2 rad).
DEFAULT_BACKPROP_EPOCHS = 1000
#: LM iterations of the NFL default.
DEFAULT_NFL_ITERATIONS = 300
#: Controller names :func:`neural_controller` knows.
NEURAL_CONTROLLERS = ("nctc", "nctc-online", "nfl", "nfl-ff")


def train_nctc(
    plant: Robot,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    method: Method = "lm",
    hidden: Sequence[int] = (10, 5),
    iterations: int | None = None,
    data: PlantData | None = None,
    excitation_gains: Gains | None = None,
    progress: bool = False,
) -> tuple[NeuralModel, TrainingReport]:
    """Measure NCTC data on ``plant`` and train the network (thesis §3.5).

    Parameters
    ----------
    plant : Robot
        The true arm; for retraining after a mass change pass the changed plant.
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
        Use these measurements instead of running :func:`~fbl_pin.neural.data.nctc_data`.
    excitation_gains : Gains, optional
        PD gains of the data experiment; by default
        :func:`~fbl_pin.neural.data.default_excitation_gains`: ω_n = 30 rad/s on the
        two-link arm, scaled per joint by the joint's inertia on arms with small link
        inertias such as the UR5's wrist (the sampled PD loop needs K_v dt < 2 λ_min(M)).
    progress : bool
        Show a progress bar.

    Returns
    -------
    model : NeuralModel
    report : TrainingReport
    """
    if method not in ("lm", "backprop"):
        raise InvalidArgument(f"method must be 'lm' or 'backprop'; got {method!r}")
    n = plant.nq
    if data is None:
        data = nctc_data(plant, seed=seed, samples=samples, gains=excitation_gains)
    if data.n_joints != n:
        raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
    model = NeuralModel(
        3 * n,
        nctc_input_indices(n),
        hidden=hidden,
        seed=seed,
        feature_names=joint_feature_names(n),
        output_names=[f"tau{i + 1}" for i in range(n)],
    )
    if method == "lm":
        report = train_levenberg_marquardt(
            model,
            data.nctc_features(),
            data.tau,
            max_iterations=iterations or DEFAULT_NCTC_ITERATIONS,
            seed=seed,
            progress=progress,
        )
    else:
        report = train_backprop(
            model,
            data.nctc_features(),
            data.tau,
            epochs=iterations or DEFAULT_BACKPROP_EPOCHS,
            learning_rate=0.01,
            batch_size=32,
            momentum=0.9,
            patience=30,
            seed=seed,
            progress=progress,
        )
    model.training_info["data"] = dict(data.info)
    return model, report


def train_nfl(
    plant: Robot,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    iterations: int = DEFAULT_NFL_ITERATIONS,
    hidden: Sequence[int] = (10, 5),
    beta_hidden: Sequence[int] = (10,),
    data: PlantData | None = None,
    progress: bool = False,
) -> tuple[AffineNeuralModel, TrainingReport]:
    """Measure NFL data on ``plant`` (thesis §4.5) and train τ = α(x) + β(x) v by LM.

    Parameters are those of :func:`train_nctc`; ``hidden`` and ``beta_hidden`` size the α
    and β networks (see :class:`~fbl_pin.neural.affine.AffineNeuralModel`).
    """
    n = plant.nq
    if data is None:
        data = nfl_data(plant, seed=seed, samples=samples)
    if data.n_joints != n:
        raise InvalidArgument(f"data are for {data.n_joints} joints; the plant has {n}")
    model = AffineNeuralModel(n, hidden=hidden, beta_hidden=beta_hidden, seed=seed)
    report = train_affine_levenberg_marquardt(
        model,
        data.nfl_state(),
        data.nfl_input(),
        data.tau,
        max_iterations=iterations,
        seed=seed,
        progress=progress,
    )
    model.training_info["data"] = dict(data.info)
    return model, report


def back_and_forth(
    start: ArrayLike, goal: ArrayLike, move_time: float = 2.0, moves: int = 4
) -> QuinticMoves:
    """Quintic moves start → goal → start → ... (``moves`` of ``move_time`` [s] each).

    Used to evaluate learning controllers over several repetitions of the thesis's move.
    """
    a = check_vector("start", start)
    b = check_vector("goal", goal, a.size)
    span = check_positive("move_time", move_time)
    if not isinstance(moves, int) or moves < 1:
        raise InvalidArgument(f"moves must be a positive integer; got {moves!r}")
    knots = np.arange(moves + 1, dtype=np.float64) * span
    goals = np.array([a if m % 2 == 0 else b for m in range(moves + 1)], dtype=np.float64)
    return QuinticMoves([knots] * a.size, [goals[:, i] for i in range(a.size)], moves * span)


def neural_controller(
    name: str,
    robot: Robot,
    gains: Gains | None,
    network_path: str | Path | None,
    dt: float = 1e-3,
) -> Controller:
    """Build the neural controller ``name`` from a saved network, for the CLI's factory.

    Parameters
    ----------
    name : {"nctc", "nctc-online", "nfl", "nfl-ff"}
        NCTC, NCTC with online retraining, NFL with the thesis's outer loop
        v = K_D ė + K_p e, or NFL with feed-forward v = ÿ_d + K_D ė + K_p e.
    robot : Robot
        The arm the network must have been trained for (its name and joint count are
        checked; its dynamics are not used).
    gains : Gains, optional
        Outer-loop gains.
    network_path : str or pathlib.Path
        File written by ``fbl-pin train``.
    dt : float
        Sample time [s] of the loop; the online-retraining law differences its samples
        with it.

    Raises
    ------
    InvalidArgument
        For an unknown name or no path.
    NetworkNotFound
        If the file does not exist.
    NetworkMismatch
        If the network was trained for another robot, joint count or role.
    """
    from ..controllers.neural_computed_torque import NeuralComputedTorque
    from ..controllers.neuro_feedback_linearization import NeuroFeedbackLinearization
    from ..controllers.online_retraining import OnlineNeuralComputedTorque

    if name not in NEURAL_CONTROLLERS:
        raise InvalidArgument(
            f"unknown neural controller {name!r}; choose one of {NEURAL_CONTROLLERS}"
        )
    if network_path is None:
        raise InvalidArgument(
            f"controller {name!r} needs a trained network: pass --network PATH "
            f"(write one with `fbl-pin train --role {name.split('-')[0]} --out PATH`)"
        )
    path = Path(network_path)
    if not path.is_file():
        raise NetworkNotFound(
            f"no network file at {path}; train one with "
            f"`fbl-pin train --robot {robot.name} --role {name.split('-')[0]} --out {path}`"
        )
    if name.startswith("nfl"):
        affine = load_affine_model(
            path, expected_robot=robot.name, expected_joints=robot.nq, expected_role="nfl"
        )
        return NeuroFeedbackLinearization(affine, gains, feedforward=name == "nfl-ff")
    if is_affine_file(path):
        raise NetworkMismatch(
            f"{path} holds a control-affine NFL network; controller {name!r} needs an NCTC "
            "network: use --controller nfl with it, or train one with `fbl-pin train --role nctc`"
        )
    model = load_model(
        path, expected_robot=robot.name, expected_joints=robot.nq, expected_role="nctc"
    )
    if name == "nctc-online":
        return OnlineNeuralComputedTorque(model, gains, dt=dt)
    return NeuralComputedTorque(model, gains)


# -- command line ----------------------------------------------------------------------------
def add_train_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``train`` sub-command (runs :func:`run_train`) to ``fbl-pin``'s sub-parsers."""
    parser = subparsers.add_parser(
        "train",
        help="measure training data on a plant and train an NCTC or NFL network",
        description="Run the excitation experiment on the (simulated) plant, train the "
        "network and write it to --out; use it with `fbl-pin simulate --controller "
        "nctc|nfl --network PATH`.",
    )
    parser.add_argument("--robot", default="two_link", help="robot name or URDF (default two_link)")
    parser.add_argument("--role", default="nctc", choices=["nctc", "nfl"])
    parser.add_argument("--method", default="lm", choices=["lm", "backprop"], help="NCTC only")
    parser.add_argument("--seed", type=int, default=0, help="seed of data, weights and split")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, help="training samples")
    parser.add_argument("--iterations", type=int, default=None, help="LM iterations / epochs")
    parser.add_argument(
        "--masses",
        type=floats,
        default=None,
        help="body masses of the plant the data are measured on [kg], e.g. 2.5,1 to "
        "retrain after the thesis's mass change (default: the robot's own)",
    )
    parser.add_argument("--out", type=Path, required=True, help="network file to write (.npz)")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show a progress bar (default: on)",
    )
    parser.set_defaults(run=run_train)
    return parser


def run_train(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin train``: train, save, print a one-line report; returns 0."""
    if args.iterations is not None and args.iterations < 1:
        raise InvalidArgument(f"--iterations must be at least 1; got {args.iterations}")
    if args.samples < 1:
        raise InvalidArgument(f"--samples must be at least 1; got {args.samples}")
    plant = load_robot(args.robot)
    if args.masses is not None:
        plant = plant.with_masses(args.masses)
    if args.role == "nfl":
        if args.method != "lm":
            raise InvalidArgument("the NFL network is trained by Levenberg-Marquardt only")
        affine, report = train_nfl(
            plant,
            seed=args.seed,
            samples=args.samples,
            iterations=DEFAULT_NFL_ITERATIONS if args.iterations is None else args.iterations,
            progress=args.progress,
        )
        written = save_affine_model(affine, args.out, robot=plant.name)
    else:
        model, report = train_nctc(
            plant,
            seed=args.seed,
            samples=args.samples,
            method=args.method,
            iterations=args.iterations,
            progress=args.progress,
        )
        written = save_model(model, args.out, robot=plant.name, n_joints=plant.nq, role="nctc")
    rms = ", ".join(f"{value:.3g}" for value in report.train_rms)
    print(
        f"{args.role} on {plant.name} ({report.method}, seed {args.seed}): train loss "
        f"{report.train_loss:.3g}, torque RMS [{rms}] N m, {report.train_time:.1f} s; "
        f"wrote {written}"
    )
    return 0
