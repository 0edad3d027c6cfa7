"""``fbl-pin simulate``: one run of a controller on a plant; metrics, results and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .._validation import check_positive
from ..controllers.mid_sample import SAMPLINGS
from ..controllers.registry import LAWS, get_law, make_controller
from ..exceptions import InvalidArgument
from ..results import Results
from ..robot import Robot, load_robot
from ..sim.events import Event, MassChange, PlantChange
from ..sim.loop import simulate
from ..sim.plant import Plant
from ..sim.plants import PinocchioPlant, make_plant
from ..sim.setup import check_run_size
from ..trajectory import Circle, Cubic, Quintic, Sinusoid, Trajectory
from .arguments import (
    add_gain_arguments,
    add_plant_argument,
    add_task_space_arguments,
    check_gain_arguments,
    check_output_folder,
    floats,
    gains_from_arguments,
    given,
    integer,
    per_output,
    refuse_together,
    refuse_without,
    task_space_arguments,
)

#: The laws that take ``--compiled`` / ``--no-compiled`` (from the registry).
COMPILABLE_LAWS = tuple(name for name, law in LAWS.items() if law.takes_compiled)
#: The options of each reference shape: an option of another shape is refused.
TRAJECTORY_OPTIONS = {
    "quintic": ("start", "goal"),
    "cubic": ("start", "goal"),
    "sinusoid": ("start", "amplitude", "frequency"),
    "circle": ("centre", "radius"),
}
#: What ``--out`` holds after the run.
OUTPUT_FILES = ("metrics.json", "results.npz", "plots.png")


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``simulate`` to the sub-commands of ``fbl-pin``."""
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
        choices=list(LAWS),
        help="control law (default: ctc); "
        + "; ".join(f"{name}: {law.description}" for name, law in LAWS.items()),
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
    parser.add_argument(
        "--radius", type=float, default=None, help="circle radius [m] (default 0.2)"
    )
    parser.add_argument(
        "--goal",
        type=floats,
        default=None,
        help="goal of quintic/cubic per output [rad, m for fl-task], one value for all "
        "(default: 1); negative values as --goal -0.5,1.5 or --goal=-0.5,1.5",
    )
    parser.add_argument(
        "--amplitude", type=floats, default=None, help="sinusoid amplitude [rad] (default 0.5)"
    )
    parser.add_argument(
        "--frequency", type=floats, default=None, help="sinusoid frequency [Hz] (default 0.5)"
    )
    parser.add_argument("--duration", type=float, default=2.0, help="move and run time [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="sample time [s] (default 1 ms)")
    parser.add_argument("--evaluation", default="sampled", choices=["sampled", "continuous"])
    parser.add_argument("--integrator", default="rk4", choices=["rk4", "rk45"])
    add_plant_argument(parser)
    parser.add_argument(
        "--engine",
        default="python",
        choices=["python", "compiled"],
        help="python: the library's loop (every option); compiled: the whole sampled RK4 run "
        "in generated C, 60-100x faster (laws with a CasADi form)",
    )
    parser.add_argument(
        "--substeps", type=integer, default=None, help="RK4 steps per sample (default 1)"
    )
    parser.add_argument(
        "--sampling",
        default=None,
        choices=list(SAMPLINGS),
        help="zoh: the law at the sampling instant, held (default); mid-sample: the law at "
        "the state and reference predicted half a sample ahead with the controller's model, "
        "which cancels the hold's first-order error (--evaluation sampled; either engine)",
    )
    add_gain_arguments(parser)
    add_task_space_arguments(parser)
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
        "--mass-change-time",
        type=float,
        default=None,
        help="time of the mass change [s] (default 0)",
    )
    parser.add_argument(
        "--payload", type=float, default=None, help="payload picked up at --payload-time [kg]"
    )
    parser.add_argument(
        "--payload-frame",
        default=None,
        help="frame carrying the payload (default: the last frame of the model)",
    )
    parser.add_argument(
        "--payload-time", type=float, default=None, help="payload pick-up [s] (default 0)"
    )
    parser.add_argument(
        "--velocity-noise",
        type=float,
        default=None,
        help="std of the velocity measurement noise [rad/s] (default 0); needs --seed",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed of the velocity noise (needed with it)"
    )
    parser.add_argument("--torque-limit", type=floats, default=None, help="torque limit [N m]")
    parser.add_argument(
        "--out", type=Path, default=None, help="folder for metrics.json, results.npz and plots.png"
    )
    parser.set_defaults(run=run)


