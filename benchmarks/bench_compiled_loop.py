"""The compiled closed loop, specialised and parameterised, against MuJoCo's loop in C.

Run: python benchmarks/bench_compiled_loop.py [--robots two_link ur5 panda] [--build-time]

Per robot, computed torque tracking a quintic (0 -> 0.5 rad on every joint in 2 s, 1 kHz,
one RK4 step per sample, 2000 samples):

- ``fbl_pin fixed``: :class:`fbl_pin.sim.CompiledClosedLoop` with ``fixed_params=True``
  (the plant's and the controller's inertias folded into the C, CSE, ``-Os -march=native``,
  the cheaper forward dynamics for the arm, printed in the ``dynamics`` column; what
  :func:`fbl_pin.simulate_compiled` runs when no event changes the inertias);
- ``fbl_pin generic``: the same loop with the inertias as inputs (``-O2``; the Monte Carlo's);
- ``MuJoCo C``: ``benchmarks/mujoco_loop_driver.c`` compiled against the mujoco wheel's
  ``libmujoco`` and headers: ``mj_inverse`` for the same computed torque and ``mj_step`` with
  MuJoCo's RK4 on fbl_pin's ``MuJoCoPlant`` model of the same URDF, all in C.

- ``plant step``: the fixed loop's own plant step alone (its four forward dynamics and the
  RK4 arithmetic, the same generated C and flags) in a C driver,
  ``benchmarks/plant_step_driver.c``: the least any loop that simulates this plant by RK4
  costs per sample, before the controller. ``step/budget`` compares it with an eighth of
  MuJoCo's loop (the issue's 8x): above 1, no controller fits the budget.

Each contender's time is the minimum of ``--repeats`` runs, in interleaved rounds of 3 runs
each (the C driver times its own runs, without process start-up), reported per sample. The
fixed and generic fbl_pin histories are compared (goal <= 1e-12), and MuJoCo's joint angles
with fbl_pin's (two engines, one model: they agree to the integration error).
``--build-time`` also times a first build of the fixed loop (CasADi C generation and the
compiler) by forcing a fresh library. ``--extra-flags "..."`` adds a contender: the fixed
loop built with these flags on top of ``FAST_LOOP_FLAGS`` (e.g. the reassociation of
``-fassociative-math -fno-signed-zeros -fno-trapping-math``), its time and its distance
from the generic loop.
"""

from __future__ import annotations

import argparse
import hashlib
import shlex
import struct
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np

from _timing import best_of
from fbl_pin import ComputedTorque, MuJoCoPlant, Quintic, load_robot
from fbl_pin.codegen import cache_folder
from fbl_pin.sim import CompiledClosedLoop
from fbl_pin.sim.compiled_loop import FAST_LOOP_FLAGS
from fbl_pin.toolchain.build import find_compiler

HERE = Path(__file__).resolve().parent
BUILD = cache_folder().parent / "benchmarks"  # next to the codegen cache, out of the repo
SAMPLES, DT = 2000, 1e-3


def mujoco_driver() -> Path:
    """Build (once per source) the C driver against the mujoco wheel's headers and library."""
    source = HERE / "mujoco_loop_driver.c"
    package = Path(mujoco.__file__).parent
    library = next(package.glob("libmujoco.so*"))
    digest = hashlib.sha256(source.read_bytes() + str(library).encode()).hexdigest()[:12]
    executable = BUILD / f"mujoco_loop_driver_{digest}"
    if executable.is_file():
        return executable
    BUILD.mkdir(parents=True, exist_ok=True)
    command = [
        *shlex.split(find_compiler()),
        "-O3",
        "-std=c99",
        "-D_POSIX_C_SOURCE=199309L",
        f"-I{package / 'include'}",
        str(source),
        str(library),
        f"-Wl,-rpath,{package}",
        "-lm",
        "-o",
        str(executable),
    ]
    subprocess.run(command, check=True)
    return executable


