"""Feedback linearization against numeric computed torque, in one process.

Run: python benchmarks/bench_feedback_linearization.py
For two_link, ur5 and panda it prints
- the time to build the symbolic FL law (kernel call + Lie derivatives + CasADi Function)
  and to compile it to C (first time; later runs hit the cache);
- the per-call cost of Controller.compute: numeric Pinocchio CTC (pin.rnea), the FL law in
  CasADi's virtual machine, the FL law as compiled C (the default);
- the per-sample cost of a 2 s / 1 kHz sampled simulation with each, and the ratio
  FL / CTC (goal: <= 2).
The kernel build itself (once per installation) is measured by bench_kernel.py.
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from _timing import best_of
from fbl_pin import ComputedTorque, Quintic, load_robot, simulate
from fbl_pin.codegen import cache_folder
from fbl_pin.controllers import FeedbackLinearization


def main() -> None:
    print(f"(compiled laws are cached in {cache_folder()}; delete it to time cold compiles)")
    header = (
        f"{'robot':<10}{'build':>9}{'compile':>9}{'ctc':>9}{'fl vm':>9}{'fl C':>9}"
        f"{'C/ctc':>7}{'sim ctc':>10}{'sim fl':>10}{'ratio':>7}"
    )
    print(header)
    for name in ("two_link", "ur5", "panda"):
        robot = load_robot(name)
        n = robot.nq
        start = time.perf_counter()
        interpreted = FeedbackLinearization(robot, compiled=False)
        build = time.perf_counter() - start
        start = time.perf_counter()
        compiled = FeedbackLinearization(robot)
        compile_time = time.perf_counter() - start
        ctc = ComputedTorque(robot)
        q, v, qd, vd, ad = (np.full(n, x) for x in (0.1, 0.2, 0.3, 0.0, 1.0))
        calls = [
            best_of(partial(law.compute, q, v, qd, vd, ad), number=2000)
            for law in (ctc, interpreted, compiled)
        ]
        middle = (robot.model.lowerPositionLimit + robot.model.upperPositionLimit) / 2
        quintic = Quintic(middle - 0.1, middle + 0.1, 2.0)
        per_sample = [
            best_of(partial(simulate, robot, law, quintic), repeats=5) / 2001
            for law in (ctc, compiled)
        ]
        print(
            f"{name:<10}{build * 1e3:>7.0f}ms{compile_time:>8.2f}s"
            + "".join(f"{c * 1e6:>7.2f}µs" for c in calls)
            + f"{calls[2] / calls[0]:>7.2f}"
            + "".join(f"{s * 1e6:>8.2f}µs" for s in per_sample)
            + f"{per_sample[1] / per_sample[0]:>7.2f}"
        )


if __name__ == "__main__":
    main()
