"""The summary of a sweep of runs: the ranking table and the heatmaps, from its Parquet data.

:class:`Robustness` holds, per controller, the max error of each joint in each run, and
the worst joint's error over a (δ1, δ2) grid of mass errors; it ranks the controllers and
draws the heatmaps. :func:`sweep_summary` reads it from one dataset, and
:func:`robustness_summary` from the two datasets of the robustness study (random runs for
the ranking, a mass grid for the heatmaps).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .._files import atomic_write, finite_or_none, json_text, output_folder
from ..exceptions import InvalidArgument
from .parquet_store import read_manifest, read_sweep


@dataclass
class Robustness:
    """Results of :func:`mass_error_sweep`.

    Attributes
    ----------
    mass_errors : numpy.ndarray, shape (runs, n)
        Relative mass error δ of each link in each random run (plant = nominal · (1 + δ)).
    max_errors : dict of str to numpy.ndarray, shape (runs, n)
        max_t |e| of each joint in each run [rad]; ``inf`` where the run diverged.
    grid : numpy.ndarray, shape (g,)
        Mass errors of the first two links on the heatmap grid.
    heatmaps : dict of str to numpy.ndarray, shape (g, g)
        Worst joint's max |e| over the grid [rad]; rows: δ of link 1, columns: link 2.
    settings : dict
        Runs, δ_max, noise, seed, robot.
    """

    mass_errors: NDArray[np.float64]
    max_errors: dict[str, NDArray[np.float64]]
    grid: NDArray[np.float64]
    heatmaps: dict[str, NDArray[np.float64]]
    settings: dict[str, Any]

    def table(self) -> list[dict[str, Any]]:
        """One row per controller, best first (ranked by the 95th percentile)."""
        rows = []
        for name, errors in self.max_errors.items():
            worst = errors.max(axis=1)  # inf where the run diverged
            # "higher" picks an actual run: diverged runs make a statistic inf, never NaN.
            rows.append(
                {
                    "controller": name,
                    "median": float(np.percentile(worst, 50, method="higher")),
                    "p95": float(np.percentile(worst, 95, method="higher")),
                    "max": float(worst.max()),
                    "diverged": int(np.count_nonzero(~np.isfinite(worst))),
                }
            )
        rows.sort(key=lambda row: (row["p95"], row["max"]))
        for rank, row in enumerate(rows, start=1):
            row["rank"] = rank
        return rows

    def markdown(self) -> str:
        """The ranking table as GitHub markdown (worst joint's max error [rad])."""
        lines = [
            "| rank | controller | median [rad] | 95 % [rad] | max [rad] | diverged |",
            "|---:|---|---:|---:|---:|---:|",
        ]
        lines += [
            f"| {r['rank']} | {r['controller']} | {r['median']:.3g} | {r['p95']:.3g} | "
            f"{r['max']:.3g} | {r['diverged']} |"
            for r in self.table()
        ]
        return "\n".join(lines)

    def heatmap_figure(self) -> Figure:
        """One panel per controller: worst max |e| over the (δ1, δ2) grid, log colour."""
        names = list(self.heatmaps)
        figure = Figure(figsize=(3.4 * max(len(names), 1) + 1.0, 3.4), layout="constrained")
        if not names:  # a one-joint arm, or a sweep without grid
            figure.text(0.5, 0.5, "no (δ1, δ2) grid in this sweep", ha="center")
            return figure
        axes = figure.subplots(1, len(names), squeeze=False)[0]
        values = np.concatenate([m[np.isfinite(m)].ravel() for m in self.heatmaps.values()])
        if values.size == 0:  # every grid run diverged: all cells stay blank
            values = np.array([1e-7, 1.0])
        norm = LogNorm(vmin=max(float(values.min()), 1e-7), vmax=max(float(values.max()), 1e-6))
        extent = (100 * self.grid[0], 100 * self.grid[-1], 100 * self.grid[0], 100 * self.grid[-1])
        image = None
        for axis, name in zip(axes, names, strict=True):
            image = axis.imshow(
                self.heatmaps[name],
                origin="lower",
                extent=extent,
                norm=norm,
                cmap="viridis",
                aspect="equal",
            )
            axis.set_title(name)
            axis.set_xlabel("link 2 mass error [%]")
            axis.set_ylabel("link 1 mass error [%]")
        if image is not None:
            figure.colorbar(image, ax=list(axes), label="max |e|, worst joint [rad]")
        return figure

    def save(self, folder: str | Path) -> Path:
        """Write ``robustness.md``, ``robustness.json`` and ``robustness.png``.

        ``robustness.json`` holds ``{"settings": ..., "ranking": [...]}`` (the rows of
        :meth:`table`) and is standard JSON: a statistic that is infinite because runs
        diverged (``median``, ``p95`` or ``max`` of a controller with diverged runs) is
        written as ``null``, and the row's ``diverged`` count says how many runs diverged.
        ``robustness.md`` shows such a statistic as ``inf``. The text files are written
        atomically (a temporary file renamed into place).

        Parameters
        ----------
        folder : str or pathlib.Path
            Folder to write; created if missing.

        Returns
        -------
        pathlib.Path
            The folder.

        Raises
        ------
        InvalidArgument
            If a setting cannot be written as JSON (e.g. it is NaN or infinite).
        """
        folder = Path(folder)
        document = {"settings": self.settings, "ranking": finite_or_none(self.table())}
        text = json_text(document, indent=2) + "\n"
        output_folder(folder)
        markdown = self.markdown() + "\n"
        atomic_write(folder / "robustness.md", lambda f: f.write(markdown.encode()))
        atomic_write(folder / "robustness.json", lambda f: f.write(text.encode()))
        self.heatmap_figure().savefig(folder / "robustness.png", dpi=110)
        return folder


def sweep_summary(folder: str | Path, *, grid_points: int = 11) -> Robustness:
    """The ranking table and heatmaps of the sweep in ``folder``, from its Parquet data.

    The ranking is over every run of a controller (all robots, gains, payloads, noise);
    the heatmap of a controller is the largest ``worst`` error [rad] of its runs in each
    (δ1, δ2) cell: one cell per value of a mass grid (up to 25 values), else a
    ``grid_points`` × ``grid_points`` binning of the first two links' random mass errors
    (blank where no run fell).

    Raises
    ------
    InvalidArgument
        If ``folder`` holds no sweep of runs, or no rows.
    """
    if read_manifest(folder)["partition"] != "controller":
        raise InvalidArgument(
            f"{folder} holds a training sweep; its table (read_sweep) is the summary"
        )
    table = read_sweep(folder)
    names = sorted(set(table.column("controller").to_pylist()))
    links = [c for c in table.column_names if c.startswith("max_error_")]
    mass = [c for c in table.column_names if c.startswith("mass_error_")]
    max_errors: dict[str, NDArray[np.float64]] = {}
    heatmaps: dict[str, NDArray[np.float64]] = {}
    first = np.asarray(table.column("mass_error_1").to_numpy(zero_copy_only=False), float)
    have_two = "mass_error_2" in table.column_names and table.column("mass_error_2").null_count < (
        table.num_rows
    )
    edges: NDArray[np.float64] | None = None
    if have_two and grid_points > 0:
        second = table.column("mass_error_2").to_numpy(zero_copy_only=False).astype(float)
        both = np.concatenate([first, second])
        values = np.unique(both[np.isfinite(both)])
        if values.size <= 25:  # a mass grid: one cell per grid value
            grid = values
        else:  # random draws: grid_points bins between the extremes
            low, high = float(values[0]), float(values[-1])
            edges = np.linspace(low, high, grid_points + 1)
            grid = 0.5 * (edges[:-1] + edges[1:])
    else:
        grid = np.zeros(0)

    def cell(delta: NDArray[np.float64]) -> NDArray[np.intp]:
        if edges is None:
            return np.searchsorted(grid, delta)
        return np.clip(np.searchsorted(edges, delta, side="right") - 1, 0, grid.size - 1)

    for name in names:
        rows = table.filter(pc.equal(table.column("controller"), name))
        errors = np.column_stack(
            [rows.column(c).to_numpy(zero_copy_only=False).astype(float) for c in links]
        )
        errors = errors[:, ~np.all(np.isnan(errors), axis=0)]
        max_errors[name] = errors
        if grid.size:
            d1 = rows.column("mass_error_1").to_numpy(zero_copy_only=False).astype(float)
            d2 = rows.column("mass_error_2").to_numpy(zero_copy_only=False).astype(float)
            worst = rows.column("worst").to_numpy()
            i, j = cell(d1), cell(d2)
            cells = np.full((grid.size, grid.size), -np.inf)
            np.maximum.at(cells, (i, j), worst)
            cells[cells == -np.inf] = np.nan
            heatmaps[name] = cells
    mass_errors = np.column_stack(
        [table.column(c).to_numpy(zero_copy_only=False).astype(float) for c in mass]
    )
    settings = {
        "folder": str(folder),
        "runs": table.num_rows,
        "controllers": names,
        "robots": sorted(set(table.column("robot").to_pylist())),
    }
    return Robustness(mass_errors, max_errors, grid, heatmaps, settings)


def _column(table: pa.Table, name: str) -> NDArray[np.float64]:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)


