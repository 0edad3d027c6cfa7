"""Command-line arguments shared by the ``fbl-pin`` sub-commands.

Options whose default is ``None`` here are the ones whose presence matters: an option the
run would not use (``--damping`` beside explicit gains, ``--seed`` without noise, ...) is
refused with a message naming it and the option that makes it useless
(:func:`refuse_together`), so the documented default is applied by the command, not by
argparse.
"""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

from ..exceptions import InvalidArgument
from ..gains import DEFAULT_DAMPING, DEFAULT_NATURAL_FREQUENCY, Gains
from ..sim.plants import PLANTS

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:inf|infinity|nan)"
#: A value that starts with '-' and is a number or a comma-separated list of numbers:
#: ``-1``, ``-1e-3``, ``-0.5,1.5``. argparse reads most of these as an option.
NEGATIVE_VALUE = re.compile(r"^-(?:\d|\.\d|inf|nan)[^=]*$", re.IGNORECASE)
_NUMBER_LIST = re.compile(rf"^\s*(?:{_NUMBER})\s*(?:,\s*(?:{_NUMBER})?\s*)*$", re.IGNORECASE)


def floats(text: str) -> list[float]:
    """Parse ``"1,2.5,3"`` into ``[1.0, 2.5, 3.0]`` (an argparse ``type``)."""
    try:
        return [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


def integer(text: str) -> int:
    """Parse a whole number, also written as ``1e4`` or ``10_000`` (an argparse ``type``).

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a whole number.
    """
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value != int(value):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


def is_negative_value(token: str) -> bool:
    """Whether ``token`` is a negative number or a number list such as ``-0.5,1.5``.

    argparse takes such a token after an option for another option ("expected one
    argument"); :func:`join_negative_values` attaches it to its option instead.
    """
    return bool(NEGATIVE_VALUE.match(token)) and bool(_NUMBER_LIST.match(token))


def value_options(parser: argparse.ArgumentParser) -> set[str]:
    """The long options of ``parser`` that take exactly one value (``--goal``, ...)."""
    return {
        option
        for action in parser._actions
        if action.option_strings and action.nargs is None
        for option in action.option_strings
        if option.startswith("--")
    }


def join_negative_values(argv: Sequence[str], options: Iterable[str]) -> list[str]:
    """``argv`` with ``--option -0.5,1.5`` rewritten as ``--option=-0.5,1.5``.

    Parameters
    ----------
    argv : sequence of str
        The arguments of one sub-command.
    options : iterable of str
        The long options that take one value; an unambiguous prefix of one (argparse's
        abbreviations) is recognised too.

    Returns
    -------
    list of str
        The arguments, unchanged after a ``--``.
    """
    names = sorted(set(options))
    joined: list[str] = []
    index = 0
    while index < len(argv):
        token = argv[index]
        if token == "--":
            joined.extend(argv[index:])
            break
        if (
            token.startswith("--")
            and "=" not in token
            and index + 1 < len(argv)
            and is_negative_value(argv[index + 1])
            and (token in names or len([name for name in names if name.startswith(token)]) == 1)
        ):
            joined.append(f"{token}={argv[index + 1]}")
            index += 2
            continue
        joined.append(token)
        index += 1
    return joined


def refuse_together(first: str, second: str, reason: str) -> None:
    """Raise the error of two options that cannot be given together.

    Raises
    ------
    InvalidArgument
        Always: ``"{first} cannot be combined with {second}: {reason}"``.
    """
    raise InvalidArgument(f"{first} cannot be combined with {second}: {reason}")


def refuse_without(option: str, needed: str, reason: str) -> None:
    """Raise the error of an option given without the one it belongs to.

    Raises
    ------
    InvalidArgument
        Always: ``"{option} needs {needed}: {reason}"``.
    """
    raise InvalidArgument(f"{option} needs {needed}: {reason}")


def given(args: argparse.Namespace, *names: str) -> list[str]:
    """The options among ``names`` (attribute names) that were given, as ``--option``."""
    return ["--" + name.replace("_", "-") for name in names if getattr(args, name) is not None]


def add_gain_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--natural-frequency``, ``--damping``, ``--kp`` and ``--kv``."""
    parser.add_argument(
        "--natural-frequency",
        type=float,
        default=None,
        help=f"outer-loop natural frequency [rad/s] (default {DEFAULT_NATURAL_FREQUENCY:g})",
    )
    parser.add_argument(
        "--damping",
        type=float,
        default=None,
        help=f"outer-loop damping ratio (default {DEFAULT_DAMPING:g})",
    )
    parser.add_argument(
        "--kp", type=floats, default=None, help="explicit K_p [1/s^2] (instead of the above)"
    )
    parser.add_argument(
        "--kv", type=floats, default=None, help="explicit K_v [1/s] (instead of the above)"
    )


def add_plant_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--plant``: the engine that simulates the true arm (one of :data:`PLANTS`)."""
    parser.add_argument(
        "--plant",
        default="pinocchio",
        choices=list(PLANTS),
        help="engine of the simulated arm: pinocchio (default) or mujoco (an independent "
        "engine compiled from the same URDF)",
    )


def check_gain_arguments(args: argparse.Namespace) -> None:
    """Refuse, before any work, gains given both ways (:func:`add_gain_arguments`).

    Raises
    ------
    InvalidArgument
        If ``--natural-frequency`` or ``--damping`` comes with ``--kp`` or ``--kv``.
    """
    explicit = given(args, "kp", "kv")
    shaped = given(args, "natural_frequency", "damping")
    if explicit and shaped:
        refuse_together(
            "/".join(shaped),
            "/".join(explicit),
            "explicit gains replace the ones of the natural frequency and damping; give "
            "one or the other",
        )


def gains_from_arguments(args: argparse.Namespace, dimension: int) -> Gains:
    """The gains the arguments of :func:`add_gain_arguments` ask for.

    Raises
    ------
    InvalidArgument
        If only one of ``--kp`` and ``--kv`` is given, they come with
        ``--natural-frequency`` or ``--damping``, or a list has the wrong length.
    """
    check_gain_arguments(args)
    if args.kp is None and args.kv is None:
        return Gains.from_natural_frequency(
            dimension,
            DEFAULT_NATURAL_FREQUENCY if args.natural_frequency is None else args.natural_frequency,
            DEFAULT_DAMPING if args.damping is None else args.damping,
        )
    if args.kp is None or args.kv is None:
        raise InvalidArgument("give both --kp and --kv, or neither")
    return Gains.from_values(
        dimension, per_output("kp", args.kp, dimension), per_output("kv", args.kv, dimension)
    )


def per_output(name: str, values: list[float], size: int) -> list[float]:
    """``values`` with one entry broadcast to ``size`` entries.

    Raises
    ------
    InvalidArgument
        If there are neither 1 nor ``size`` values.
    """
    if len(values) == 1:
        return values * size
    if len(values) != size:
        raise InvalidArgument(f"--{name} needs 1 or {size} values; got {len(values)}")
    return values


def _check_creatable(option: str, path: Path) -> None:
    """Refuse a ``path`` that cannot be created or written.

    Its nearest existing ancestor (``path`` itself if it exists) must be a writable folder.
    """
    base = path
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise InvalidArgument(f"{option} {path}: cannot create it, {base} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InvalidArgument(f"{option} {path}: cannot write in {base} (no permission)")


def check_output_folder(option: str, path: Path, files: Sequence[str] = ()) -> Path:
    """Refuse, before any work, an output folder the command could not write.

    Parameters
    ----------
    option : str
        The option that names the folder (``"--out"``), for the message.
    path : pathlib.Path
        The folder; created (with its parents) when the command writes it.
    files : sequence of str
        The files the command writes in it.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InvalidArgument
        If ``path`` is an existing file, one of ``files`` is an existing folder, or the
        folder cannot be created or written.
    """
    what = f" ({', '.join(files)})" if files else ""
    if path.exists() and not path.is_dir():
        raise InvalidArgument(
            f"{option} {path} is an existing file; the command writes a folder{what} "
            "there: give the path of a folder"
        )
    for name in files:
        if (path / name).is_dir():
            raise InvalidArgument(
                f"{option} {path}: {path / name} is a folder; the command writes a file there"
            )
    _check_creatable(option, path)
    return path


def check_output_file(option: str, path: Path, example: str = "network.npz") -> Path:
    """Refuse, before any work, an output file the command could not write.

    Parameters
    ----------
    option : str
        The option that names the file (``"--out"``), for the message.
    path : pathlib.Path
        The file; an existing file is replaced, missing parent folders are created.
    example : str
        A file name suggested when ``path`` is a folder.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InvalidArgument
        If ``path`` is an existing folder, or its folder cannot be created or written.
    """
    if path.is_dir():
        raise InvalidArgument(
            f"{option} {path} is a folder; the command writes a file: give a file path "
            f"such as {path / example}"
        )
    _check_creatable(option, path.parent)
    return path


def add_task_space_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--output``, ``--posture`` and ``--dls-damping`` of the task-space law (fl-task)."""
    parser.add_argument(
        "--output",
        default=None,
        choices=["position", "orientation", "pose"],
        help="fl-task's output: the frame's position [m], orientation (rotation vector "
        "log3(R) [rad], world frame) or pose (both, 6). Default: position (on arms of at "
        "most 3 joints, the first nq of its x, z, y components)",
    )
    parser.add_argument(
        "--posture",
        type=floats,
        default=None,
        help="fl-task's null-space posture, one value per joint [rad or m] (default: none, "
        "the null space is only damped)",
    )
    parser.add_argument(
        "--dls-damping",
        type=float,
        default=None,
        help="fl-task: damped least squares with this λ² (units of J M⁻¹ Jᵀ) instead of "
        "the exact inverse and its singularity check (default: exact)",
    )


def task_space_arguments(args: argparse.Namespace, task_space: bool) -> dict[str, object]:
    """The keyword arguments of :func:`fbl_pin.make_controller` from those options.

    Raises
    ------
    InvalidArgument
        If one of them is given to a joint-space controller.
    """
    options = {"output": args.output, "posture": args.posture, "dls_damping": args.dls_damping}
    for option in given(args, *options):
        if not task_space:
            refuse_together(
                option,
                f"--controller {args.controller}",
                f"{args.controller} controls the joints; {option} applies to fl-task",
            )
    return options
