"""The library's simulator against a bare loop of the same Pinocchio calls, in one process.

Run: python benchmarks/bench_simulation.py
Contenders, for the thesis run (two-link, CTC, quintic 0 -> 1 rad in 2 s, 1 kHz, RK4):
- bare loop: CTC via pin.rnea and one RK4 step of pin.aba per sample, nothing else;
- fbl_pin.simulate: the same physics through the library's objects (controller, events,
  recording, divergence checks).
Also the per-call cost of each controller's ``compute`` on two_link, ur5 and panda.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from _timing import best_of, microseconds
from fbl_pin import PD, ComputedTorque, Quintic, load_robot, simulate


def bare_loop(model: pin.Model, data: pin.Data, samples: int, dt: float) -> np.ndarray:
    """Hand-written CTC + RK4 loop: the physics floor the library is measured against."""
    trajectory = Quintic([0.0, 0.0], [1.0, 1.0], 2.0).sample(np.arange(samples + 1) * dt)
    qd, vd, ad = trajectory
    kp, kv = 100.0, 20.0
    q, v = np.zeros(2), np.zeros(2)
    history = np.empty((samples + 1, 2))
    for k in range(samples + 1):
        tau = pin.rnea(model, data, q, v, ad[k] + kv * (vd[k] - v) + kp * (qd[k] - q))
        history[k] = q
        if k == samples:
            break
        a1 = pin.aba(model, data, q, v, tau)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = pin.aba(model, data, q2, v2, tau)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3 = pin.aba(model, data, q3, v3, tau)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = pin.aba(model, data, q4, v4, tau)
        q = q + dt / 6 * (v + 2 * (v2 + v3) + v4)
        v = v + dt / 6 * (a1 + 2 * (a2 + a3) + a4)
    return history


def per_call(function: Callable[..., object], *args: object) -> float:
    """Cost of one call of ``function(*args)`` [s], min of 7 x 2000 calls."""
    return best_of(lambda: function(*args), number=2000)


def main() -> None:
    robot = load_robot("two_link")
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    controller = ComputedTorque(robot)
    bare = best_of(lambda: bare_loop(robot.model, robot.data, 2000, 1e-3))
    library = best_of(lambda: simulate(robot, controller, quintic))
    same = np.abs(
        bare_loop(robot.model, robot.data, 2000, 1e-3) - simulate(robot, controller, quintic).q
    ).max()
    print("two-link CTC, 2 s at 1 kHz, RK4 (min of 7)")
    print(f"  bare Python loop   {bare * 1e3:8.2f} ms")
    print(
        f"  fbl_pin.simulate   {library * 1e3:8.2f} ms   ratio {library / bare:5.2f} (goal <= 1.5)"
    )
    print(f"  max |q_bare - q_library| = {same:.1e} rad")
    print("\nper-call cost of Controller.compute (min of 7 x 2000 calls)")
    print(f"  {'robot':<10}{'pd':>14}{'pd-gravity':>14}{'ctc':>14}{'pin.rnea alone':>18}")
    for name in ("two_link", "ur5", "panda"):
        arm = load_robot(name)
        q, v = np.full(arm.nq, 0.1), np.full(arm.nq, 0.2)
        qd, vd, ad = np.full(arm.nq, 0.3), np.zeros(arm.nq), np.ones(arm.nq)
        laws = (PD(arm), PD(arm, gravity_compensation=True), ComputedTorque(arm))
        costs = [per_call(law.compute, q, v, qd, vd, ad) for law in laws]
        rnea = per_call(pin.rnea, arm.model, arm.data, q, v, ad)
        print(
            f"  {name:<10}"
            + "".join(f"{microseconds(c):>14}" for c in costs)
            + f"{microseconds(rnea):>18}"
        )


if __name__ == "__main__":
    main()
