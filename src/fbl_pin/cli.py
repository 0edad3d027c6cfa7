"""The ``fbl-pin`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._cli_arguments import add_gain_arguments, floats, gains_from_arguments, per_output
from .codegen.cli import add_codegen_command
from .controllers import CONTROLLERS, Controller, make_controller
from .events import Event, MassChange, PlantChange
from .exceptions import FblError, InvalidArgument
from .neural.workflow import add_train_command
from .results import Results
from .robot import load_robot
from .simulate import simulate
from .trajectory import Circle, Cubic, Quintic, Sinusoid, Trajectory


def _add_simulate(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "simulate",
        help="simulate a controller tracking a trajectory",
        description="Simulate a robot under a controller; print the tracking metrics and "
        "write results and plots with --out.",
    )
    parser.add_argument(
        "--robot",
        default="two_link",
        help="built-in name, URDF path or "
        "example-robot-data name (default: two_link, the thesis's arm)",
    )
    parser.add_argument(
        "--controller",
        default="ctc",
        choices=sorted(CONTROLLERS),
        help="control law (default: ctc); "
        + "; ".join(f"{name}: {text}" for name, text in CONTROLLERS.items()),
    )
    parser.add_argument(
        "--compiled",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="evaluate ctc/fl laws through generated, compiled C "
        "(default: numeric Pinocchio for ctc, C for fl)",
    )
    parser.add_argument(
        "--network", type=Path, default=None, help="trained network for nctc/nfl (fbl-pin train)"
    )
    parser.add_argument(
        "--frame", default=None, help="frame controlled by fl-task (default: the last frame)"
    )
    parser.add_argument(
        "--trajectory", default="quintic", choices=["quintic", "cubic", "sinusoid", "circle"]
    )
    parser.add_argument(
        "--q0",
        type=floats,
        default=None,
        help="initial joint positions [rad] (default: the reference's start; needed by fl-task)",
    )
    parser.add_argument(
        "--start",
        type=floats,
        default=None,
        help="start of the reference per output [rad, m for fl-task] "
        "(default: zeros, or the output at --q0)",
    )
    parser.add_argument("--centre", type=floats, default=None, help="circle centre [m]")
    parser.add_argument("--radius", type=float, default=0.2, help="circle radius [m]")
    parser.add_argument(
        "--goal",
        type=floats,
        default=[1.0],
        help="goal per output [rad, m for fl-task], one value for all (default: 1)",
    )
    parser.add_argument("--amplitude", type=floats, default=[0.5], help="sinusoid amplitude [rad]")
    parser.add_argument("--frequency", type=floats, default=[0.5], help="sinusoid frequency [Hz]")
    parser.add_argument("--duration", type=float, default=2.0, help="move and run time [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="sample time [s] (default 1 ms)")
    parser.add_argument("--evaluation", default="sampled", choices=["sampled", "continuous"])
    parser.add_argument("--integrator", default="rk4", choices=["rk4", "rk45"])
    parser.add_argument(
        "--engine",
        default="python",
        choices=["python", "compiled"],
        help="python: the library's loop (every option); compiled: the whole sampled RK4 run "
        "in generated C, 60-100x faster (laws with a CasADi form)",
    )
    parser.add_argument("--substeps", type=int, default=1, help="RK4 steps per sample")
    add_gain_arguments(parser)
    parser.add_argument(
        "--estimate-masses",
        type=floats,
        default=None,
        help="body masses of the controller's model [kg] (default: the plant's)",
    )
    parser.add_argument(
        "--mass-change",
        type=floats,
        default=None,
        help="new plant body masses [kg], e.g. 2.5,1 (thesis)",
    )
    parser.add_argument(
        "--mass-change-time", type=float, default=0.0, help="time of the mass change [s]"
    )
    parser.add_argument(
        "--payload", type=float, default=None, help="payload picked up at --payload-time [kg]"
    )
    parser.add_argument(
        "--payload-frame",
        default=None,
        help="frame carrying the payload (default: the last frame of the model)",
    )
    parser.add_argument("--payload-time", type=float, default=0.0, help="payload pick-up [s]")
    parser.add_argument(
        "--velocity-noise",
        type=float,
        default=0.0,
        help="std of the velocity measurement noise [rad/s]",
    )
    parser.add_argument("--seed", type=int, default=None, help="seed of the noise")
    parser.add_argument("--torque-limit", type=floats, default=None, help="torque limit [N m]")
    parser.add_argument(
        "--out", type=Path, default=None, help="folder for metrics.json, results.npz and plots.png"
    )
    parser.set_defaults(run=_run_simulate)


def _joint_vector(name: str, values: list[float] | None, nq: int, default: float) -> np.ndarray:
    return np.array(per_output(name, [default] if values is None else values, nq))


def _trajectory(args: argparse.Namespace, nq: int, initial: np.ndarray | None) -> Trajectory:
    if args.start is None and initial is not None:
        start = initial
    else:
        start = _joint_vector("start", args.start, nq, 0.0)
    if args.trajectory == "circle":
        if args.centre is None:
            raise InvalidArgument("--trajectory circle needs --centre")
        centre = _joint_vector("centre", args.centre, nq, 0.0)
        return Circle(centre, args.radius, args.duration, duration=args.duration)
    if args.trajectory == "sinusoid":
        return Sinusoid(
            start,
            _joint_vector("amplitude", args.amplitude, nq, 0.5),
            _joint_vector("frequency", args.frequency, nq, 0.5),
            duration=args.duration,
        )
    goal = _joint_vector("goal", args.goal, nq, 1.0)
    profile = Quintic if args.trajectory == "quintic" else Cubic
    return profile(start, goal, args.duration)


def _run_simulate(args: argparse.Namespace) -> int:
    plant = load_robot(args.robot)
    estimate = plant if args.estimate_masses is None else plant.with_masses(args.estimate_masses)
    controller = make_controller(
        args.controller,
        estimate,
        gains_from_arguments(args, plant.nq),
        compiled=args.compiled,
        frame=args.frame,
        network=args.network,
        dt=args.dt,
    )
    q0 = None if args.q0 is None else _joint_vector("q0", args.q0, plant.nq, 0.0)
    if q0 is None and not controller.joint_space:
        raise InvalidArgument(f"--controller {args.controller} needs --q0, the initial joints")
    initial_output = None if q0 is None else controller.output(q0)
    events: list[Event] = []
    if args.mass_change is not None:
        events.append(MassChange(args.mass_change_time, args.mass_change))
    if args.payload is not None:
        frame = args.payload_frame or plant.frame_names()[-1]
        events.append(PlantChange(args.payload_time, plant.with_payload(args.payload, frame)))
    reference = _trajectory(args, controller.output_dimension, initial_output)
    common = {
        "dt": args.dt,
        "q0": q0,
        "substeps": args.substeps,
        "events": events,
        "velocity_noise": args.velocity_noise,
        "seed": args.seed,
        "torque_limit": None
        if args.torque_limit is None
        else per_output("torque-limit", args.torque_limit, plant.nq),
    }
    if args.engine == "compiled":
        from .fast_simulation import simulate_compiled

        if args.evaluation != "sampled" or args.integrator != "rk4":
            raise InvalidArgument("--engine compiled runs --evaluation sampled --integrator rk4")
        results = simulate_compiled(plant, controller, reference, args.duration, **common)
    else:
        results = simulate(
            plant,
            controller,
            reference,
            args.duration,
            evaluation=args.evaluation,
            integrator=args.integrator,
            **common,
        )
    print(format_metrics(results))
    if args.out is not None:
        from .plotting import plot_results

        results.save(args.out)
        plot_results(results, path=args.out / "plots.png")
        print(
            f"wrote {args.out / 'metrics.json'}, {args.out / 'results.npz'}, "
            f"{args.out / 'plots.png'}"
        )
    return 0


def format_metrics(results: Results) -> str:
    """A plain-text table of the tracking metrics of a run, one row per output."""
    metrics = results.metrics
    info = results.info
    names = info.get("output_names") or []
    if len(names) != len(metrics.max_abs_error):
        names = [f"y{i + 1}" for i in range(len(metrics.max_abs_error))]
    width = max(len("output"), *map(len, names)) + 2
    header = (
        f"{info.get('controller')} on {info.get('robot')}: dt = {info.get('dt')} s, "
        f"{info.get('duration')} s, {info.get('evaluation')}\n"
        f"{'output':<{width}}{'max |e|':>12}{'at t [s]':>10}{'RMS e':>12}{'final e':>12}"
    )
    rows = [
        f"{name:<{width}}{peak:>12.3e}{when:>10.3f}{rms:>12.3e}{final:>12.3e}"
        for name, peak, when, rms, final in zip(
            names,
            metrics.max_abs_error,
            metrics.peak_time,
            metrics.rms_error,
            metrics.final_error,
            strict=True,
        )
    ]
    return "\n".join([header, *rows])


def _add_animate(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "animate",
        help="show a saved run in 3-D (meshcat) or export it as an offline HTML page",
        description="Animate the results folder written by `fbl-pin simulate --out`: the arm, "
        "a ghost arm following the reference, and the trace of the last frame.",
    )
    parser.add_argument("results", type=Path, help="results folder (with results.npz)")
    parser.add_argument(
        "--html",
        type=Path,
        default=None,
        help="write a self-contained HTML page that plays offline",
    )
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second")
    parser.add_argument(
        "--trace-frame",
        default=None,
        help="frame whose path is drawn (default: the model's last frame)",
    )
    parser.set_defaults(run=_run_animate)


def _run_animate(args: argparse.Namespace) -> int:
    from . import viz

    results = Results.load(args.results)
    source = results.info.get("robot_source") or results.info.get("robot")
    if not source:
        raise InvalidArgument(f"{args.results} does not say which robot it simulated")
    robot = load_robot(source)
    q_desired = results.y_desired if results.info.get("joint_space", True) else None
    trace = args.trace_frame or robot.frame_names()[-1]
    if args.html is not None:
        path = viz.export_html(
            robot, results.time, results.q, args.html, q_desired, fps=args.fps, trace_frame=trace
        )
        print(f"wrote {path}")
        return 0
    visualizer = viz.animate(
        robot, results.time, results.q, q_desired, fps=args.fps, trace_frame=trace, open=True
    )
    print(f"meshcat is serving the animation at {visualizer.viewer.url()}; Ctrl-C to stop")
    try:
        input()
    except (EOFError, KeyboardInterrupt):
        pass
    viz.close_viewer(visualizer)
    return 0


def _add_reproduce(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "reproduce",
        help="rerun the thesis's two-link studies: figures, table, HTML report",
        description="Rerun chapter 5 of the thesis on the embedded two-link arm (CTC, NCTC, "
        "mass change and retraining, FL, NFL) and set every number it reports beside ours.",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/reproduce"),
        help="output folder (default: out/reproduce)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fewer training iterations (CI); data and runs stay full",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of all training (default 0)")
    parser.add_argument(
        "--no-animation",
        dest="animation",
        action="store_false",
        help="skip the meshcat animation page",
    )
    parser.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    from .studies import reproduce

    start = time.perf_counter()
    reproduction = reproduce(args.out, quick=args.quick, seed=args.seed, animation=args.animation)
    print(reproduction.markdown())
    print(
        f"\nwrote {args.out / 'report.html'}, table.md, table.json and "
        f"{len(reproduction.figures)} figures in {time.perf_counter() - start:.1f} s"
    )
    return 0


def _add_robustness(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "robustness",
        help="Monte Carlo of mass errors: ranking table and heatmaps for every controller",
        description="Run each controller (built on the nominal model; the neural ones trained "
        "on the nominal plant) on plants whose link masses are off by up to "
        "--max-error, through the compiled closed loop on every core.",
    )
    parser.add_argument("--robot", default="two_link", help="robot (default: two_link)")
    parser.add_argument(
        "--controllers",
        default="pd,pd-gravity,ctc,fl,fl-thesis,nctc,nfl",
        help="comma-separated controller names (default: all)",
    )
    parser.add_argument("--runs", type=int, default=1000, help="random runs per controller")
    parser.add_argument(
        "--max-error",
        type=float,
        default=0.5,
        help="largest relative mass error per link (default 0.5 = 50 %%)",
    )
    parser.add_argument(
        "--velocity-noise",
        type=float,
        default=0.0,
        help="std of the velocity measurement noise [rad/s]",
    )
    parser.add_argument("--grid", type=int, default=11, help="heatmap points per axis")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument(
        "--quick", action="store_true", help="fewer training iterations for the neural controllers"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/robustness"),
        help="output folder (default: out/robustness)",
    )
    parser.set_defaults(run=_run_robustness)


def _run_robustness(args: argparse.Namespace) -> int:
    from .neural.workflow import DEFAULT_NFL_ITERATIONS, train_nctc, train_nfl
    from .studies import mass_error_sweep

    plant = load_robot(args.robot)
    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    swept = sorted(set(CONTROLLERS) - {"nctc-online", "fl-task"})  # no fixed compiled form
    unknown = [name for name in names if name not in swept]
    if unknown or not names:
        raise InvalidArgument(f"--controllers: cannot sweep {unknown}; choose from {swept}")
    iterations = 150 if args.quick else None
    controllers: dict[str, Controller] = {}
    for name in names:
        if name == "nctc":
            from .controllers import NeuralComputedTorque

            network, _ = train_nctc(plant, seed=args.seed, iterations=iterations, progress=True)
            controllers[name] = NeuralComputedTorque(network)
        elif name.startswith("nfl"):
            from .controllers import NeuroFeedbackLinearization

            affine, _ = train_nfl(
                plant,
                seed=args.seed,
                progress=True,
                iterations=DEFAULT_NFL_ITERATIONS if iterations is None else iterations,
            )
            controllers[name] = NeuroFeedbackLinearization(affine, feedforward=name == "nfl-ff")
        else:
            controllers[name] = make_controller(name, plant)
    start = time.perf_counter()
    robustness = mass_error_sweep(
        plant,
        controllers,
        runs=args.runs,
        max_relative_error=args.max_error,
        velocity_noise=args.velocity_noise,
        grid_points=args.grid,
        seed=args.seed,
    )
    robustness.save(args.out)
    print(robustness.markdown())
    print(
        f"\n{args.runs} runs per controller in {time.perf_counter() - start:.1f} s; wrote "
        f"{args.out / 'robustness.md'}, robustness.json and robustness.png"
    )
    return 0


def _add_build_kernel(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "build-kernel",
        help="compile the symbolic-dynamics kernel now (else on first use, about 3 min)",
        description="Compile the C++ kernel that runs Pinocchio's algorithms on CasADi symbols "
        "into the per-user cache. It is built once per installation of pin and casadi.",
    )
    parser.add_argument("--force", action="store_true", help="rebuild even if cached")
    parser.set_defaults(run=_run_build_kernel)


def _run_build_kernel(args: argparse.Namespace) -> int:
    from .symbolic import build_kernel

    print(f"kernel: {build_kernel(force=args.force)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fbl-pin`` with all its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="fbl-pin",
        description="Trajectory-tracking control of URDF manipulators: computed torque, "
        "feedback linearization and their neural twins.",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    _add_simulate(commands)
    add_train_command(commands)
    _add_animate(commands)
    add_codegen_command(commands)
    _add_reproduce(commands)
    _add_robustness(commands)
    _add_build_kernel(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fbl-pin`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except FblError as error:
        print(f"fbl-pin: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
