"""``fbl-pin compare``: every controller through the payload and unmodelled-dynamics scenarios."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..studies.compare import PLANT_NAMES, SCENARIOS, compare, default_controllers
from .arguments import check_output_folder, integer

#: What ``--out`` holds after the study (besides ``figures/<scenario>.png``).
OUTPUT_FILES = ("table.md", "table.json")


def _names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``compare`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "compare",
        help="compare every controller on mass changes, a payload and unmodelled drive "
        "dynamics, on the Pinocchio and MuJoCo plants",
        description="Run the controllers (model-based ones on the nominal URDF model; "
        "network laws trained on the nominal plant, or with '-retrained' on the "
        "scenario's true plant) through each scenario and write a table (max error, max "
        "error over the last 0.5 s, peak torque, compute time per sample) and figures.",
    )
    parser.add_argument(
        "--scenarios",
        type=_names,
        default=None,
        help="comma-separated scenarios (default: all: " + ", ".join(SCENARIOS) + ")",
    )
    parser.add_argument(
        "--controllers",
        type=_names,
        default=None,
        help="comma-separated controllers (default: " + ", ".join(default_controllers()) + ")",
    )
    parser.add_argument(
        "--plants",
        type=_names,
        default=list(PLANT_NAMES),
        help="comma-separated plants (default: pinocchio,mujoco)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of all training (default 0)")
    parser.add_argument(
        "--samples", type=integer, default=10_000, help="training samples per network"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="200 training iterations per network (instead of the recipes' defaults)",
    )
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="train every network now instead of reusing the network cache's",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/compare"),
        help="output folder (default: out/compare)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin compare``; returns 0."""
    check_output_folder("--out", args.out, OUTPUT_FILES)
    check_output_folder("--out", args.out / "figures")  # refused now, not after the runs
    start = time.perf_counter()
    comparison = compare(
        args.scenarios,
        args.controllers,
        plants=args.plants,
        out=args.out,
        seed=args.seed,
        samples=args.samples,
        iterations=200 if args.quick else None,
        cache=not args.no_cache,
    )
    print(comparison.markdown())
    print(
        f"wrote {args.out / 'table.md'}, table.json and {len(comparison.figures)} figures in "
        f"{time.perf_counter() - start:.1f} s"
    )
    return 0
