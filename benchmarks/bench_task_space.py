"""The redundant task-space law on Panda against numeric computed torque, in one process.

Run: python benchmarks/bench_task_space.py
On Panda (9 joints, the hand's position, a posture task in the null space; and the 6-D
pose) it prints
- the time to build the CasADi law (kernel call, kinematics, Function) and to compile it
  to C (first time; later runs hit the cache);
- the per-call cost of Controller.compute for numeric Pinocchio CTC (pin.rnea), the
  task-space law with numeric Pinocchio (frame Jacobian, classical acceleration, M⁻¹,
  RNEA), and the task-space law as compiled C (the default of ``fl-task``);
- the per-sample cost of a 2 s / 1 kHz sampled simulation with CTC and with the compiled
  task-space law, and the ratio task / CTC (goal of issue 11: <= 2).
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from _timing import best_of
from fbl_pin import ComputedTorque, Quintic, load_robot, simulate
from fbl_pin.controllers.task_space import NumericTaskSpaceControl, TaskSpaceControl
from fbl_pin.task_trajectory import RestToRestCircle

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])


def main() -> None:
    robot = load_robot("panda")
    n = robot.nq
    ctc = ComputedTorque(robot)
    q, v = READY + 0.05, np.full(n, 0.2)
    joint_reference = (READY, np.zeros(n), np.ones(n))
    ctc_call = best_of(partial(ctc.compute, q, v, *joint_reference), number=2000)
    quintic = Quintic(READY - 0.1, READY + 0.1, 2.0)
    ctc_sample = best_of(partial(simulate, robot, ctc, quintic), repeats=5) / 2001
    print(f"numeric CTC on panda: {ctc_call * 1e6:.2f} µs per call, {ctc_sample * 1e6:.2f} µs")
    print(
        f"{'output':<10}{'build':>9}{'compile':>9}{'num.':>10}{'C':>10}{'C/ctc':>7}"
        f"{'sim task':>11}{'ratio':>7}"
    )
    hand = robot.frame_position(READY, "panda_hand")
    for output in ("position", "pose"):
        options = {"frame": "panda_hand", "output": output, "posture": READY}
        start = time.perf_counter()
        TaskSpaceControl(robot, compiled=False, **options)
        build = time.perf_counter() - start
        start = time.perf_counter()
        compiled = TaskSpaceControl(robot, **options)
        compile_time = time.perf_counter() - start
        numeric = NumericTaskSpaceControl(robot, **options)
        m = compiled.output_dimension
        reference = (numeric.output(q), np.zeros(m), np.ones(m))
        calls = [
            best_of(partial(law.compute, q, v, *reference), number=2000)
            for law in (numeric, compiled)
        ]
        if output == "position":
            task_reference = RestToRestCircle(hand - [0.05, 0.0, 0.0], 0.05, 2.0)
            sample = (
                best_of(partial(simulate, robot, compiled, task_reference, q0=READY), repeats=5)
                / 2001
            )
            simulated = f"{sample * 1e6:>9.2f}µs{sample / ctc_sample:>7.2f}"
        else:
            simulated = ""
        print(
            f"{output:<10}{build * 1e3:>7.0f}ms{compile_time:>8.2f}s"
            + "".join(f"{c * 1e6:>8.2f}µs" for c in calls)
            + f"{calls[1] / ctc_call:>7.2f}"
            + simulated
        )


if __name__ == "__main__":
    main()
