"""Monte Carlo of mass errors: 1000 two-link CTC runs through the compiled loop.

Run: python benchmarks/bench_monte_carlo.py
Prints the wall time of 1000 runs of the thesis quintic (2 s at 1 kHz, RK4, ZOH) with
random mass errors within ±50 % for CTC, on 1 and on 2 threads (goal: <= 2 s), next to
the same runs through the Python loop (``fbl_pin.simulate``, extrapolated from 20 runs).
"""

from __future__ import annotations

import time

import numpy as np

from fbl_pin import ComputedTorque, Quintic, load_robot, simulate
from fbl_pin.studies import mass_error_sweep


def main() -> None:
    plant = load_robot("two_link")
    ctc = {"ctc": ComputedTorque(plant)}
    mass_error_sweep(plant, ctc, runs=10, grid_points=0, progress=False)  # compile, warm up
    timings = {}
    for workers in (1, 2):
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            mass_error_sweep(plant, ctc, runs=1000, grid_points=0, workers=workers, progress=False)
            best = min(best, time.perf_counter() - start)
        timings[workers] = best
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    start = time.perf_counter()
    for factor in np.linspace(0.5, 1.5, 20):
        simulate(plant.with_mass_scale([factor, 2.0 - factor]), ctc["ctc"], quintic)
    python = (time.perf_counter() - start) / 20 * 1000
    print("1000 two-link CTC runs, mass errors within ±50 % (best of 3)")
    print(f"  compiled loop, 1 thread   {timings[1]:7.3f} s")
    print(f"  compiled loop, 2 threads  {timings[2]:7.3f} s   (goal <= 2 s)")
    print(f"  Python loop (simulate)    {python:7.1f} s   ratio {python / timings[2]:6.0f}x")


if __name__ == "__main__":
    main()
