"""Where a sweep's chunks run: a thread pool in this process, or a Dask cluster.

Both executors take ``(chunk, start, stop)`` tasks and yield ``(chunk, result)`` as chunks
complete, in any order, with a bounded number of chunks in flight (the driver's memory
does not grow with the sweep). The task is :func:`~.sweep_tasks.run_task` on the spec
itself (a :class:`~.sweep_spec.Sweep` or a :class:`~.sweep_training.TrainingSweep`):
picklable data only; networks travel inside the spec as the bytes of their files.
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

from ..exceptions import InvalidArgument, SchedulerUnreachable
from .sweep_tasks import ChunkResult, SweepSpec, run_task

#: Seconds to wait for a scheduler to answer.
CONNECT_TIMEOUT = 5.0


Task = tuple[int, int, int]  # chunk index, first run, stop run


class ThreadExecutor:
    """Chunks on a thread pool of this process (the C loop releases the GIL).

    Parameters
    ----------
    workers : int, optional
        Threads; the number of cores by default.
    """

    def __init__(self, workers: int | None = None):
        if workers is not None and (
            isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
        ):
            raise InvalidArgument(f"workers must be a positive integer; got {workers!r}")
        self.workers = workers or os.cpu_count() or 1

    def run(self, spec: SweepSpec, tasks: Iterable[Task]) -> Iterator[tuple[int, ChunkResult]]:
        """Run ``tasks``; yield ``(chunk, result)`` as each completes."""
        pending: dict[Future[ChunkResult], int] = {}
        queue = iter(tasks)
        with ThreadPoolExecutor(max_workers=self.workers) as pool:

            def fill() -> None:
                while len(pending) < 2 * self.workers:
                    task = next(queue, None)
                    if task is None:
                        return
                    chunk, start, stop = task
                    pending[pool.submit(run_task, spec, start, stop)] = chunk

            fill()
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    chunk = pending.pop(future)
                    yield chunk, future.result()
                fill()

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> ThreadExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class DaskExecutor:
    """Chunks on a Dask cluster: a new ``LocalCluster`` of processes, or a scheduler's.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``"tcp://host:8786"``); ``None`` starts a
        ``LocalCluster`` of ``workers`` worker processes, one thread each.
    workers : int
        Worker processes of the local cluster.
    connect_timeout : float
        Seconds to wait for the scheduler before giving up [s].

    Raises
    ------
    SchedulerUnreachable
        If the scheduler does not answer within ``connect_timeout``.
    """

    def __init__(
        self,
        scheduler: str | None = None,
        *,
        workers: int = 2,
        connect_timeout: float = CONNECT_TIMEOUT,
    ):
        from distributed import Client, LocalCluster

        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InvalidArgument(f"workers must be a positive integer; got {workers!r}")
        self.cluster: Any = None
        if scheduler is None:
            self.cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            self.client = Client(self.cluster)
        else:
            if not isinstance(scheduler, str) or "://" not in scheduler:
                raise InvalidArgument(
                    f"--scheduler must be an address like tcp://host:8786; got {scheduler!r}"
                )
            try:
                probe_scheduler(scheduler, connect_timeout)
                self.client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as error:
                raise SchedulerUnreachable(
                    f"the Dask scheduler at {scheduler} did not answer within "
                    f"{connect_timeout:g} s ({type(error).__name__}: {error}); start it with "
                    "`dask scheduler` or check the address"
                ) from None
        self.workers = workers if scheduler is None else self._worker_count()

    def _worker_count(self) -> int:
        info = self.client.scheduler_info()
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values()))

    def run(self, spec: SweepSpec, tasks: Iterable[Task]) -> Iterator[tuple[int, ChunkResult]]:
        """Run ``tasks`` (one Dask task per chunk); yield ``(chunk, result)`` as they end.

        A chunk's task key is fixed by the spec and the chunk, so a task the scheduler
        reruns after a worker died is the same task: it completes once.
        """
        from distributed import as_completed

        digest = spec.digest()[:16]
        queue = iter(tasks)
        window = 2 * max(self.workers, 1)
        chunks: dict[str, int] = {}
        completed = as_completed()

        def submit() -> bool:
            task = next(queue, None)
            if task is None:
                return False
            chunk, start, stop = task
            key = f"fbl-sweep-{digest}-{chunk:05d}"
            future = self.client.submit(run_task, spec, start, stop, key=key, pure=False)
            chunks[key] = chunk
            completed.add(future)
            return True

        for _ in range(window):
            if not submit():
                break
        for future in completed:
            result = future.result()
            chunk = chunks.pop(str(future.key))
            future.release()
            yield chunk, result
            submit()

    def close(self) -> None:
        """Close the client, and the local cluster if this executor started it."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


async def _identity(address: str, timeout: float) -> object:
    from distributed.comm import connect

    comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
    try:
        await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
        return await asyncio.wait_for(comm.read(), timeout)
    finally:
        comm.abort()


def probe_scheduler(address: str, timeout: float) -> None:
    """Ask the scheduler at ``address`` who it is; give up after ``timeout`` seconds.

    ``distributed.Client(address, timeout=...)`` bounds the TCP connection, but it waits
    without end for a server that accepts the connection and never answers; this probe
    bounds the whole exchange (on its own event loop, in a thread of its own).

    Raises
    ------
    TimeoutError
        If the scheduler does not answer in time.
    OSError
        If the connection is refused or fails.
    """
    with ThreadPoolExecutor(max_workers=1) as pool:
        future = pool.submit(asyncio.run, _identity(address, timeout))
        try:
            reply = future.result(timeout=timeout + 1.0)
        except FutureTimeout:
            raise TimeoutError(f"no answer within {timeout:g} s") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise OSError(
            f"the server at {address} is not a Dask scheduler (it answered {reply!r:.80})"
        )
