"""``fbl-pin robustness``: Monte Carlo of mass errors for every sweepable controller.

The study is a sweep (:func:`fbl_pin.studies.robustness_sweeps`): its rows go to the Parquet
datasets ``OUT/dataset/runs`` and ``OUT/dataset/grid``, the ranking table and the heatmaps
are read back from them. The networks of the neural laws are trained once and kept in
``OUT/networks/`` so that ``--resume`` finishes the same study (same network bytes).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..controllers import Controller, get_law, law_names, make_controller
from ..exceptions import InvalidArgument
from ..learning import DEFAULT_NFL_ITERATIONS, train_nctc, train_nfl
from ..neural import (
    AffineNeuralModel,
    NeuralModel,
    load_network,
    save_affine_model,
    save_model,
)
from ..robot import Robot, load_robot
from ..studies import SWEEPABLE_LAWS, DaskExecutor, ThreadExecutor, mass_error_sweep
from .arguments import check_output_folder, refuse_together

#: What ``--out`` holds after the sweep.
OUTPUT_FILES = ("robustness.md", "robustness.json", "robustness.png")
#: The default controllers: the sweepable laws that run in the compiled loop.
COMPILED_LAWS = tuple(name for name in SWEEPABLE_LAWS if name in law_names(casadi_form=True))
#: Sub-folders of ``--out``: the Parquet datasets, and the trained networks.
DATASET, NETWORKS = "dataset", "networks"


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``robustness`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "robustness",
        help="Monte Carlo of mass errors: ranking table and heatmaps for every controller",
        description="Run each controller (built on the nominal model; the neural ones trained "
        "on the nominal plant) on plants whose link masses are off by up to "
        "--max-error, through the compiled closed loop on every core.",
    )
    parser.add_argument("--robot", default="two_link", help="robot (default: two_link)")
    parser.add_argument(
        "--controllers",
        default=",".join(COMPILED_LAWS),
        help="comma-separated controller names, from: "
        + ", ".join(SWEEPABLE_LAWS)
        + " (default: those of the compiled loop: "
        + ", ".join(COMPILED_LAWS)
        + ")",
    )
    parser.add_argument("--runs", type=int, default=1000, help="random runs per controller")
    parser.add_argument(
        "--max-error",
        type=float,
        default=0.5,
        help="largest relative mass error per link (default 0.5 = 50 %%)",
    )
    parser.add_argument(
        "--velocity-noise",
        type=float,
        default=0.0,
        help="std of the velocity measurement noise [rad/s]",
    )
    parser.add_argument("--grid", type=int, default=11, help="heatmap points per axis")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument(
        "--quick", action="store_true", help="fewer training iterations for the neural controllers"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/robustness"),
        help="output folder (default: out/robustness)",
    )
    parser.add_argument(
        "--executor",
        choices=("threads", "dask"),
        default="threads",
        help="where the runs go: the thread pool of this process (default) or a local "
        "Dask cluster of worker processes",
    )
    parser.add_argument(
        "--scheduler", default=None, help="address of a Dask scheduler (tcp://host:port)"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="threads or worker processes (default: cores)"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="finish the same study already in --out (its dataset and networks)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin robustness``; returns 0."""
    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    unknown = [name for name in names if name not in SWEEPABLE_LAWS]
    if unknown or not names:
        raise InvalidArgument(
            f"--controllers: cannot sweep {unknown}; choose from {list(SWEEPABLE_LAWS)}"
        )
    if args.quick and all(get_law(name).network is None for name in names):
        refuse_together(
            "--quick",
            f"--controllers {','.join(names)}",
            "--quick shortens the training of the neural controllers, and none is swept",
        )
    if args.workers is not None and args.workers < 1:
        raise InvalidArgument(f"--workers must be a positive integer; got {args.workers}")
    check_output_folder("--out", args.out, OUTPUT_FILES)
    if (args.out / DATASET).exists() and not args.resume:
        raise InvalidArgument(
            f"--out {args.out} already holds a study's dataset ({args.out / DATASET}); pass "
            "--resume to finish the same study, or choose another folder"
        )
    plant = load_robot(args.robot)
    iterations = 150 if args.quick else None
    networks: dict[str, NeuralModel | AffineNeuralModel] = {}  # one network per role
    controllers: dict[str, Controller] = {}
    for name in names:
        role = get_law(name).network
        if role is not None and role not in networks:
            networks[role] = _network(plant, role, args, iterations)
        controllers[name] = make_controller(
            name, plant, network=None if role is None else networks[role]
        )
    start = time.perf_counter()
    executor: ThreadExecutor | DaskExecutor
    if args.scheduler is None and args.executor == "threads":
        executor = ThreadExecutor(args.workers)
    else:
        executor = DaskExecutor(args.scheduler, workers=args.workers or 2)
    with executor:
        robustness = mass_error_sweep(
            plant,
            controllers,
            runs=args.runs,
            max_relative_error=args.max_error,
            velocity_noise=args.velocity_noise,
            grid_points=args.grid,
            seed=args.seed,
            executor=executor,
            out=args.out / DATASET,
            resume=args.resume,
            network_files={role: args.out / NETWORKS / f"{role}.npz" for role in networks},
        )
    robustness.save(args.out)
    print(robustness.markdown())
    print(
        f"\n{args.runs} runs per controller in {time.perf_counter() - start:.1f} s; wrote "
        f"{args.out / 'robustness.md'}, robustness.json, robustness.png and the Parquet "
        f"datasets {args.out / DATASET}"
    )
    return 0


def _network(
    plant: Robot, role: str, args: argparse.Namespace, iterations: int | None
) -> NeuralModel | AffineNeuralModel:
    """The ``role`` network: read from ``OUT/networks`` on ``--resume``, else trained there."""
    path = args.out / NETWORKS / f"{role}.npz"
    if args.resume and path.is_file():
        return load_network(path, robot=plant.name, n_joints=plant.nq, role=role)  # type: ignore[arg-type]
    path.parent.mkdir(parents=True, exist_ok=True)
    if role == "nctc":
        model, _ = train_nctc(plant, seed=args.seed, iterations=iterations, progress=True)
        save_model(model, path, robot=plant.name, n_joints=plant.nq, role="nctc")
        return model
    affine, _ = train_nfl(
        plant,
        seed=args.seed,
        progress=True,
        iterations=DEFAULT_NFL_ITERATIONS if iterations is None else iterations,
    )
    save_affine_model(affine, path, robot=plant.name)
    return affine
