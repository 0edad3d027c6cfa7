"""The ``fbl-pin`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .controllers import CONTROLLERS, make_controller
from .events import Event, MassChange, PlantChange
from .exceptions import FblError, InvalidArgument
from .gains import DEFAULT_DAMPING, DEFAULT_NATURAL_FREQUENCY, Gains
from .results import Results
from .robot import load_robot
from .simulate import simulate
from .trajectory import Cubic, Quintic, Sinusoid, Trajectory


def _floats(text: str) -> list[float]:
    try:
        return [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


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
    parser.add_argument("--controller", default="ctc", help=f"one of {sorted(CONTROLLERS)}")
    parser.add_argument("--trajectory", default="quintic", choices=["quintic", "cubic", "sinusoid"])
    parser.add_argument(
        "--start",
        type=_floats,
        default=None,
        help="start position per joint [rad] (default: zeros)",
    )
    parser.add_argument(
        "--goal",
        type=_floats,
        default=[1.0],
        help="goal per joint [rad], one value for all (default: 1)",
    )
    parser.add_argument("--amplitude", type=_floats, default=[0.5], help="sinusoid amplitude [rad]")
    parser.add_argument("--frequency", type=_floats, default=[0.5], help="sinusoid frequency [Hz]")
    parser.add_argument("--duration", type=float, default=2.0, help="move and run time [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="sample time [s] (default 1 ms)")
    parser.add_argument("--evaluation", default="sampled", choices=["sampled", "continuous"])
    parser.add_argument("--integrator", default="rk4", choices=["rk4", "rk45"])
    parser.add_argument("--substeps", type=int, default=1, help="RK4 steps per sample")
    parser.add_argument(
        "--natural-frequency",
        type=float,
        default=DEFAULT_NATURAL_FREQUENCY,
        help="outer-loop natural frequency [rad/s] (default 10)",
    )
    parser.add_argument(
        "--damping",
        type=float,
        default=DEFAULT_DAMPING,
        help="outer-loop damping ratio (default 1)",
    )
    parser.add_argument("--kp", type=_floats, default=None, help="explicit K_p [1/s^2]")
    parser.add_argument("--kv", type=_floats, default=None, help="explicit K_v [1/s]")
    parser.add_argument(
        "--estimate-masses",
        type=_floats,
        default=None,
        help="body masses of the controller's model [kg] (default: the plant's)",
    )
    parser.add_argument(
        "--mass-change",
        type=_floats,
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
    parser.add_argument("--torque-limit", type=_floats, default=None, help="torque limit [N m]")
    parser.add_argument(
        "--out", type=Path, default=None, help="folder for metrics.json, results.npz and plots.png"
    )
    parser.set_defaults(run=_run_simulate)


def _joint_vector(name: str, values: list[float] | None, nq: int, default: float) -> np.ndarray:
    if values is None:
        return np.full(nq, default)
    if len(values) == 1:
        return np.full(nq, values[0])
    if len(values) != nq:
        raise InvalidArgument(f"--{name} needs 1 or {nq} values; got {len(values)}")
    return np.array(values)


def _trajectory(args: argparse.Namespace, nq: int) -> Trajectory:
    start = _joint_vector("start", args.start, nq, 0.0)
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


def _gains(args: argparse.Namespace, nq: int) -> Gains:
    if args.kp is not None or args.kv is not None:
        if args.kp is None or args.kv is None:
            raise InvalidArgument("give both --kp and --kv, or neither")
        return Gains.from_values(
            nq, _joint_vector("kp", args.kp, nq, 0), _joint_vector("kv", args.kv, nq, 0)
        )
    return Gains.from_natural_frequency(nq, args.natural_frequency, args.damping)


def _run_simulate(args: argparse.Namespace) -> int:
    plant = load_robot(args.robot)
    estimate = plant if args.estimate_masses is None else plant.with_masses(args.estimate_masses)
    controller = make_controller(args.controller, estimate, _gains(args, plant.nq))
    events: list[Event] = []
    if args.mass_change is not None:
        events.append(MassChange(args.mass_change_time, args.mass_change))
    if args.payload is not None:
        frame = args.payload_frame or plant.frame_names()[-1]
        events.append(PlantChange(args.payload_time, plant.with_payload(args.payload, frame)))
    results = simulate(
        plant,
        controller,
        _trajectory(args, plant.nq),
        args.duration,
        dt=args.dt,
        evaluation=args.evaluation,
        integrator=args.integrator,
        substeps=args.substeps,
        events=events,
        velocity_noise=args.velocity_noise,
        seed=args.seed,
        torque_limit=args.torque_limit,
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
    names = info.get("joint_names") or []
    if len(names) != len(metrics.max_abs_error):
        names = [f"y{i + 1}" for i in range(len(metrics.max_abs_error))]
    header = (
        f"{info.get('controller')} on {info.get('robot')}: dt = {info.get('dt')} s, "
        f"{info.get('duration')} s, {info.get('evaluation')}\n"
        f"{'output':<16}{'max |e|':>12}{'at t [s]':>10}{'RMS e':>12}{'final e':>12}"
    )
    rows = [
        f"{name:<16}{peak:>12.3e}{when:>10.3f}{rms:>12.3e}{final:>12.3e}"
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fbl-pin`` with all its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="fbl-pin",
        description="Trajectory-tracking control of URDF manipulators: computed torque, "
        "feedback linearization and their neural twins.",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    _add_simulate(commands)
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
