"""What the unmodelled-dynamics plant costs: MuJoCo bare, with drives, with the wrappers.

Run: python benchmarks/bench_compare.py
The thesis run (two-link, CTC, quintic 0 -> 1 rad in 2 s, 1 kHz, zero-order hold) through
``fbl_pin.simulate`` on: the bare ``MuJoCoPlant``; the same with the geared drives'
friction and rotor inertia (``dof_damping``, ``dof_frictionloss``, ``dof_armature``:
MuJoCo's friction-loss constraint is solved every step); and that plant behind
``QuantisedEncoder`` and ``ComputationDelay`` (the Python wrappers). Timed interleaved,
round by round, minimum over the rounds; ratios to the bare plant. Goal: the two wrappers
together add at most half a run (<= 1.5x).
"""

from __future__ import annotations

import argparse

import numpy as np

from _timing import interleaved_best
from fbl_pin import ComputedTorque, MuJoCoPlant, Quintic, load_robot, simulate, unmodelled_plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="interleaved rounds (>= 7)")
    repeats = max(7, parser.parse_args().repeats)
    robot = load_robot("two_link")
    quintic = Quintic(np.zeros(2), np.ones(2), 2.0)
    controller = ComputedTorque(robot)
    plants = {
        "mujoco": MuJoCoPlant(robot),
        "mujoco + drives": unmodelled_plant(robot, encoder=False, delay=False),
        "+ encoder + delay": unmodelled_plant(robot),
    }
    runs = {
        name: (lambda plant=plant: simulate(plant, controller, quintic))
        for name, plant in plants.items()
    }
    best = interleaved_best(runs, repeats)
    print(f"two-link CTC, 2 s at 1 kHz (2000 samples), fbl_pin.simulate, min of {repeats}")
    for name, plant in plants.items():
        error = max(runs[name]().metrics.max_abs_error)
        print(
            f"  {name:<18} {plant.engine:<22} {best[name] * 1e3:8.2f} ms "
            f"({best[name] / 2000 * 1e6:5.2f} µs/sample, x{best[name] / best['mujoco']:4.2f}; "
            f"max error {error:.3e} rad)"
        )
    wrapped = best["+ encoder + delay"] / best["mujoco + drives"]
    print(f"  wrappers: x{wrapped:4.2f} on the drive plant (goal <= 1.5)")


if __name__ == "__main__":
    main()