def _joint_vector(name: str, values: list[float] | None, nq: int, default: float) -> np.ndarray:
    return np.array(per_output(name, [default] if values is None else values, nq))


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse, before any work, options that contradict each other or that the run ignores.

    Every message names both options. Also checks that ``--out`` can be written.

    Raises
    ------
    InvalidArgument
        For a contradiction (``--no-compiled`` with ``--engine compiled``, ...), an option
        without effect (``--frame`` with a joint-space controller, ``--seed`` without
        ``--velocity-noise``, ...) or an ``--out`` that cannot be written.
    """
    law = get_law(args.controller)
    controller = f"--controller {args.controller}"
    check_gain_arguments(args)
    task_space_arguments(args, law.task_space)
    if args.frame is not None and not law.task_space:
        refuse_together(
            "--frame",
            controller,
            f"{args.controller} controls the joints; --frame applies to the task-space "
            f"controllers ({', '.join(name for name, item in LAWS.items() if item.task_space)})",
        )
    if args.compiled is not None and args.controller not in COMPILABLE_LAWS:
        refuse_together(
            "--compiled" if args.compiled else "--no-compiled",
            controller,
            f"only {', '.join(COMPILABLE_LAWS)} have a numeric and a compiled form",
        )
    if args.network is not None and law.network is None:
        refuse_together(
            "--network",
            controller,
            f"{args.controller} uses no network; --network applies to "
            f"{', '.join(name for name, item in LAWS.items() if item.network)}",
        )
    if args.estimate_masses is not None and (law.network is not None or args.controller == "pd"):
        refuse_together(
            "--estimate-masses",
            controller,
            f"{args.controller} uses no model of the arm's masses",
        )
    if args.compiled is False and args.engine == "compiled":
        refuse_together(
            "--no-compiled",
            "--engine compiled",
            "the compiled engine runs the law as generated C; drop one of them",
        )
    if args.sampling == "mid-sample" and args.evaluation != "sampled":
        refuse_together(
            "--sampling mid-sample",
            f"--evaluation {args.evaluation}",
            "it shapes the torque held over each sample; use --evaluation sampled",
        )
    if args.substeps is not None and args.integrator == "rk45":
        refuse_together(
            "--substeps",
            "--integrator rk45",
            "RK45 chooses its own steps (substeps are RK4 steps per sample)",
        )
    for option in ("start", "goal", "amplitude", "frequency", "centre", "radius"):
        if getattr(args, option) is not None and option not in TRAJECTORY_OPTIONS[args.trajectory]:
            users = [name for name, used in TRAJECTORY_OPTIONS.items() if option in used]
            refuse_together(
                f"--{option}",
                f"--trajectory {args.trajectory}",
                f"--{option} shapes the {'/'.join(users)} reference only",
            )
    for option, event, what in (
        ("mass_change_time", "mass_change", "the time of the mass change"),
        ("payload_time", "payload", "the time of the pick-up"),
        ("payload_frame", "payload", "the frame that carries the payload"),
    ):
        if getattr(args, option) is not None and getattr(args, event) is None:
            needed = given(args, option)[0], "--" + event.replace("_", "-")
            refuse_without(*needed, f"it sets {what}; give {needed[1]} or drop {needed[0]}")
    noise = 0.0 if args.velocity_noise is None else args.velocity_noise
    if args.seed is not None and noise == 0.0:
        refuse_without(
            "--seed",
            "--velocity-noise" if args.velocity_noise is None else "a non-zero --velocity-noise",
            "the seed draws the velocity noise only; give --velocity-noise or drop --seed",
        )
    if noise > 0.0 and args.seed is None:
        refuse_without(
            "--velocity-noise",
            "--seed",
            "the noise is drawn from it, so that the run can be reproduced",
        )
    if args.out is not None:
        check_output_folder("--out", args.out, OUTPUT_FILES)


def _trajectory(args: argparse.Namespace, nq: int, initial: np.ndarray | None) -> Trajectory:
    if args.start is None and initial is not None:
        start = initial
    else:
        start = _joint_vector("start", args.start, nq, 0.0)
    if args.trajectory == "circle":
        if args.centre is None:
            raise InvalidArgument("--trajectory circle needs --centre")
        centre = _joint_vector("centre", args.centre, nq, 0.0)
        radius = 0.2 if args.radius is None else args.radius
        return Circle(centre, radius, args.duration, duration=args.duration)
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


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin simulate``; returns 0."""
    check_arguments(args)
    if args.engine == "compiled":
        if args.plant != "pinocchio":
            raise InvalidArgument(
                f"--engine compiled integrates Pinocchio's dynamics in generated C; it cannot "
                f"run --plant {args.plant}: use --engine python with it"
            )
        if args.evaluation != "sampled" or args.integrator != "rk4":
            raise InvalidArgument("--engine compiled runs --evaluation sampled --integrator rk4")
    if args.plant != "pinocchio" and args.integrator != "rk4":
        raise InvalidArgument(f"--plant {args.plant} integrates with rk4 only")
    substeps = 1 if args.substeps is None else args.substeps
    plant = load_robot(args.robot)
    # The size of the run, before a controller is built (which may compile C).
    check_run_size(
        check_positive("duration", args.duration),
        check_positive("dt", args.dt),
        substeps,
        plant.nq,
        max(plant.nq, 3) if get_law(args.controller).task_space else plant.nq,
        evaluation=args.evaluation,
        noise=bool(args.velocity_noise),  # None or 0: no noise
    )
    estimate = plant if args.estimate_masses is None else plant.with_masses(args.estimate_masses)
    task_options = task_space_arguments(args, get_law(args.controller).task_space)
    outputs = plant.nq
    if task_options["output"] is not None or plant.nq > 3:  # operational-space fl-task
        outputs = {"position": 3, "orientation": 3, "pose": 6}[
            str(task_options["output"] or "position")
        ]
    controller = make_controller(
        args.controller,
        estimate,
        gains_from_arguments(args, outputs if get_law(args.controller).task_space else plant.nq),
        compiled=args.compiled,
        frame=args.frame,
        network=args.network,
        dt=args.dt,
        sampling=args.sampling or "zoh",
        **task_options,  # type: ignore[arg-type]
    )
    q0 = None if args.q0 is None else _joint_vector("q0", args.q0, plant.nq, 0.0)
    if q0 is None and not controller.joint_space:
        raise InvalidArgument(f"--controller {args.controller} needs --q0, the initial joints")
    initial_output = None if q0 is None else controller.output(q0)
    events: list[Event] = []
    if args.mass_change is not None:
        time = 0.0 if args.mass_change_time is None else args.mass_change_time
        events.append(MassChange(time, args.mass_change))
    if args.payload is not None:
        frame = args.payload_frame or plant.frame_names()[-1]
        time = 0.0 if args.payload_time is None else args.payload_time
        events.append(PlantChange(time, plant.with_payload(args.payload, frame)))
    reference = _trajectory(args, controller.output_dimension, initial_output)
    common = {
        "q0": q0,
        "events": events,
        "velocity_noise": 0.0 if args.velocity_noise is None else args.velocity_noise,
        "seed": args.seed,
        "torque_limit": None
        if args.torque_limit is None
        else per_output("torque-limit", args.torque_limit, plant.nq),
    }
    if args.engine == "compiled":
        from ..sim.compiled_loop import simulate_compiled

        results = simulate_compiled(
            plant,
            controller,
            reference,
            args.duration,
            dt=args.dt,
            substeps=substeps,
            **common,
        )
    else:
        if args.plant == "pinocchio":
            engine: Robot | Plant = PinocchioPlant(
                plant, dt=args.dt, substeps=substeps, integrator=args.integrator
            )
        else:
            engine = make_plant(args.plant, plant, dt=args.dt, substeps=substeps)
        results = simulate(
            engine, controller, reference, args.duration, evaluation=args.evaluation, **common
        )
    print(format_metrics(results))
    warning = envelope_warning(results)
    if warning:
        print(f"fbl-pin: warning: {warning}", file=sys.stderr)
    if args.out is not None:
        from ..plotting import plot_results  # Matplotlib only when plots are written

        results.save(args.out)
        plot_results(results, path=args.out / "plots.png")
        print(
            f"wrote {args.out / 'metrics.json'}, {args.out / 'results.npz'}, "
            f"{args.out / 'plots.png'}"
        )
    return 0


def envelope_warning(results: Results) -> str | None:
    """The warning of a run whose network left its training envelope, or ``None``.

    Reads ``out_of_envelope_fraction`` (in [0, 1]) from :attr:`Results.info`, which the
    neural controllers' run reports fill in.
    """
    fraction = results.info.get("out_of_envelope_fraction")
    if isinstance(fraction, bool) or not isinstance(fraction, int | float) or not fraction > 0:
        return None
    return (
        f"the network's inputs left its training envelope in {100 * fraction:.1f} % of the "
        "samples; its torques there are extrapolations: retrain it on data that cover "
        "this run (fbl-pin train)"
    )


def format_metrics(results: Results) -> str:
    """A plain-text table of the tracking metrics of a run, one row per output."""
    metrics = results.metrics
    info = results.info
    names = info.get("output_names") or []
    if len(names) != len(metrics.max_abs_error):
        names = [f"y{i + 1}" for i in range(len(metrics.max_abs_error))]
    width = max(len("output"), *map(len, names)) + 2
    header = (
        f"{info.get('controller')} on {info.get('robot')} ({info.get('plant')} plant): "
        f"dt = {info.get('dt')} s, "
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
