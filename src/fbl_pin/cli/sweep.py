"""``fbl-pin sweep``: a sweep of runs from a TOML spec, into a Parquet dataset."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import InvalidArgument
from ..studies import (
    DaskExecutor,
    ThreadExecutor,
    TrainingSweep,
    read_sweep,
    run_sweep,
    sweep_summary,
)
from ..studies.parquet_store import check_folder
from ..studies.sweep import DEFAULT_CHUNK_SIZE
from ..studies.sweep_tasks import check_spec, load_spec
from .arguments import check_output_folder


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "sweep",
        help="run a sweep (controllers × robots × gains × mass errors × ..., or a grid of "
        "network trainings) into Parquet",
        description="Run every run of the TOML sweep SPEC, chunk by chunk, on a thread pool "
        "(--executor threads), a local Dask cluster of worker processes (--executor dask, "
        "the default) or a running Dask scheduler (--scheduler); write one row per run to "
        "the Parquet dataset --out, partitioned by controller, then a ranking table and "
        'heatmaps (OUT/summary). A spec with kind = "training" is a grid of trainings '
        "(role × recipe × hidden layers × samples × seed): one row per training, "
        "partitioned by role, its network in OUT/networks/.",
    )
    parser.add_argument("spec", type=Path, help="the sweep's TOML file")
    parser.add_argument("--out", type=Path, required=True, help="output folder (dataset)")
    parser.add_argument(
        "--scheduler", default=None, help="address of a Dask scheduler (tcp://host:port)"
    )
    parser.add_argument(
        "--executor",
        choices=("dask", "threads"),
        default="dask",
        help="where chunks run without --scheduler (default: dask LocalCluster)",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="worker processes (or threads); default 2"
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help=f"runs per task (default {DEFAULT_CHUNK_SIZE} runs, or one training)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="finish the same sweep already in --out"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin sweep``; returns 0."""
    if args.workers < 1:
        raise InvalidArgument(f"--workers must be a positive integer; got {args.workers}")
    if args.scheduler is not None and args.executor == "threads":
        raise InvalidArgument("--scheduler runs on Dask; drop --executor threads")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise InvalidArgument(f"--chunk-size must be a positive integer; got {args.chunk_size}")
    spec = load_spec(args.spec)
    check_output_folder("--out", args.out)
    check_folder(args.out, spec, resume=args.resume)  # refused before any cluster starts
    check_spec(spec)
    executor: DaskExecutor | ThreadExecutor
    if args.scheduler is None and args.executor == "threads":
        executor = ThreadExecutor(args.workers)
    else:
        executor = DaskExecutor(args.scheduler, workers=args.workers)
    with executor:
        report = run_sweep(
            spec,
            args.out,
            executor=executor,
            chunk_size=args.chunk_size,
            resume=args.resume,
            progress=not args.no_progress,
        )
    if isinstance(spec, TrainingSweep):
        print(training_markdown(args.out))
        print(
            f"\n{report.runs} trainings ({report.skipped} chunks already written, "
            f"{report.written} run now) in {report.seconds:.1f} s; wrote {args.out} and "
            f"{args.out / 'networks'}"
        )
        return 0
    summary = sweep_summary(args.out)
    summary.save(args.out / "summary")
    print(summary.markdown())
    print(
        f"\n{report.runs} runs ({report.skipped} chunks already written, {report.written} "
        f"run now) in {report.seconds:.1f} s; wrote {args.out} and {args.out / 'summary'}"
    )
    return 0


def training_markdown(folder: Path) -> str:
    """The trainings of a training sweep, best closed loop first, as a markdown table."""
    rows = sorted(read_sweep(folder).to_pylist(), key=lambda r: (r["worst"], r["run"]))
    lines = [
        "| run | role | recipe | hidden | samples | seed | train RMS | validation RMS | "
        "closed-loop max error [rad] | network |",
        "|---:|---|---|---|---:|---:|---:|---:|---:|---|",
    ]

    def number(value: float | None) -> str:
        return "-" if value is None else f"{value:.3g}"

    lines += [
        f"| {r['run']} | {r['role']} | {r['recipe']} | {r['hidden']} | {r['samples']} | "
        f"{r['seed']} | {number(r['train_rms'])} | {number(r['validation_rms'])} | "
        f"{number(r['worst'])} | {r['network']} |"
        for r in rows
    ]
    return "\n".join(lines)
