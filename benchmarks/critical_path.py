"""The latency floor of the specialised compiled loop's plant step: its critical path.

Run: python benchmarks/critical_path.py [--robots ur5 panda] [--ghz 2.6]

No timing: a count on the expression graphs the loop compiles. Per robot, the forward
dynamics (Pinocchio's ABA on CasADi SX, inertias folded, quarter turns exact: what
``CompiledClosedLoop(fixed_params=True)`` generates) and the RK4 step of four of them with
every ABA inlined into one graph. Each operation is given a latency in cycles (multiply,
add, subtract 4, as on the x86 cores of these machines; divide 14; sin with its cos 40),
and the longest chain of dependent operations from an input to an output is the least
time any schedule on any number of units needs -- up to fused multiply-adds: a multiply
feeding an add counts 8 cycles here and 4 when the compiler fuses them, so the floor may
be up to a third lower where the chain is all such pairs.

What it shows: how much of the step is one chain. If the inlined step's path is close to
four times one ABA's, the four stages cannot overlap (each stage's positions need the
previous stage's accelerations), and a faster step needs a shorter chain inside the ABA,
not more parallel hardware. The path in nanoseconds at ``--ghz`` compares with the
measured step of ``bench_compiled_loop.py`` (its ``step`` column).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import casadi as ca

from fbl_pin import load_robot
from fbl_pin.sim.compiled_loop import _exact_placements
from fbl_pin.sim.integrators import rk4_step
from fbl_pin.symbolic import dynamic_parameters, symbolic_dynamics

#: Latency of an SX operation [cycles]; unlisted arithmetic counts as an add.
LATENCY = {ca.OP_MUL: 4, ca.OP_ADD: 4, ca.OP_SUB: 4, ca.OP_DIV: 14, ca.OP_SIN: 40, ca.OP_COS: 40}
#: Operations that cost nothing on the path (values known before the step starts).
FREE = (ca.OP_INPUT, ca.OP_CONST)


def critical_path(function: ca.Function) -> int:
    """Cycles of the longest dependent chain of an SX Function's algorithm."""
    ready: dict[int, int] = {}  # work-vector slot -> cycle its value is ready
    longest = 0
    for k in range(function.n_instructions()):
        operation = function.instruction_id(k)
        inputs = function.instruction_input(k)
        if operation == ca.OP_OUTPUT:
            longest = max(longest, ready.get(inputs[0], 0))
            continue
        start = (
            0 if operation in FREE else max((ready.get(i, 0) for i in inputs if i >= 0), default=0)
        )
        done = start + (0 if operation in FREE else LATENCY.get(operation, 4))
        for slot in function.instruction_output(k):
            ready[slot] = done
    return longest


def graphs(name: str) -> tuple[ca.Function, ca.Function]:
    """The specialised loop's ABA, and its RK4 step with the four ABAs inlined."""
    robot = load_robot(name)
    model = _exact_placements(robot.model)
    dynamics = symbolic_dynamics(model)
    n = model.nv
    q, v, tau, h = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n), ca.SX.sym("h")
    params = ca.SX(ca.DM(dynamic_parameters(robot.model)))
    aba = ca.Function("aba", [q, v, tau], [dynamics.aba(q, v, tau, params)], {"cse": True})
    acceleration: Callable[..., ca.SX] = lambda qs, vs, _: aba(qs, vs, tau)  # noqa: E731
    q_next, v_next = rk4_step(acceleration, q, v, h)
    step = ca.Function("step", [q, v, tau, h], [q_next, v_next], {"cse": True})
    return aba, step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    parser.add_argument("--ghz", type=float, default=2.6, help="core clock for the ns column")
    options = parser.parse_args()
    print(
        f"{'robot':<8}{'ABA instr':>10}{'ABA path':>10}{'4 x ABA':>9}{'step instr':>11}"
        f"{'step path':>10}{'overlap':>9}{'step path [ns]':>16}"
    )
    for name in options.robots:
        aba, step = graphs(name)
        one, whole = critical_path(aba), critical_path(step)
        print(
            f"{name:<8}{aba.n_instructions():>10}{one:>10}{4 * one:>9}{step.n_instructions():>11}"
            f"{whole:>10}{1 - whole / (4 * one):>8.0%}{whole / options.ghz:>16.0f}"
        )
    print("path in cycles; overlap: how much shorter the inlined step's path is than 4 ABAs'")


if __name__ == "__main__":
    main()
