"""Sweep scaling: two-link CTC runs on Dask worker processes and on the thread pool.

Run: python benchmarks/bench_sweep.py [--runs N]
Throughput (runs per second) of N two-link CTC runs (the thesis quintic, 2 s at 1 kHz,
RK4, ZOH, mass errors within ±50 %; default N = 100,000, the issue's benchmark) written to
a Parquet dataset, on a LocalCluster of 1 and of 2 worker processes (goal: 2 workers ≥
1.7× one) and on the thread pool with 1 and 2 threads. Then the driver's peak memory at
10⁴ and 10⁵ runs (each in a fresh process; 2 Dask workers; a 0.05 s move, as the driver's
memory depends on the number of runs and chunks, not on the length of a run): goal flat.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from fbl_pin.studies import DaskExecutor, Sweep, ThreadExecutor, TrajectorySpec, run_sweep

CHUNK = 500


def spec(runs: int, duration: float = 2.0) -> Sweep:
    return Sweep(
        controllers=("ctc",),
        runs=runs,
        seed=0,
        mass_error=0.5,
        trajectory=TrajectorySpec(0.0, 1.0, duration),
    )


def throughput(executor: DaskExecutor | ThreadExecutor, sweep: Sweep) -> float:
    with tempfile.TemporaryDirectory() as folder:
        report = run_sweep(sweep, folder, executor=executor, chunk_size=CHUNK, progress=False)
    return report.runs / report.seconds


def memory_child(runs: int) -> None:
    """Run a sweep of ``runs`` short runs; print the driver's peak memory as JSON."""
    sweep = spec(runs, duration=0.05)
    with DaskExecutor(workers=2) as executor, tempfile.TemporaryDirectory() as folder:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        tracemalloc.start()
        start = time.perf_counter()
        run_sweep(sweep, folder, executor=executor, chunk_size=CHUNK, progress=False)
        seconds = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(
        json.dumps(
            {
                "runs": runs,
                "seconds": seconds,
                "traced_peak_mib": peak / 2**20,
                "maxrss_mib": after / 1024,
                "maxrss_growth_mib": (after - before) / 1024,
            }
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=100_000)
    parser.add_argument("--full", action="store_true", help="100,000 runs (the default)")
    parser.add_argument("--memory-child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child is not None:
        memory_child(args.memory_child)
        return
    runs = 100_000 if args.full else args.runs
    print(f"load average at the start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
    sweep = spec(runs)
    results: dict[str, float] = {}
    for workers in (1, 2):
        with DaskExecutor(workers=workers) as executor:
            throughput(executor, spec(2 * CHUNK * workers))  # warm up: load the loops
            results[f"dask, {workers} worker process(es)"] = throughput(executor, sweep)
    for workers in (1, 2):
        results[f"thread pool, {workers} thread(s)"] = throughput(ThreadExecutor(workers), sweep)
    print(f"{runs} two-link CTC runs (2 s at 1 kHz), chunks of {CHUNK}, into Parquet")
    for name, rate in results.items():
        print(f"  {name:32s} {rate:8.0f} runs/s   {runs / rate:7.1f} s")
    one, two = results["dask, 1 worker process(es)"], results["dask, 2 worker process(es)"]
    print(f"  speed-up 2 / 1 Dask workers: {two / one:.2f}x (goal >= 1.7x)")
    threads = results["thread pool, 2 thread(s)"]
    print(f"  Dask 2 workers / thread pool 2 threads: {two / threads:.2f}")
    print("driver peak memory (0.05 s runs, 2 Dask workers, fresh process each)")
    for size in (10_000, 100_000):
        output = subprocess.run(
            [sys.executable, str(Path(__file__)), "--memory-child", str(size)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        m = json.loads(output.strip().splitlines()[-1])
        print(
            f"  {size:7d} runs: traced peak {m['traced_peak_mib']:6.2f} MiB, max RSS "
            f"{m['maxrss_mib']:6.1f} MiB (+{m['maxrss_growth_mib']:.1f} MiB during the "
            f"sweep), {m['seconds']:.1f} s"
        )
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
