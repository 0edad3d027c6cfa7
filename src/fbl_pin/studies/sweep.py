"""Sweeps: a spec run chunk by chunk into a Parquet dataset.

A spec is a :class:`~.sweep_spec.Sweep` (closed-loop runs) or a
:class:`~.sweep_training.TrainingSweep` (network trainings). :func:`run_sweep` splits the
runs into chunks, hands them to an executor (a thread pool here, the default; or Dask,
:class:`~.executors.DaskExecutor`) and writes each chunk's rows as soon as it completes
(:class:`~.parquet_store.SweepStore`): the driver holds a bounded number of chunks,
whatever the size of the sweep. Rerun with ``resume=True`` after an interruption, it runs
only the chunks not yet written. The table is the same whatever the executor, the worker
count and the chunk size (each run's parameters depend only on the spec and its index).
:func:`~.sweep_ranking.sweep_summary` reads the dataset back into a
:class:`~.sweep_ranking.Robustness` (ranking table, heatmaps).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import pyarrow as pa
from tqdm import tqdm

from ..exceptions import InvalidArgument
from .executors import Task, ThreadExecutor
from .parquet_store import SweepStore
from .sweep_tasks import ChunkResult, SweepSpec, check_spec, default_chunk_size

#: Closed-loop runs per chunk (one task) by default (a training sweep: one training).
DEFAULT_CHUNK_SIZE = 200


class Executor(Protocol):
    """What :func:`run_sweep` needs of an executor."""

    def run(self, spec: SweepSpec, tasks: Iterable[Task]) -> Iterator[tuple[int, ChunkResult]]:
        """Yield ``(chunk, result)`` for every task, as each completes."""
        ...


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    folder : pathlib.Path
        The dataset.
    runs : int
        Runs of the sweep.
    chunks : int
        Chunks of the sweep.
    written, skipped : int
        Chunks run and written now; chunks found complete (resume).
    seconds : float
        Wall time of the run [s].
    """

    folder: Path
    runs: int
    chunks: int
    written: int
    skipped: int
    seconds: float

    @property
    def runs_per_second(self) -> float:
        """Throughput of the chunks run now [runs/s] (counted at the chunk size)."""
        done = self.runs if self.chunks == 0 else self.runs * self.written / self.chunks
        return done / self.seconds if self.seconds > 0 else float("inf")


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    executor: Executor | None = None,
    chunk_size: int | None = None,
    resume: bool = False,
    progress: bool = True,
    max_chunks: int | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> SweepReport:
    """Run every run of ``spec`` and write the table to the Parquet dataset ``out``.

    Parameters
    ----------
    spec : Sweep or TrainingSweep
        The sweep: closed-loop runs, or network trainings.
    out : str or pathlib.Path
        Output folder (see :mod:`~.parquet_store` for its layout).
    executor : ThreadExecutor or DaskExecutor, optional
        Where the chunks run; a thread pool on every core by default.
    chunk_size : int, optional
        Runs per chunk (one task, one file per partition); 200 closed-loop runs or one
        training by default.
    resume : bool
        Finish a sweep already in ``out`` (same spec), skipping its complete chunks.
    progress : bool
        Show a progress bar (runs per second).
    max_chunks : int, optional
        Stop after writing this many chunks (an interruption on purpose: resume later).
    on_chunk : callable, optional
        Called with the index of each chunk written (monitoring, tests).

    Returns
    -------
    SweepReport
        Counts and wall time.

    Raises
    ------
    InvalidArgument
        For a bad chunk size, or an output folder holding another sweep (or this one
        without ``resume``), or what :func:`~.sweep_tasks.check_spec` refuses.
    """
    if chunk_size is None:
        chunk_size = default_chunk_size(spec)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise InvalidArgument(f"chunk_size must be a positive integer; got {chunk_size!r}")
    check_spec(spec)
    store = SweepStore(out, spec, resume=resume)
    chunks = list(spec.iter_chunks(chunk_size))
    done = store.done()
    todo = [task for task in chunks if task[0] not in done]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    owned = executor is None
    runner: Executor = ThreadExecutor() if executor is None else executor
    bar = tqdm(
        total=spec.total_runs,
        initial=sum(stop - start for chunk, start, stop in chunks if chunk in done),
        desc="sweep",
        unit="run",
        disable=not progress,
        smoothing=0.1,
    )
    start_time = time.perf_counter()
    written = 0
    try:
        for chunk, result in runner.run(spec, todo):
            store.write(chunk, result.table, result.files)
            written += 1
            bar.update(result.table.num_rows)
            if on_chunk is not None:
                on_chunk(chunk)
    finally:
        bar.close()
        if owned and isinstance(runner, ThreadExecutor):
            runner.close()
    seconds = time.perf_counter() - start_time
    return SweepReport(store.folder, spec.total_runs, len(chunks), written, len(done), seconds)


def table_rows(table: pa.Table) -> list[dict[str, object]]:
    """The rows of a sweep table as dicts, sorted by run (for comparisons)."""
    return table.sort_by("run").to_pylist()
