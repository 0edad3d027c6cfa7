"""``fbl-pin train``: measure data on a plant and train an NCTC or NFL network."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import InvalidArgument
from ..learning import DEFAULT_SAMPLES, train_nctc, train_nfl
from ..learning.envelope import OperatingEnvelope
from ..learning.experiment import MAX_TRAINING_SAMPLES
from ..learning.recipes import RECIPES, train_literal_nfl
from ..neural import AffineNeuralModel, save_affine_model, save_model
from ..robot import load_robot
from ..sim import make_plant
from .arguments import (
    add_plant_argument,
    check_output_file,
    floats,
    given,
    integer,
    refuse_together,
    refuse_without,
)

#: The options of the operating envelope, with what each bounds.
ENVELOPE_OPTIONS = {
    "envelope_q": "positions [rad]",
    "envelope_dq": "velocities [rad/s]",
    "envelope_ddq": "accelerations [rad/s^2]",
}


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``train`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "train",
        help="measure training data on a plant and train an NCTC or NFL network",
        description="Run the excitation experiment on the (simulated) plant, train the "
        "network and write it to --out; use it with `fbl-pin simulate --controller "
        "nctc|nfl --network PATH`.",
    )
    parser.add_argument("--robot", default="two_link", help="robot name or URDF (default two_link)")
    parser.add_argument(
        "--role",
        default="nctc",
        choices=["nctc", "nfl", "nfl-literal"],
        help="nctc (default), nfl (structured α + β v) or nfl-literal (the thesis's "
        "black-box (q, q̇, v) -> τ with v the PD output)",
    )
    parser.add_argument(
        "--recipe",
        default="default",
        choices=list(RECIPES),
        help="default (Levenberg-Marquardt, linear output, biases; for nfl the structured "
        "α + β v) or thesis (10-5-1 bipolar sub-networks, no biases, pattern "
        "back-propagation, backward differences; for nfl and nfl-literal the thesis's "
        "black-box (q, q̇, v) -> τ, run with --controller nfl-literal; see "
        "fbl_pin.learning.recipes.ThesisRecipe and train_nfl)",
    )
    parser.add_argument(
        "--method",
        default=None,
        choices=["lm", "backprop"],
        help="training of the NCTC network: lm (default) or backprop",
    )
    parser.add_argument(
        "--inputs",
        default="thesis",
        choices=["thesis", "all"],
        help="NCTC: the features each joint's network sees: thesis (default; the last "
        "joint's network does not see its own velocity) or all (for friction in that "
        "joint; see fbl_pin.train_nctc)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of data, weights and split")
    parser.add_argument(
        "--samples",
        type=integer,
        default=DEFAULT_SAMPLES,
        help=f"training samples, 2 to {MAX_TRAINING_SAMPLES:,} (default {DEFAULT_SAMPLES:,})",
    )
    parser.add_argument("--iterations", type=integer, default=None, help="LM iterations / epochs")
    parser.add_argument(
        "--masses",
        type=floats,
        default=None,
        help="body masses of the plant the data are measured on [kg], e.g. 2.5,1 to "
        "retrain after the thesis's mass change (default: the robot's own)",
    )
    for option, bounded in ENVELOPE_OPTIONS.items():
        parser.add_argument(
            "--" + option.replace("_", "-"),
            type=floats,
            default=None,
            metavar="LOW,HIGH",
            help=f"NCTC: operating envelope of the {bounded} the data must cover: LOW,HIGH "
            "for every joint or LOW1,HIGH1,LOW2,HIGH2,... per joint (give all three "
            "--envelope options; default: the thesis's excitation)",
        )
    add_plant_argument(parser)
    parser.add_argument("--out", type=Path, required=True, help="network file to write (.npz)")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show a progress bar (default: on)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin train``: train, save, print a one-line report; returns 0."""
    if args.iterations is not None and args.iterations < 1:
        raise InvalidArgument(f"--iterations must be at least 1; got {args.iterations}")
    if args.samples < 2:
        raise InvalidArgument(f"--samples must be at least 2; got {args.samples}")
    if args.samples > MAX_TRAINING_SAMPLES:
        raise InvalidArgument(
            f"--samples {args.samples:,} exceeds the limit of {MAX_TRAINING_SAMPLES:,} training "
            f"samples (the thesis uses {DEFAULT_SAMPLES:,}): use fewer"
        )
    if args.role == "nfl" and args.method not in (None, "lm"):
        refuse_together(
            f"--method {args.method}",
            "--role nfl",
            "the NFL network is trained by Levenberg-Marquardt only",
        )
    if args.recipe == "thesis" and args.method not in (None, "lm"):
        refuse_together(
            f"--method {args.method}", "--recipe thesis", "the thesis recipe fixes the training"
        )
    if args.inputs != "thesis" and args.role != "nctc":
        refuse_together(
            f"--inputs {args.inputs}", f"--role {args.role}", "only NCTC selects its inputs"
        )
    if args.inputs != "thesis" and args.recipe == "thesis":
        refuse_together(
            f"--inputs {args.inputs}", "--recipe thesis", "the thesis recipe fixes the inputs"
        )
    envelope_options = given(args, *ENVELOPE_OPTIONS)
    if envelope_options and args.recipe == "thesis":
        refuse_together(
            envelope_options[0], "--recipe thesis", "the thesis recipe fixes the excitation"
        )
    if envelope_options and args.role != "nctc":
        refuse_together(
            envelope_options[0], "--role nfl", "the NFL recipe trains on its own excitation"
        )
    missing = [option for option in _typed(ENVELOPE_OPTIONS) if option not in envelope_options]
    if envelope_options and missing:
        refuse_without(
            envelope_options[0],
            " and ".join(missing),
            "an operating envelope bounds positions, velocities and accelerations",
        )
    check_output_file("--out", args.out, f"{args.role}.npz")
    robot = load_robot(args.robot)
    if args.masses is not None:
        robot = robot.with_masses(args.masses)
    plant = make_plant(args.plant, robot)
    if args.role in ("nfl", "nfl-literal"):
        train = train_nfl if args.role == "nfl" else train_literal_nfl
        network, report = train(
            plant,
            seed=args.seed,
            samples=args.samples,
            iterations=args.iterations,
            progress=args.progress,
            recipe=args.recipe,
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(network, AffineNeuralModel):
            written = save_affine_model(network, args.out, robot=robot.name)
        else:  # the black-box (q, q̇, v) -> τ of the literal law (thesis §4.5)
            written = save_model(
                network, args.out, robot=robot.name, n_joints=robot.nq, role="nfl-literal"
            )
    else:
        model, report = train_nctc(
            plant,
            seed=args.seed,
            samples=args.samples,
            method=args.method or "lm",
            iterations=args.iterations,
            progress=args.progress,
            envelope=envelope_from_arguments(args, robot.nq) if envelope_options else None,
            recipe=args.recipe,
            inputs=args.inputs,
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        written = save_model(model, args.out, robot=robot.name, n_joints=robot.nq, role="nctc")
    rms = ", ".join(f"{value:.3g}" for value in report.train_rms)
    print(
        f"{args.role} on {robot.name}, {plant.engine} plant ({args.recipe} recipe, "
        f"{report.method}, seed "
        f"{args.seed}): train loss {report.train_loss:.3g}, torque RMS [{rms}] N m, "
        f"{report.train_time:.1f} s; wrote {written}"
    )
    if args.role == "nfl" and args.recipe == "thesis":
        print(
            "the thesis's NFL network is a black box (q, q̇, v) -> τ: run it with "
            "`fbl-pin simulate --controller nfl-literal --network PATH`"
        )
    return 0


def _typed(attributes: dict[str, str]) -> list[str]:
    """The options of ``attributes`` (attribute names) as they are typed: ``--envelope-q``."""
    return ["--" + name.replace("_", "-") for name in attributes]


def envelope_from_arguments(args: argparse.Namespace, n_joints: int) -> OperatingEnvelope:
    """The operating envelope of ``--envelope-q``, ``--envelope-dq`` and ``--envelope-ddq``.

    Each option holds ``LOW,HIGH`` for every joint or ``LOW1,HIGH1,LOW2,HIGH2,...``.

    Raises
    ------
    InvalidArgument
        If an option has neither 2 nor ``2 n_joints`` values, or a bound is not finite or
        below its low.
    """
    bounds = []
    for option in ENVELOPE_OPTIONS:
        values = getattr(args, option)
        if len(values) not in (2, 2 * n_joints):
            raise InvalidArgument(
                f"--{option.replace('_', '-')} needs LOW,HIGH or one pair per joint "
                f"({2 * n_joints} values); got {len(values)}"
            )
        pairs = values * n_joints if len(values) == 2 else values
        bounds.append((pairs[0::2], pairs[1::2]))
    q, dq, ddq = bounds
    return OperatingEnvelope(q, dq, ddq)
