"""``fbl-pin robots``: the built-in and example-robot-data arms, and which fbl_pin supports."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from ..catalogue import BUILTIN, EXAMPLE_ROBOT_DATA, RobotEntry, robot_catalogue


def add_command(commands: argparse._SubParsersAction) -> None:
    """Add ``robots`` to the sub-commands of ``fbl-pin``."""
    parser = commands.add_parser(
        "robots",
        help="list the built-in and example-robot-data robots and whether each is supported",
        description="List every robot fbl_pin can name: its number of joint angles nq (as "
        "Robot.nq) and the size of Pinocchio's configuration vector (a continuous joint is "
        "one angle and two configuration entries, cos and sin), its joint types, and whether "
        "fbl-pin loads "
        "it, or why not (a floating base, a bad inertia, too many joints). Built from the "
        "URDFs without their meshes, with the checks of loading.",
    )
    parser.add_argument(
        "--origin",
        choices=(BUILTIN, EXAMPLE_ROBOT_DATA),
        default=None,
        help="only the robots of this origin (default: both)",
    )
    parser.add_argument("--supported", action="store_true", help="only the robots fbl-pin supports")
    parser.add_argument(
        "--json", action="store_true", help="one JSON object per robot instead of a table"
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Body of ``fbl-pin robots``; prints the catalogue and returns 0."""
    entries = robot_catalogue(args.origin)
    if args.supported:
        entries = [entry for entry in entries if entry.supported]
    if args.json:
        for entry in entries:
            print(json.dumps({**asdict(entry), "joint_types": dict(entry.joint_types)}))
        return 0
    print(format_table(entries))
    return 0


def format_table(entries: list[RobotEntry]) -> str:
    """The catalogue as a text table, one robot per line, reasons after the columns."""
    header = ("robot", "origin", "nq", "pinocchio_nq", "joints", "supported", "notes")
    rows = [
        (
            entry.name,
            entry.origin,
            str(entry.nq),
            str(entry.configuration_size),
            entry.joint_summary,
            "yes" if entry.supported else "no",
            entry.reason,
        )
        for entry in entries
    ]
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(len(header) - 1)]

    def line(row: tuple[str, ...]) -> str:
        cells = [cell.ljust(width) for cell, width in zip(row, widths, strict=False)]
        return "  ".join([*cells, row[-1]]).rstrip()

    supported = sum(entry.supported for entry in entries)
    footer = f"{supported} of {len(entries)} robots supported"
    return "\n".join([line(header), *(line(row) for row in rows), footer])
