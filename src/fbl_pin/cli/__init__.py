"""The ``fbl-pin`` command line: one module per sub-command, each with ``add_command``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..exceptions import FblError
from . import (
    animate,
    build_kernel,
    codegen,
    compare,
    reproduce,
    robots,
    robustness,
    simulate,
    sweep,
    train,
)
from .arguments import join_negative_values, value_options

#: The sub-commands, in the order ``fbl-pin --help`` lists them.
COMMANDS = (
    simulate,
    train,
    animate,
    codegen,
    reproduce,
    robustness,
    compare,
    sweep,
    build_kernel,
    robots,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fbl-pin`` with all its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="fbl-pin",
        description="Trajectory-tracking control of URDF manipulators: computed torque, "
        "feedback linearization and their neural twins.",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_command(commands)
    return parser


def _sub_commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The parsers of the sub-commands of ``parser``, by name."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def prepare_argv(parser: argparse.ArgumentParser, argv: Sequence[str]) -> list[str]:
    """``argv`` with every negative value attached to its option (``--goal=-0.5,1.5``).

    argparse reads ``--goal -0.5,1.5`` as ``--goal`` without its value followed by an
    unknown option ``-0.5,1.5``; the joined form is what the user meant. Options are
    looked up in the sub-command the arguments name.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of :func:`build_parser`.
    argv : sequence of str
        The command-line arguments, without the program name.

    Returns
    -------
    list of str
        The arguments to parse.
    """
    arguments = list(argv)
    commands = _sub_commands(parser)
    for index, token in enumerate(arguments):
        if token in commands:
            options = value_options(commands[token])
            return arguments[: index + 1] + join_negative_values(arguments[index + 1 :], options)
        if not token.startswith("-"):
            break
    return arguments


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fbl-pin`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(prepare_argv(parser, sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args))
    except FblError as error:
        print(f"fbl-pin: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # the operating system's own words: what, which file, why
        print(f"fbl-pin: error: {error}", file=sys.stderr)
        return 2


__all__ = ["build_parser", "main", "prepare_argv"]
