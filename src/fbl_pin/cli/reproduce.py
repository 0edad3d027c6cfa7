"""``fbl-pin reproduce``: the thesis's chapter-5 study, its table, figures and report."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..studies import reproduce
from .arguments import check_output_folder


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``reproduce`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "reproduce",
        help="rerun the thesis's two-link studies: figures, table, HTML report",
        description="Rerun chapter 5 of the thesis on the embedded two-link arm (CTC, NCTC, "
        "mass change and retraining, FL, NFL) with the thesis's training recipe and the "
        "library's, and set every number it reports beside ours. The networks are cached in "
        "the user cache by recipe, seed and data: only the first run trains them.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/reproduce"),
        help="output folder (default: out/reproduce)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fewer training iterations (CI); data and runs stay full",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of all training (default 0)")
    parser.add_argument(
        "--no-animation",
        dest="animation",
        action="store_false",
        help="skip the meshcat animation page",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin reproduce``; returns 0."""
    check_output_folder("--out", args.out, ("report.html", "table.md", "table.json"))
    start = time.perf_counter()
    reproduction = reproduce(args.out, quick=args.quick, seed=args.seed, animation=args.animation)
    print(reproduction.markdown())
    print(
        f"\nwrote {args.out / 'report.html'}, table.md, table.json and "
        f"{len(reproduction.figures)} figures in {time.perf_counter() - start:.1f} s"
    )
    return 0
