"""What a reproduction of the thesis holds, and the measurements its table rows are made of.

Each number of thesis chapter 5 is a :class:`Row`; each row names the measurement
function below that read it off a run (``measurement``), the way the thesis read it off
its figure. The measurements take a :class:`~fbl_pin.Results` and a joint index (0-based)
and use the tracking error ``e = q_d − q`` [rad]:

- :func:`max_error`: ``max_t |e|`` over the run;
- :func:`peak_within_motion` / :func:`peak_within_motion_time`: the largest *interior*
  local maximum of ``|e|`` (a value at the end of the run is not a peak), as one reads
  "reached a peak of 0.027 at 0.6 seconds" off a figure;
- :func:`dip_after_peak`: the smallest ``|e|`` between that peak and the end ("goes
  down smoothly to a low value of 0.005");
- :func:`final_error`: ``|e|`` at the last sample ("settles at ... by 2 seconds");
- :func:`peak_time`: the time of ``max_t |e|``;
- :func:`rms_error`: the RMS of ``e`` ("stayed in the range of 1e-6 rad");
- :func:`crossing_time`: the first time after 0.1 s at which ``e`` changes sign ("the
  actual path is seen to coincide with that of the reference");
- :func:`error_low`, :func:`error_high`: the signed minimum and maximum of ``e``
  ("lies between the range of −0.005 and −0.008").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..results import Results


def max_error(run: Results, joint: int) -> float:
    """``max_t |e_joint(t)|`` [rad]."""
    return float(np.max(np.abs(run.error[:, joint])))


def _interior_peak(run: Results, joint: int) -> int:
    magnitude = np.abs(run.error[:, joint])
    rising = magnitude[1:-1] >= magnitude[:-2]
    falling = magnitude[1:-1] > magnitude[2:]
    peaks = np.flatnonzero(rising & falling) + 1
    if peaks.size == 0:
        return int(np.argmax(magnitude))
    return int(peaks[np.argmax(magnitude[peaks])])


def peak_within_motion(run: Results, joint: int) -> float:
    """The largest interior local maximum of ``|e_joint|`` [rad] (module docstring)."""
    return float(abs(run.error[_interior_peak(run, joint), joint]))


def peak_within_motion_time(run: Results, joint: int) -> float:
    """The time of :func:`peak_within_motion` [s]."""
    return float(run.time[_interior_peak(run, joint)])


def dip_after_peak(run: Results, joint: int) -> float:
    """The smallest ``|e_joint|`` between :func:`peak_within_motion` and the end [rad]."""
    start = _interior_peak(run, joint)
    return float(np.min(np.abs(run.error[start:, joint])))


def final_error(run: Results, joint: int) -> float:
    """``|e_joint|`` at the last sample [rad]."""
    return float(abs(run.error[-1, joint]))


def peak_time(run: Results, joint: int) -> float:
    """The time of ``max_t |e_joint|`` [s]."""
    return float(run.time[int(np.argmax(np.abs(run.error[:, joint])))])


def rms_error(run: Results, joint: int) -> float:
    """The RMS of ``e_joint`` over the run [rad]."""
    return float(np.sqrt(np.mean(run.error[:, joint] ** 2)))


def crossing_time(run: Results, joint: int) -> float:
    """The first time after 0.1 s at which ``e_joint`` changes sign [s]; NaN if never."""
    error = run.error[:, joint]
    after = run.time > 0.1
    signs = np.sign(error)
    change = np.flatnonzero(after[1:] & (signs[1:] != signs[:-1]) & (signs[:-1] != 0.0))
    return float(run.time[change[0] + 1]) if change.size else float("nan")


def error_low(run: Results, joint: int) -> float:
    """The signed minimum of ``e_joint`` [rad]."""
    return float(np.min(run.error[:, joint]))


def error_high(run: Results, joint: int) -> float:
    """The signed maximum of ``e_joint`` [rad]."""
    return float(np.max(run.error[:, joint]))


#: The measurements by name (what :attr:`Row.measurement` names).
MEASUREMENTS = {
    function.__name__: function
    for function in (
        max_error,
        peak_within_motion,
        peak_within_motion_time,
        dip_after_peak,
        final_error,
        peak_time,
        rms_error,
        crossing_time,
        error_low,
        error_high,
    )
}


@dataclass(frozen=True)
class Row:
    """One reported quantity: the thesis's value and ours, each with how it was measured.

    Attributes
    ----------
    quantity : str
        What is measured, with the figure or section it comes from.
    thesis : float or None
        The thesis's number (None for a study the thesis only names, e.g. NFL under the
        mass change).
    ours : float or None
        Ours with the library's default recipe (Levenberg–Marquardt networks), on the
        Pinocchio plant; None for a thesis-recipe-only study (fine-tuning vs scratch) or a
        measurement that does not exist in the run (no sign change for
        :func:`crossing_time`).
    unit : str
        Unit of all values.
    mujoco : float or None
        The default-recipe number recomputed with MuJoCo as the plant (the controllers and
        networks unchanged: trained on Pinocchio-plant data).
    thesis_recipe : float or None
        Ours with the thesis recipe (:class:`~fbl_pin.learning.recipes.ThesisRecipe`:
        pattern back-propagation of bias-free bipolar 10-5-1 networks; for NCTC after the
        mass change the nominal network fine-tuned on the changed plant's data); for the
        NFL rows the thesis's NFL as it states it, the black-box network (q, q̇, v) → τ with
        v the PD output (:class:`~fbl_pin.LiteralNeuroFeedbackLinearization`); for a row
        without a network (CTC, FL) the same run as ``ours``.
    measurement : str
        The function of :mod:`fbl_pin.studies.reproduction` that measured it, with its
        arguments, e.g. ``"peak_within_motion(ctc-mass-change, link 1)"``.
    why : str
        Where ours (either recipe) differs from the thesis by more than 20 %, the analysis
        of why; empty otherwise.
    """

    quantity: str
    thesis: float | None
    ours: float | None
    unit: str
    mujoco: float | None = None
    thesis_recipe: float | None = None
    measurement: str = ""
    why: str = ""


def format_value(value: float | None) -> str:
    """A table cell: three significant digits, "—" for no value."""
    return "—" if value is None or not np.isfinite(value) else format(value, ".3g")


@dataclass
class Reproduction:
    """Everything :func:`reproduce` made.

    Attributes
    ----------
    rows : list of Row
        The comparison table.
    runs : dict of str to Results
        Each simulated run, by name (the Pinocchio plant).
    figures : dict of str to Path
        Each figure file, by thesis figure number(s).
    timings : dict of str to float
        Wall time of each step [s].
    folder : Path
        Where the files are.
    settings : dict
        Seed, quick mode, data sizes, recipes and which networks came from the cache.
    mujoco_runs : dict of str to Results
        The default-recipe runs repeated on the MuJoCo plant.
    """

    rows: list[Row]
    runs: dict[str, Results]
    figures: dict[str, Path]
    timings: dict[str, float]
    folder: Path
    settings: dict[str, Any] = field(default_factory=dict)
    mujoco_runs: dict[str, Results] = field(default_factory=dict)

    def markdown(self) -> str:
        """The table as GitHub markdown, then the numbered "why" notes."""
        lines = [
            "| quantity | thesis | ours, thesis recipe | ours, library default | "
            "MuJoCo plant | unit | measurement | why |",
            "|---|---:|---:|---:|---:|---|---|---|",
        ]
        notes: list[str] = []
        for r in self.rows:
            mark = ""
            if r.why:
                if r.why not in notes:
                    notes.append(r.why)
                mark = f"[{notes.index(r.why) + 1}]"
            values = (r.thesis, r.thesis_recipe, r.ours, r.mujoco)
            cells = " | ".join(format_value(value) for value in values)
            lines.append(f"| {r.quantity} | {cells} | {r.unit} | `{r.measurement}` | {mark} |")
        if notes:
            lines.append("")
            lines += [f"[{k}] {note}" for k, note in enumerate(notes, start=1)]
        return "\n".join(lines)