def robustness_summary(
    runs: str | Path, grid: str | Path | None, settings: dict[str, Any]
) -> Robustness:
    """The robustness study's results from its datasets (one robot, one gain, one noise).

    Parameters
    ----------
    runs : str or pathlib.Path
        Dataset of the random runs: the ranking, the mass errors and max errors per run
        (in draw order; every controller sees the same draws).
    grid : str or pathlib.Path, optional
        Dataset of the (δ1, δ2) mass grid (one run per cell): the heatmaps.
    settings : dict
        What the study records of its set-up (robot, runs, δ_max, noise, seed, ...).

    Raises
    ------
    InvalidArgument
        If a folder holds no sweep of runs.
    """
    table = read_sweep(runs)
    names = list(dict.fromkeys(table.column("controller").to_pylist()))
    n = sum(
        1
        for c in table.column_names
        if c.startswith("max_error_") and table.column(c).null_count < table.num_rows
    )
    max_errors: dict[str, NDArray[np.float64]] = {}
    mass_errors = np.zeros((0, n))
    for name in names:
        rows = table.filter(pc.equal(table.column("controller"), name)).sort_by("draw")
        max_errors[name] = np.column_stack([_column(rows, f"max_error_{k + 1}") for k in range(n)])
        mass_errors = np.column_stack([_column(rows, f"mass_error_{k + 1}") for k in range(n)])
    values = np.zeros(0)
    heatmaps: dict[str, NDArray[np.float64]] = {}
    if grid is not None:
        cells = read_sweep(grid)
        values = np.unique(_column(cells, "mass_error_1"))
        for name in names:
            rows = cells.filter(pc.equal(cells.column("controller"), name))
            i = np.searchsorted(values, _column(rows, "mass_error_1"))
            j = np.searchsorted(values, _column(rows, "mass_error_2"))
            heatmap = np.full((values.size, values.size), np.nan)
            heatmap[i, j] = _column(rows, "worst")
            heatmaps[name] = heatmap
    return Robustness(mass_errors, max_errors, values, heatmaps, settings)
