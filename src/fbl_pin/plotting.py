"""Figures of simulated runs, in the thesis's figure types (position, error, velocity, torque).

Figures are made with matplotlib's object API (no global pyplot state), so they work
headless and in notebooks alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .exceptions import InvalidArgument
from .results import Results

Quantity = Literal["position", "error", "velocity", "torque"]
_LABELS = {
    "position": "position",
    "error": "tracking error e = y_d − y",
    "velocity": "velocity",
    "torque": "torque",
}
_UNITS = {  # (joint space, task space)
    "position": ("[rad]", "[m]"),
    "error": ("[rad]", "[m]"),
    "velocity": ("[rad/s]", "[m/s]"),
    "torque": ("[N m]", "[N m]"),
}


def plot_results(
    results: Results,
    quantities: Sequence[Quantity] = ("position", "error", "velocity", "torque"),
    path: str | Path | None = None,
) -> Figure:
    """One column per output component, one row per quantity.

    Parameters
    ----------
    results : Results
        The run to show.
    quantities : sequence of {"position", "error", "velocity", "torque"}
        Rows of the figure. ``position`` and ``velocity`` show the output against its
        reference (for joint-space laws: q against q_d [rad], q̇ against q̇_d [rad/s]).
    path : str or Path, optional
        Save the figure there (PNG, PDF, SVG by extension).
    """
    return plot_comparison([results], quantities, path=path)


def plot_comparison(
    runs: Sequence[Results],
    quantities: Sequence[Quantity] = ("error",),
    labels: Sequence[str] | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Overlay several runs of the same robot (e.g. CTC against NCTC, thesis Fig. 5.1).

    Parameters
    ----------
    runs : sequence of Results
        Runs with the same output dimension.
    quantities : sequence of str
        Rows; see :func:`plot_results`.
    labels : sequence of str, optional
        Legend entry per run; the controller names by default.
    path : str or Path, optional
        Save the figure there.
    title : str, optional
        Figure title.
    """
    if not runs:
        raise InvalidArgument("runs must hold at least one Results")
    unknown = [name for name in quantities if name not in _LABELS]
    if unknown or not quantities:
        raise InvalidArgument(f"quantities must be among {sorted(_LABELS)}; got {list(quantities)}")
    labels = [str(run.info.get("controller", "run")) for run in runs] if labels is None else labels
    if len(labels) != len(runs):
        raise InvalidArgument(f"labels has {len(labels)} entries for {len(runs)} runs")
    columns = runs[0].y.shape[1]
    figure = Figure(figsize=(4.2 * columns, 2.6 * len(quantities)), layout="constrained")
    axes = figure.subplots(len(quantities), columns, squeeze=False, sharex=True)
    names = runs[0].info.get("output_names") or [f"y{i + 1}" for i in range(columns)]
    for row, quantity in enumerate(quantities):
        for column in range(columns):
            axis = axes[row][column]
            for run, label in zip(runs, labels, strict=True):
                _draw(axis, run, quantity, column, label, reference=run is runs[0])
            axis.grid(True, alpha=0.3)
            unit = _UNITS[quantity][0 if runs[0].info.get("joint_space", True) else 1]
            axis.set_ylabel(f"{_LABELS[quantity]} {unit}")
            if row == 0:
                axis.set_title(str(names[column]))
            if row == len(quantities) - 1:
                axis.set_xlabel("time [s]")
    axes[0][0].legend(loc="best", fontsize="small")
    if title:
        figure.suptitle(title)
    if path is not None:
        figure.savefig(path, dpi=120)
    return figure


def _draw(
    axis: Axes, run: Results, quantity: str, column: int, label: str, reference: bool
) -> None:
    time = run.time
    if quantity == "position":
        axis.plot(time, run.y[:, column], label=label)
        if reference:
            axis.plot(time, run.y_desired[:, column], "k--", lw=1, label="desired")
    elif quantity == "velocity":
        velocity = run.v if run.info.get("joint_space", True) else None
        if velocity is not None:
            axis.plot(time, velocity[:, column], label=label)
        if reference:
            axis.plot(time, run.dy_desired[:, column], "k--", lw=1, label="desired")
    elif quantity == "error":
        axis.plot(time, run.error[:, column], label=label)
    else:
        if column < run.tau.shape[1]:
            axis.plot(time, run.tau[:, column], label=label)
