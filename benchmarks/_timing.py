"""Timing helpers shared by the benchmark scripts (min over repeats: robust to noise)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_of(function: Callable[[], object], repeats: int = 7, number: int = 1) -> float:
    """Smallest wall time of ``number`` calls over ``repeats`` tries, per call [s]."""
    function()  # warm-up: imports, caches, first allocations
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def interleaved_best(runs: dict[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    """Smallest wall time of each run [s], over ``rounds`` rounds that take turns.

    Every round times each run once (after :func:`best_of`'s warm-up), so a slow spell of
    the machine falls on all contenders alike.
    """
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(rounds):
        for name, run in runs.items():
            best[name] = min(best[name], best_of(run, repeats=1))
    return best


def microseconds(seconds: float) -> str:
    """Format a duration in microseconds."""
    return f"{seconds * 1e6:9.2f} µs"
