"""The ``fbl-pin codegen`` sub-command: write a law's C99 source, header and example."""

from __future__ import annotations

import argparse
import shutil
from dataclasses import replace
from pathlib import Path

from ..codegen import CONFIGURATIONS, LAWS, STRICT_FLAGS, compile_c, generate_law, write_example
from ..codegen.embedded import TARGETS, resource_report, with_report
from ..codegen.laws import EXAMPLE_SOURCE
from ..controllers.mid_sample import SAMPLINGS
from ..exceptions import InvalidArgument
from ..robot import load_robot
from ..toolchain.identifiers import check_c_identifier
from .arguments import add_gain_arguments, floats, gains_from_arguments


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``codegen`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "codegen",
        help="write a control law as self-contained C99 (source, header, example)",
        description="Generate C99 code for a control law of a robot: <name>.c and <name>.h "
        "(no allocation, libm only, named ports), and with --example a fixed-rate "
        "example_main.c that calls it on recorded states.",
    )
    parser.add_argument(
        "--robot", default="two_link", help="built-in name, URDF path or example-robot-data name"
    )
    parser.add_argument(
        "--law",
        default="ctc",
        choices=list(LAWS),
        help="; ".join(f"{name}: {text}" for name, text in LAWS.items()),
    )
    parser.add_argument(
        "--frame", default=None, help="frame controlled by fl-task (default: the last frame)"
    )
    parser.add_argument(
        "--network", type=Path, default=None, help="trained network of nctc/nfl (fbl-pin train)"
    )
    parser.add_argument("--out", type=Path, default=Path("."), help="output folder")
    parser.add_argument(
        "--name", default=None, help="C identifier of the law (default: <robot>_<law>)"
    )
    parser.add_argument(
        "--bake-gains",
        action="store_true",
        help="fold the gains into the code (drops the kp, kv ports)",
    )
    parser.add_argument(
        "--bake-params",
        action="store_true",
        help="fold the model's inertial parameters into the code (drops params)",
    )
    parser.add_argument(
        "--lie-form",
        action="store_true",
        help="fl/fl-thesis: keep the Lie-derivative expression (slower) instead "
        "of the closed form RNEA(q, v, w)",
    )
    parser.add_argument(
        "--decoupling",
        action="store_true",
        help="also output the decoupling matrix (fl-task, or with --lie-form)",
    )
    parser.add_argument(
        "--precision",
        default="double",
        choices=["double", "single"],
        help="C type of the law's numbers: double, or single (float, libm's f functions; "
        "for an FPU such as the Cortex-M4F's). Default: double",
    )
    parser.add_argument(
        "--configuration",
        default="angles",
        choices=list(CONFIGURATIONS),
        help="what the q port takes: angles (one per joint, nv entries; default) or "
        "pinocchio (Pinocchio's configuration, nq entries: cos, sin of each continuous "
        "joint); the header states the sizes",
    )
    parser.add_argument(
        "--sampling",
        default="zoh",
        choices=list(SAMPLINGS),
        help="zoh: the law at the sampling instant (default); mid-sample: the law at the "
        "state and reference predicted half a sample ahead, a stateful law for --dt",
    )
    parser.add_argument(
        "--dt",
        type=float,
        default=None,
        help="sample time [s] the law is generated for: required with --sampling "
        "mid-sample; for the laws that learn from their samples 1 ms by default",
    )
    add_gain_arguments(parser)
    parser.add_argument(
        "--masses",
        type=floats,
        default=None,
        help="body masses of the controller's model [kg] (default: the URDF's)",
    )
    parser.add_argument(
        "--example", action="store_true", help="also write example_main.c and law_config.h"
    )
    parser.add_argument(
        "--report",
        action="store_true",
        help="compile the law for every target whose compiler is installed (host, "
        "aarch64-linux-gnu-gcc, arm-none-eabi-gcc for a Cortex-M4F) and print its .text, "
        ".data, .bss, worst-case stack, work arrays and flops; also written in the header",
    )
    parser.add_argument(
        "--build",
        action="store_true",
        help="compile the C with the system compiler and -std=c99 -Wall "
        "-Wextra -Werror -pedantic (and the example, with --example)",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``fbl-pin codegen`` with parsed arguments; prints the files written.

    Nothing is written unless every argument is valid: ``--name`` must be a C identifier
    that is not reserved (C keywords, standard-library and CasADi names), and
    ``--network`` is refused for a law that uses none (the law registry's check).

    Raises
    ------
    FblError
        Invalid arguments (InvalidArgument), unknown robot (RobotNotFound), failed
        compile with ``--build`` (CompilationError).
    """
    if args.name is not None:  # before loading anything, and named as the user typed it
        check_c_identifier(args.name, "--name")
    if args.sampling == "mid-sample" and args.dt is None:
        raise InvalidArgument(
            "--sampling mid-sample generates a law for one sample time: give --dt SECONDS "
            "(the period of the loop that will call it)"
        )
    dt = 1e-3 if args.dt is None else args.dt  # [s]
    robot = load_robot(args.robot)
    if args.masses is not None:
        robot = robot.with_masses(args.masses)
    generated = generate_law(
        robot,
        args.law,
        gains_from_arguments(args, robot.nq),
        bake_gains=args.bake_gains,
        bake_params=args.bake_params,
        frame=args.frame,
        decoupling=args.decoupling,
        lie_form=args.lie_form,
        name=args.name,
        network=args.network,
        precision=args.precision,
        configuration=args.configuration,
        sampling=args.sampling,
        dt=dt,
    )
    if args.report:
        reports = []
        for target in TARGETS.values():
            if shutil.which(target.compiler) is None:
                print(
                    f"report: {target.name} skipped ({target.compiler} not found; "
                    f"apt-get install {target.package})"
                )
                continue
            reports.append(resource_report(generated, target.name))
        for report in reports:
            print(f"report: {report.line()}")
        generated = replace(generated, code=with_report(generated.code, reports))
    source, header = generated.code.write(args.out)
    written = [source, header]
    if args.example:
        example = write_example(generated, args.out)
        written += [example, example.with_name("law_config.h")]
    print(
        f"{generated.name}: {LAWS[generated.law]}; "
        f"{generated.function.n_instructions()} instructions; {args.precision} precision"
    )
    for path in written:
        print(f"wrote {path}")
    if args.build:
        compile_c([source], source.with_suffix(".o"), shared=False, flags=("-O2", "-c"))
        print(f"compiled {source.name} with {' '.join(STRICT_FLAGS)}")
        if args.example:
            executable = args.out / "example"
            compile_c([args.out / EXAMPLE_SOURCE, source], executable, shared=False, flags=("-O2",))
            print(
                f"built {executable}: run `{executable} states.txt` (q v y_d dy_d ddy_d per line)"
            )
    return 0
