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


def microseconds(seconds: float) -> str:
    """Format a duration in microseconds."""
    return f"{seconds * 1e6:9.2f} µs"
