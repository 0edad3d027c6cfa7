"""The MuJoCo plant against the Pinocchio plant, the same closed loop, in one process.

Run: python benchmarks/bench_plants.py
The thesis run (two-link, CTC, quintic 0 -> 1 rad in 2 s, 1 kHz, zero-order hold) through
``fbl_pin.simulate`` on each plant: ``PinocchioPlant`` (its default: the RK4 step of
Pinocchio's ABA as one compiled call), ``PinocchioPlant(step="numeric")`` (RK4 of
``pin.aba`` in Python, the reference) and ``MuJoCoPlant`` (``mj_step`` with MuJoCo's RK4).
They are timed interleaved, round by round (each round: one warm-up and one timed run per
plant), so that a slow spell of the machine hits all; the minimum over the rounds is
reported. Goal: MuJoCo / Pinocchio <= 2.
"""

from __future__ import annotations

import argparse

import numpy as np

from _timing import interleaved_best
from fbl_pin import ComputedTorque, MuJoCoPlant, PinocchioPlant, Quintic, load_robot, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="interleaved rounds (>= 7)")
    repeats = max(7, parser.parse_args().repeats)
    robot = load_robot("two_link")
    quintic = Quintic(np.zeros(2), np.ones(2), 2.0)
    controller = ComputedTorque(robot)
    plants = {
        "pinocchio": PinocchioPlant(robot),
        "numeric": PinocchioPlant(robot, step="numeric"),
        "mujoco": MuJoCoPlant(robot),
    }
    runs = {
        name: (lambda plant=plant: simulate(plant, controller, quintic))
        for name, plant in plants.items()
    }
    best = interleaved_best(runs, repeats)
    results = {name: run() for name, run in runs.items()}
    same = np.abs(results["mujoco"].q - results["pinocchio"].q).max()
    errors = {name: result.metrics.max_abs_error for name, result in results.items()}
    print(f"two-link CTC, 2 s at 1 kHz (2000 samples), fbl_pin.simulate, min of {repeats}")
    for name in plants:
        error = " / ".join(f"{e:.3e}" for e in errors[name])
        print(
            f"  {name:<10} {best[name] * 1e3:8.2f} ms   ({best[name] / 2000 * 1e6:5.2f} µs/sample, "
            f"max error {error} rad)"
        )
    ratio = best["mujoco"] / best["pinocchio"]
    print(f"  ratio mujoco / pinocchio {ratio:5.2f} (goal <= 2)")
    print(f"  ratio numeric / pinocchio {best['numeric'] / best['pinocchio']:5.2f}")
    exact = np.abs(results["numeric"].q - results["pinocchio"].q).max()
    print(f"  max |q_mujoco - q_pinocchio| = {same:.1e} rad")
    print(f"  max |q_numeric - q_pinocchio| = {exact:.1e} rad")


if __name__ == "__main__":
    main()