def mujoco_c_loop(
    robot_name: str, reference: list[np.ndarray], kp: np.ndarray, kv: np.ndarray, repeats: int
) -> tuple[float, np.ndarray]:
    """Best time of one run [s] and the joint angles of MuJoCo's C loop."""
    robot = load_robot(robot_name)
    plant = MuJoCoPlant(robot, dt=DT)
    if plant._dofs != list(range(robot.nq)):
        raise SystemExit(f"{robot_name}: MuJoCo's joint order differs; the driver assumes it")
    n = robot.nq
    with tempfile.TemporaryDirectory(prefix="fbl_pin_bench_mujoco_") as tmp:
        folder = Path(tmp)
        mujoco.mj_saveModel(plant.model, str(folder / "model.mjb"), None)
        rows = np.hstack(reference)  # (samples + 1, 3 n)
        payload = struct.pack("<3q", SAMPLES, n, repeats) + b"".join(
            np.ascontiguousarray(a, dtype="<f8").tobytes() for a in (np.zeros(2 * n), kp, kv, rows)
        )
        (folder / "input.bin").write_bytes(payload)
        output = subprocess.run(
            [
                str(mujoco_driver()),
                str(folder / "model.mjb"),
                str(folder / "input.bin"),
                str(folder / "q.bin"),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        q = np.fromfile(folder / "q.bin", dtype="<f8").reshape(SAMPLES + 1, n)
    return float(output.stdout.split()[0]), q


def plant_step_seconds(step: ca.Function, nq: int, repeats: int) -> float:
    """Best time of one RK4 step of the plant [s], the generated C alone in a C driver."""
    with tempfile.TemporaryDirectory(prefix="fbl_pin_bench_step_") as tmp:
        folder = Path(tmp)
        generator = ca.CodeGenerator("step.c", {"with_header": True})
        generator.add(step)
        generator.generate(f"{folder}/")
        executable = folder / "plant_step_driver"
        command = [
            *shlex.split(find_compiler()),
            "-std=c99",  # as the loop's library (toolchain.build.STRICT_FLAGS)
            *FAST_LOOP_FLAGS,
            "-D_POSIX_C_SOURCE=199309L",
            f"-Dstep={step.name()}",
            f"-Dstep_work={step.name()}_work",
            f"-I{folder}",
            str(folder / "step.c"),
            str(HERE / "plant_step_driver.c"),
            "-lm",
            "-o",
            str(executable),
        ]
        subprocess.run(command, check=True)
        output = subprocess.run(
            [str(executable), str(nq), str(SAMPLES), str(repeats)],
            check=True,
            capture_output=True,
            text=True,
        )
    return float(output.stdout.split()[0])


def first_build_seconds(controller: ComputedTorque, robot: object) -> float:
    """Wall time of a fresh build of the fixed loop (a unique flag defeats the cache)."""
    tag = f"-DFBL_PIN_BENCH_BUILD={time.time_ns()}"
    start = time.perf_counter()
    loop = CompiledClosedLoop(controller, robot, fixed_params=True, flags=(*FAST_LOOP_FLAGS, tag))  # type: ignore[arg-type]
    elapsed = time.perf_counter() - start
    del loop
    return elapsed


def history_gap(a: object, b: object) -> float:
    """Largest difference of two runs' q, v, tau and y histories."""
    return max(float(np.abs(getattr(a, f) - getattr(b, f)).max()) for f in ("q", "v", "tau", "y"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["two_link", "ur5", "panda"])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--build-time", action="store_true", help="time a fresh fixed build")
    parser.add_argument("--extra-flags", help="also time the fixed loop with these flags added")
    options = parser.parse_args()
    extra = shlex.split(options.extra_flags) if options.extra_flags else []
    print(f"2 s at 1 kHz ({SAMPLES} samples), CTC, RK4; minimum of {options.repeats} runs")
    print(
        f"{'robot':<9}{'dynamics':>10}{'fixed':>10}{'generic':>10}{'MuJoCo C':>10}{'step':>10}"
        "   [us/sample]"
        f"{'MuJoCo/fixed':>14}{'generic/fixed':>15}{'step/budget':>13}"
        f"{'|fixed-generic|':>17}{'|q_mj-q|':>10}"
        + (f"{'build [s]':>11}" if options.build_time else "")
        + (f"{'+flags':>9}{'|+flags-generic|':>18}" if extra else "")
    )
    for name in options.robots:
        robot = load_robot(name)
        n = robot.nq
        controller = ComputedTorque(robot)
        trajectory = Quintic(np.zeros(n), np.full(n, 0.5), 2.0)
        reference = list(trajectory.sample(np.arange(SAMPLES + 1) * DT))
        zeros = np.zeros(n)
        build = first_build_seconds(controller, robot) if options.build_time else None
        fixed = CompiledClosedLoop(controller, robot, fixed_params=True)
        generic = CompiledClosedLoop(controller, robot)
        loops = [("fixed", fixed), ("generic", generic)]
        if extra:
            flags = (*FAST_LOOP_FLAGS, *extra)
            loops.append(
                ("flags", CompiledClosedLoop(controller, robot, fixed_params=True, flags=flags))
            )
        runs = {
            label: (lambda loop=loop, x=zeros, r=reference: loop.run(x, x, *r, DT))
            for label, loop in loops
        }
        gains = controller.gains
        kp = np.broadcast_to(np.asarray(gains.kp, dtype=float), (n,)).copy()
        kv = np.broadcast_to(np.asarray(gains.kv, dtype=float), (n,)).copy()
        # Interleaved rounds (each contender 3 runs per round), so that a slow spell of the
        # shared machine hits all three; the minimum over all runs is kept.
        best = dict.fromkeys((*runs, "mujoco", "step"), np.inf)
        for _ in range(max(1, options.repeats // 3)):
            for label, run in runs.items():
                best[label] = min(best[label], best_of(run, repeats=3))
            seconds, q_mujoco = mujoco_c_loop(name, reference, kp, kv, 3)
            best["mujoco"] = min(best["mujoco"], seconds)
            step = plant_step_seconds(fixed.functions["plant"], n, 3) * SAMPLES
            best["step"] = min(best["step"], step)
        a, b = runs["fixed"](), runs["generic"]()
        per = {label: seconds / SAMPLES * 1e6 for label, seconds in best.items()}
        print(
            f"{name:<9}{fixed.forward_dynamics_algorithm:>10}{per['fixed']:>10.3f}"
            f"{per['generic']:>10.3f}{per['mujoco']:>10.3f}"
            f"{per['step']:>10.3f}{'':>14}{per['mujoco'] / per['fixed']:>14.1f}x"
            f"{per['generic'] / per['fixed']:>14.2f}x{per['step'] / (per['mujoco'] / 8):>13.2f}"
            f"{history_gap(a, b):>17.1e}"
            f"{np.abs(q_mujoco - a.q).max():>10.1e}"
            + (f"{build:>11.1f}" if build is not None else "")
            + (f"{per['flags']:>9.3f}{history_gap(runs['flags'](), b):>18.1e}" if extra else "")
        )


if __name__ == "__main__":
    main()
