"""The ``fbl-pin`` command line: one module per sub-command, each with ``add_command``.

Only the module of the sub-command being run is imported (``fbl-pin simulate`` does not
load the sweep's Dask or the viewer's meshcat); ``fbl-pin --help`` and a mistyped command
import them all, to list them. Importing this package itself loads neither NumPy nor any
sub-command.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
from collections.abc import Iterable, Sequence
from types import ModuleType

#: The sub-commands, in the order ``fbl-pin --help`` lists them: the name typed on the
#: command line -> the module of this package that implements it (``add_command``, which
#: sets ``run``). A new sub-command is one module and one entry here.
COMMANDS: dict[str, str] = {
    "simulate": "simulate",
    "train": "train",
    "animate": "animate",
    "codegen": "codegen",
    "reproduce": "reproduce",
    "robustness": "robustness",
    "compare": "compare",
    "sweep": "sweep",
    "build-kernel": "build_kernel",
    "robots": "robots",
}


def command_module(name: str) -> ModuleType:
    """The module of the sub-command ``name`` (one of :data:`COMMANDS`), imported now."""
    return importlib.import_module(f".{COMMANDS[name]}", __name__)


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``fbl-pin`` with its sub-commands.

    Parameters
    ----------
    commands : iterable of str, optional
        Names of the sub-commands to add (their modules are imported); all of
        :data:`COMMANDS` by default.
    """
    parser = argparse.ArgumentParser(
        prog="fbl-pin",
        description="Trajectory-tracking control of URDF manipulators: computed torque, "
        "feedback linearization and their neural twins.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    wanted = set(COMMANDS if commands is None else commands)
    for name in COMMANDS:
        if name in wanted:
            command_module(name).add_command(subparsers)
    return parser


def _requested_command(argv: Sequence[str]) -> str | None:
    """The sub-command ``argv`` names, if its first word is one; None otherwise (``--help``)."""
    return argv[0] if argv and argv[0] in COMMANDS else None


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
    from .arguments import join_negative_values, value_options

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
    """Entry point of the ``fbl-pin`` console script; returns the exit status.

    Run as the program (``argv`` None: the console script, ``python -m fbl_pin.cli``), the
    cyclic garbage collector is paused while the sub-command's modules (NumPy, Pinocchio,
    CasADi) are imported, and what exists is frozen (:func:`gc.freeze`) before the command
    runs and again when it returns: those objects live until the process ends anyway, and
    neither the collections during the imports nor the one at exit walk them again (some
    25 ms of a 0.3 s ``fbl-pin simulate``). Objects are still freed by reference counting
    and the command runs with the collector on. Called with ``argv`` (tests, scripts),
    nothing about the collector is changed.
    """
    as_program = argv is None
    if as_program:
        gc.disable()
    try:
        from ..exceptions import FblError

        arguments = list(sys.argv[1:] if argv is None else argv)
        requested = _requested_command(arguments)
        parser = build_parser(None if requested is None else [requested])
        args = parser.parse_args(prepare_argv(parser, arguments))
    finally:
        if as_program:
            gc.freeze()
            gc.enable()
    try:
        return int(args.run(args))
    except FblError as error:
        print(f"fbl-pin: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # the operating system's own words: what, which file, why
        print(f"fbl-pin: error: {error}", file=sys.stderr)
        return 2
    finally:
        if as_program:
            gc.freeze()


__all__ = ["COMMANDS", "build_parser", "command_module", "main", "prepare_argv"]
