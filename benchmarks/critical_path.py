"""The latency floor of the specialised compiled loop's plant step: its critical path.

Run: python benchmarks/critical_path.py [--robots ur5 panda] [--ghz 2.6] [--both] [--law]

No timing: a count on the expression graphs the loop compiles. Per robot, the forward
dynamics of ``CompiledClosedLoop(fixed_params=True)`` (inertias folded, quarter turns
exact; Pinocchio's ABA or its CRBA and nonlinear effects solved by the tree's LTDL
factorisation, whichever has fewer instructions: ``compiled_loop._forward_dynamics``) and
the RK4 step of four of them with every one inlined into one graph. ``--both`` also counts
the algorithm not chosen. Each operation is given a latency in cycles (multiply,
add, subtract 4, as on the x86 cores of these machines; divide 14; sin with its cos 40),
and the longest chain of dependent operations from an input to an output is the least
time any schedule on any number of units needs -- up to fused multiply-adds: a multiply
feeding an add counts 8 cycles here and 4 when the compiler fuses them, so the floor may
be up to a third lower where the chain is all such pairs.

What it shows: how much of the step is one chain. If the inlined step's path is close to
four times one forward dynamics', the four stages cannot overlap (each stage's positions
need the previous stage's accelerations), and a faster step needs a shorter chain inside
the forward dynamics, not more parallel hardware. The path in nanoseconds at ``--ghz``
compares with the measured step of ``bench_compiled_loop.py`` (its ``step`` column).

``--law`` also counts the CTC law the loop compiles (its parameters folded, as the
specialised loop does) and the law with the first RK4 stage's forward dynamics in one
graph with common subexpressions merged: how much of a sample the two share (the same
state, the same joint sines and cosines and transforms where the algorithms build them
alike).
"""

from __future__ import annotations

import argparse

import casadi as ca

from fbl_pin import ComputedTorque, load_robot
from fbl_pin.controllers.symbolic_law import LAW_INPUTS, symbolic_form
from fbl_pin.sim.compiled_loop import (
    _exact_placements,
    _forward_dynamics,
    _specialised_candidates,
    _with_fixed_params,
)
from fbl_pin.sim.integrators import rk4_step
from fbl_pin.symbolic import dynamic_parameters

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


def graphs(name: str, *, algorithm: str | None = None) -> tuple[ca.Function, ca.Function]:
    """The specialised loop's forward dynamics, and its RK4 step with all four inlined.

    ``algorithm`` (``"aba"`` or ``"crba_ltdl"``) forces one; by default the loop's choice.
    """
    robot = load_robot(name)
    model = _exact_placements(robot.model)
    params = dynamic_parameters(robot.model)
    if algorithm is None:
        dynamics = _forward_dynamics(model, params)
    else:
        candidates = {f.name(): f for f in _specialised_candidates(model, params)}
        dynamics = candidates[algorithm]
    n = model.nv
    q, v, tau, h = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n), ca.SX.sym("h")
    unused = ca.SX.zeros(dynamics.size1_in("params"))  # the inertias are folded

    def acceleration(qs: ca.SX, vs: ca.SX, _: int) -> ca.SX:
        return dynamics(qs, vs, tau, unused)

    q_next, v_next = rk4_step(acceleration, q, v, h)
    step = ca.Function("step", [q, v, tau, h], [q_next, v_next], {"cse": True})
    return dynamics, step


def law_and_first_stage(name: str) -> tuple[int, int, int]:
    """SX instructions of the folded CTC law, its forward dynamics, and the two merged.

    The merged graph is the law's torque and the forward dynamics at the same state under
    that torque (the first RK4 stage), with common subexpressions merged.
    """
    robot = load_robot(name)
    law = symbolic_form(ComputedTorque(robot))
    symbols = law.law.sx_in()
    tau = _with_fixed_params(law.law, symbols, law.params)[0]
    dynamics = _forward_dynamics(_exact_placements(robot.model), dynamic_parameters(robot.model))
    q, v = symbols[LAW_INPUTS.index("q")], symbols[LAW_INPUTS.index("v")]
    acceleration = dynamics(q, v, tau, ca.SX.zeros(dynamics.size1_in("params")))
    alone = ca.Function("law", symbols, [tau], {"cse": True})
    merged = ca.Function("merged", symbols, [tau, acceleration], {"cse": True})
    return alone.n_instructions(), dynamics.n_instructions(), merged.n_instructions()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    parser.add_argument("--ghz", type=float, default=2.6, help="core clock for the ns column")
    parser.add_argument("--both", action="store_true", help="count both algorithms")
    parser.add_argument(
        "--law", action="store_true", help="count the CTC law and its share with the first stage"
    )
    options = parser.parse_args()
    print(
        f"{'robot':<9}{'dynamics':<11}{'instr':>7}{'path':>7}{'4 x path':>10}{'step instr':>11}"
        f"{'step path':>10}{'overlap':>9}{'step path [ns]':>16}"
    )
    algorithms: list[str | None] = ["aba", "crba_ltdl"] if options.both else [None]
    for name in options.robots:
        for algorithm in algorithms:
            dynamics, step = graphs(name, algorithm=algorithm)
            one, whole = critical_path(dynamics), critical_path(step)
            print(
                f"{name:<9}{dynamics.name():<11}{dynamics.n_instructions():>7}{one:>7}"
                f"{4 * one:>10}{step.n_instructions():>11}{whole:>10}"
                f"{1 - whole / (4 * one):>8.0%}{whole / options.ghz:>16.0f}"
            )
    print(
        "path in cycles; overlap: how much shorter the inlined step's path is than four "
        "forward dynamics'"
    )
    if options.law:
        print(f"\n{'robot':<9}{'CTC law':>8}{'dynamics':>9}{'sum':>7}{'merged':>8}{'shared':>8}")
        for name in options.robots:
            law, dynamics, merged = law_and_first_stage(name)
            shared = law + dynamics - merged
            print(f"{name:<9}{law:>8}{dynamics:>9}{law + dynamics:>7}{merged:>8}{shared:>8}")
        print("SX instructions; shared: what the law and the first stage's dynamics have in common")


if __name__ == "__main__":
    main()
