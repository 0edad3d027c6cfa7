"""Every controller of the registry on the same arms, changes and unmodelled dynamics.

:func:`compare` runs a list of controllers, given by their registry names
(:data:`~fbl_pin.controllers.LAWS`), through a list of scenarios (:data:`SCENARIOS`), on
the Pinocchio plant and on the MuJoCo plant, and tabulates for each run:

- the maximum tracking error over the run [rad] (worst joint);
- the maximum error over the run's last 0.5 s [rad] (worst joint): convergence;
- the peak torque [N m] (largest |τ| of any joint);
- the compute time of the controller per sample [µs], measured around each
  ``Controller.compute`` call (wall time on the machine of the run; indicative only).

Controllers
-----------
Model-based laws (``pd``, ``pd-gravity``, ``ctc``, ``fl``, ``fl-thesis``, and any later
law of the registry without a network) are built on the *nominal* URDF model. A law with
a network, say ``nctc``, comes in two entries:

- ``nctc``: its network trained on measured data of the *nominal* plant (Pinocchio's, the
  URDF's own parameters);
- ``nctc-retrained``: its network trained on measured data of the scenario's *true*
  plant: the changed masses or the payload, or, in the drive scenarios, the MuJoCo plant
  with its unmodelled drive dynamics itself. In the mass-change and payload scenarios the
  data are measured on the Pinocchio plant of the changed arm and the same network drives
  both plants.

The networks come from the training recipes of :mod:`fbl_pin.learning`
(:func:`~fbl_pin.learning.train_nctc`, :func:`~fbl_pin.learning.train_nfl`), with
``samples`` measured samples and ``iterations`` Levenberg-Marquardt iterations.

Scenarios
---------
See :data:`SCENARIOS`: the thesis mass change at t = 0 and at t = 1 s; a 1 kg payload
picked up by the UR5 at 1 s; an 8-s back-and-forth move under the mass change; and the
geared-drive dynamics a URDF does not state (:mod:`fbl_pin.sim.plants.drives`), on the
MuJoCo plant, with friction and armature only or also with encoder quantisation and a
one-sample computation delay. Through an encoder the controller measures quantised
positions; the table's errors are those of the *true* positions
(:meth:`~fbl_pin.sim.PlantWrapper.true_states`).

What it shows on the drive scenarios (measured 2026-12-15)
-----------------------------------------------------------
``drive-friction`` (:data:`~fbl_pin.sim.SMALL_ARM_DRIVE`: 1 N m s/rad viscous and
0.5 N m Coulomb friction, 1 kg m² rotor inertia per joint; MuJoCo plant), max error:
CTC and FL with the URDF model 1.69e-2 rad. Trained on that plant's measured data:

- NFL with feed-forward (``nfl-ff-retrained``): 1.27e-3 rad (13x better) with 5000
  samples and 200 LM iterations, 1.75e-3 rad (9.7x) with the recipe's defaults
  (10,000 samples, 300 iterations);
- NCTC (``nctc-retrained``): 5.3e-4 rad (32x) with the recipe's defaults, 1.65e-3 rad
  (10x) with 5000 samples and 200 iterations. On the drive plants its networks see
  every input (``train_nctc(..., inputs="all")``): the thesis's input selection hides
  q̇_2 from joint 2's network, which is right for rigid-body dynamics (q̇_n drops out of
  τ_n) but not for the drive's b q̇_2 + τ_c sign(q̇_2). With the thesis's inputs joint
  2's fit stalls at 0.81 N m RMS on training and validation data alike (no overfitting:
  the LM run stops early on its validation split at iteration 214), the network guesses
  the friction of q̇_2 from the other inputs, and how well that guess happens to hold on
  the evaluation move (where q̇_1 = q̇_2) decides the result: 2.97e-3 rad (5.7x) at
  5000 samples and 200 iterations, 8.3e-3 / 9.1e-3 rad (2.0x / 1.9x) at 10,000 samples
  and 200 / 500 iterations. The error peaks mid-move (t = 1.13-1.16 s, q̇ = 0.9 rad/s),
  not at the velocity reversals, so the Coulomb step at q̇ = 0 is not the cause. With
  all inputs joint 2's fit reaches 0.17 N m RMS (0.27 N m at 200 iterations), below the
  0.5 N m Coulomb step; the networks are slightly larger (6 instead of 5 inputs for
  joint 2);
- ``nfl-retrained`` (the thesis's outer loop without feed-forward, eq. 4.42) 1.5e-2 rad:
  that law lags the reference by itself (fl-thesis with the exact model on the ideal
  plant: 1.34e-2 rad), so it cannot gain 5x on anything; it halves fl-thesis's 3.0e-2
  rad (over training seeds 0-9, 1.38e-2 to 1.50e-2 rad: 2.00-2.17x below fl-thesis,
  1.03-1.12 times the floor; ``for s in $(seq 0 9); do fbl-pin compare --scenarios
  drive-friction --plants mujoco --controllers fl-thesis,nfl-retrained --seed $s --out
  out/seeds/$s; done``);
- networks trained on the *nominal* plant (``nctc``, ``nfl-ff``) carry CTC's model error
  (1.7e-2 rad); ``nctc-online`` (nominal network, online correction) 1.7e-2 rad, and
  ``nctc-online-retrained`` (the all-input network, corrected online) 4.4e-4 rad (38x).

``drive-full`` adds the encoder (1.53e-5 rad per count, velocity from the counts'
differences) and the one-sample delay. Model-based laws hardly notice (CTC 1.68e-2 rad).
Networks trained on that plant's measured counts as recorded fail (NCTC 12 rad, training
RMS 29 / 14 N m): second differences of quantised positions are noisy by
``resolution / dt²`` ≈ 15 rad/s² at 1 ms, more than the excitation's accelerations. The
study therefore smooths the encoder plants' positions before differencing
(:mod:`fbl_pin.learning.smoothing`, a zero-phase cubic Savitzky-Golay filter of
:data:`~fbl_pin.learning.smoothing.ENCODER_SMOOTHING_WINDOW` = 201 samples) and pairs
each motion with the command of the sample before, the one the delayed drive applied
(``torque_delay``, found from the plant). Then ``nctc-retrained`` reaches 1.03e-3 rad
(16x better than CTC; drive-friction without the encoder: 5.3e-4) and
``nfl-ff-retrained`` 9.9e-4 rad (17x better than FL); ``nfl-retrained`` 1.38e-2 rad, its
no-feed-forward floor. These are seed 0's. Over seeds 0-19 at 200 iterations (``--quick``;
each seed draws the measured excitation, the initial weights and the validation split;
mujoco 4.0.1, 2026-12-25): ``nctc-retrained`` 8.4e-4 to 2.1e-3 rad, median 1.3e-3, that is
8.1x to 19.9x below CTC (median 13x, 17 of 20 seeds at 10x or more); ``nfl-ff-retrained``
8.6e-4 to 1.9e-3 rad, 8.7x to 19.5x below FL (median 12.9x, 16 of 20). Command: ``for s in
$(seq 0 19); do fbl-pin compare --scenarios drive-full --plants mujoco --controllers
ctc,fl,nctc-retrained,nfl-ff-retrained --quick --seed $s --out out/seeds/$s; done``. A
rounding-level change of the data moves a seed's network as far as that spread, and
further: with mujoco 4.2.0, whose runs of this plant differ from 4.0.1's by 1e-16 rad, seed
0 gives 2.7e-3 rad (6.3x), below the 20 seeds' range. The online laws correct from
differences taken in the loop, causally, where no zero-phase smoothing applies:
``nctc-online`` from the nominal network gains 2.5x (6.8e-3 rad), ``nctc-online-retrained``
loses (8.1e-2 rad).

The laws that adapt online need no measured data and no drive model: on
``drive-friction`` ``adaptive`` reaches 3.1e-6 rad (its inertial parameters absorb the
rotor inertia and the viscous friction's effect along the move), ``robust`` 9.6e-4 rad
and ``nn-adaptive`` 4.0e-3 rad; on ``drive-full`` 1.4e-3, 8.2e-4 and 4.1e-3 rad.

Commands: ``fbl-pin compare --scenarios drive-friction --controllers
ctc,fl,fl-thesis,nctc,nctc-retrained,nctc-online,nctc-online-retrained,nfl-ff,nfl-ff-retrained,nfl-retrained
--plants mujoco`` (the recipes' defaults); ``fp.compare(["drive-friction"], [...],
cache=False)`` (the test, ``tests/test_compare.py``).

What it shows on the mass change (measured 2026-12-15)
------------------------------------------------------
Over the last 0.5 s of ``mass-change-0`` (worst joint, both plants alike): ``adaptive``
3.8e-6 rad (the literature's figure: 2.28e-4), ``nn-adaptive`` 4.3e-4 rad (no offline
training; 155x below CTC's nominal model, 6.7e-2 rad), ``robust`` 1.1e-2 rad (its
boundary layer). On ``back-and-forth`` the last 4-s cycle of ``adaptive`` stays within
4.7e-6 rad (target 1e-5). ``tests/test_compare.py`` asserts these and that ranking.

Network cache
-------------
Training dominates the study's run time (UR5 networks take minutes each). The networks
are kept in the network cache of :mod:`fbl_pin.learning.network_cache`, keyed by role,
inputs, the training plant (robot, change or drive values), seed, samples, iterations
and the training code (for the drive plants also the MuJoCo and drive modules' code),
so a second ``fbl-pin compare`` trains nothing; ``cache=False`` (``--no-cache``) trains
every network now.
"""

from __future__ import annotations

import hashlib
import re
import textwrap
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray
from tqdm import tqdm

from .._files import json_text, output_folder
from ..controllers import LAWS, Controller, get_law, make_controller
from ..exceptions import InvalidArgument, SimulationDiverged
from ..learning import (
    DEFAULT_NCTC_ITERATIONS,
    DEFAULT_NFL_ITERATIONS,
    DEFAULT_SAMPLES,
    nctc_data,
    nfl_data,
    train_nctc,
    train_nfl,
)
from ..learning.network_cache import cached_network
from ..learning.smoothing import ENCODER_SMOOTHING_WINDOW
from ..neural import (
    AffineNeuralModel,
    NeuralModel,
    TrainingReport,
)
from ..neural.inputs import InputSelection
from ..results import Results
from ..robot import Robot, load_robot
from ..sim import (
    SMALL_ARM_DRIVE,
    GearedDrive,
    MuJoCoPlant,
    PinocchioPlant,
    Plant,
    PlantWrapper,
    simulate,
    unmodelled_plant,
)
from .compare_scenarios import PLANT_NAMES, SCENARIOS, Scenario

#: Window at the end of each run over which convergence is measured [s].
FINAL_WINDOW = 0.5
#: Suffix of a network law's entry whose network is trained on the scenario's true plant.
RETRAINED = "-retrained"
#: Laws written on another branch: in the default list once registered.
_LATER_LAWS = ("adaptive", "robust", "nn-adaptive")
_SAFE_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*$")

Network = NeuralModel | AffineNeuralModel


def default_controllers() -> list[str]:
    """The comparison's default entries: the thesis's laws, then the later ones if registered.

    ``pd, pd-gravity, ctc, fl-thesis, nctc, nctc-retrained, nctc-online, nfl,
    nfl-retrained``, followed by ``adaptive``, ``robust`` and ``nn-adaptive`` when the
    registry has them.
    """
    names = [
        "pd",
        "pd-gravity",
        "ctc",
        "fl-thesis",
        "nctc",
        "nctc-retrained",
        "nctc-online",
        "nfl",
        "nfl-retrained",
    ]
    return names + [name for name in _LATER_LAWS if name in LAWS]


@dataclass(frozen=True)
class Entry:
    """One controller of the comparison: a registry law, and where its network is trained.

    Attributes
    ----------
    name : str
        As given: a law name, or a network law's name with ``-retrained``.
    law : str
        The registry name.
    retrained : bool
        The network is trained on the scenario's true plant (not the nominal one).
    """

    name: str
    law: str
    retrained: bool

    @classmethod
    def parse(cls, name: str) -> Entry:
        """The entry called ``name``.

        Raises
        ------
        InvalidArgument
            If ``name`` is no registered law (or network law plus ``-retrained``), or
            names a task-space law.
        """
        if not isinstance(name, str):
            raise InvalidArgument(f"controller names must be strings; got {name!r}")
        retrained = name.endswith(RETRAINED) and name not in LAWS
        law_name = name[: -len(RETRAINED)] if retrained else name
        if law_name not in LAWS:
            raise InvalidArgument(
                f"unknown controller {name!r}: choose registered laws {list(LAWS)}, or a "
                f"network law with {RETRAINED!r} (e.g. 'nctc{RETRAINED}')"
            )
        law = get_law(law_name)
        if retrained and law.network is None:
            raise InvalidArgument(
                f"controller {name!r}: {law_name!r} has no network to retrain; drop {RETRAINED!r}"
            )
        if law.task_space:
            raise InvalidArgument(
                f"controller {name!r} controls a frame; the comparison tracks joint references"
            )
        return cls(name, law_name, retrained)


@dataclass(frozen=True)
class ComparisonRow:
    """One run of the comparison table.

    Attributes
    ----------
    scenario, plant, controller : str
        What ran where.
    max_error : list of float or None
        Maximum |e| over the run, per joint [rad]; ``None`` if the run diverged.
    final_error : list of float or None
        Maximum |e| over the last :data:`FINAL_WINDOW` seconds, per joint [rad].
    peak_torque : list of float or None
        Maximum |τ| commanded, per joint [N m].
    compute_time : float or None
        Mean wall time of one ``compute`` call [s] (measured, machine-dependent).
    diverged : str or None
        Why and when the run stopped, if it diverged.
    """

    scenario: str
    plant: str
    controller: str
    max_error: list[float] | None
    final_error: list[float] | None
    peak_torque: list[float] | None
    compute_time: float | None
    diverged: str | None = None

    @property
    def worst_error(self) -> float:
        """Largest max error of any joint [rad]; infinity if the run diverged."""
        return float("inf") if self.max_error is None else max(self.max_error)

    @property
    def worst_final_error(self) -> float:
        """Largest error of any joint over the last 0.5 s [rad]; infinity if diverged."""
        return float("inf") if self.final_error is None else max(self.final_error)


@dataclass
class Comparison:
    """What :func:`compare` made: the table, the runs, the figures and how.

    Attributes
    ----------
    rows : list of ComparisonRow
        One per scenario, plant and controller.
    runs : dict
        ``(scenario, plant, controller) -> Results`` (true states through wrappers).
    figures : dict of str to Path
        Figure files by scenario (when written to a folder).
    settings : dict
        Seed, training sizes, drive values: how the numbers were made.
    """

    rows: list[ComparisonRow]
    runs: dict[tuple[str, str, str], Results]
    figures: dict[str, Path] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def row(self, scenario: str, plant: str, controller: str) -> ComparisonRow:
        """The row of one run.

        Raises
        ------
        InvalidArgument
            If the comparison has no such run.
        """
        for candidate in self.rows:
            if (candidate.scenario, candidate.plant, candidate.controller) == (
                scenario,
                plant,
                controller,
            ):
                return candidate
        raise InvalidArgument(f"no run of {controller!r} on the {plant} plant in {scenario!r}")

    def markdown(self) -> str:
        """The table as GitHub markdown, one section per scenario, after how it was made."""
        settings = self.settings
        lines: list[str] = [
            "Errors: worst joint, true positions (not the encoder's). Model-based laws use "
            "the nominal URDF model; `<law>` networks are trained on the nominal Pinocchio "
            "plant, `<law>-retrained` on the scenario's true plant (the drive scenarios: "
            f"the MuJoCo plant with drives itself); {settings.get('training_samples')} "
            f"measured samples, LM iterations {settings.get('training_iterations') or 'default'}"
            f", seed {settings.get('seed')}. Compute time: mean wall time of one "
            "`compute` call on the machine of the run. `nfl`, `nfl-retrained` and "
            "`fl-thesis` are the thesis's NFL law, outer loop K_D ė + K_p e without the "
            "feed-forward q̈_d (eq. 4.42): it lags the reference by itself (fl-thesis with "
            "the exact model on the ideal plant: 1.3e-2 rad on the thesis move), so their "
            "errors cannot fall below that lag whatever the network; `fl` and `nfl-ff` "
            "are the same laws with feed-forward.",
            "",
        ]
        for name in dict.fromkeys(row.scenario for row in self.rows):
            lines += [
                f"### {name}: {SCENARIOS[name].description}",
                "",
                "| plant | controller | max error [rad] | max error, last 0.5 s [rad] | "
                "peak torque [N m] | compute per sample [µs] |",
                "|---|---|---:|---:|---:|---:|",
            ]
            for row in self.rows:
                if row.scenario != name:
                    continue
                if row.diverged is not None:
                    lines.append(
                        f"| {row.plant} | {row.controller} | diverged: {row.diverged} ||||"
                    )
                    continue
                assert row.peak_torque is not None and row.compute_time is not None
                lines.append(
                    f"| {row.plant} | {row.controller} | {row.worst_error:.3g} | "
                    f"{row.worst_final_error:.3g} | {max(row.peak_torque):.3g} | "
                    f"{row.compute_time * 1e6:.3g} |"
                )
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"

    def to_json(self) -> str:
        """Settings and rows as JSON text (the per-joint values included)."""
        return json_text(
            {"settings": self.settings, "rows": [asdict(r) for r in self.rows]}, indent=2
        )

    def save(self, folder: str | Path) -> Path:
        """Write ``table.md``, ``table.json`` and ``figures/<scenario>.png`` into ``folder``."""
        folder = output_folder(folder)
        figures = output_folder(folder / "figures")
        for name in dict.fromkeys(row.scenario for row in self.rows):
            path = figures / f"{_safe(name)}.png"
            self.figure(name).savefig(path, dpi=110)
            self.figures[name] = path
        (folder / "table.md").write_text(self.markdown())
        (folder / "table.json").write_text(self.to_json() + "\n")
        return folder

    def figure(self, scenario: str) -> Figure:
        """Worst-joint ``|e(t)|`` of every controller, one panel per plant (log scale)."""
        plants = [p for p in PLANT_NAMES if any(k[:2] == (scenario, p) for k in self.runs)]
        if not plants:
            raise InvalidArgument(f"the comparison has no run of the scenario {scenario!r}")
        figure = Figure(figsize=(5.2 * len(plants), 3.6), layout="constrained")
        axes = figure.subplots(1, len(plants), squeeze=False)[0]
        for axis, plant in zip(axes, plants, strict=True):
            for (name, on, controller), run in self.runs.items():
                if (name, on) == (scenario, plant):
                    worst = np.max(np.abs(run.error), axis=1)
                    axis.semilogy(run.time, np.maximum(worst, 1e-7), label=controller, lw=1.1)
            axis.set_title(f"{plant} plant")
            axis.set_xlabel("time [s]")
            axis.set_ylabel("max over joints |e| [rad]")
            axis.set_ylim(bottom=1e-6)
            axis.grid(True, which="both", alpha=0.3)
        axes[-1].legend(fontsize=7, loc="best")
        title = textwrap.fill(f"{scenario}: {SCENARIOS[scenario].description}", 70 * len(plants))
        figure.suptitle(title, fontsize=9)
        return figure


class _Timed(Controller):
    """A controller whose ``compute`` calls are timed (the study's compute-time column)."""

    def __init__(self, controller: Controller):
        self.inner = controller
        self.name = controller.name
        self.nq = controller.nq
        self.output_dimension = controller.output_dimension
        self.joint_space = controller.joint_space
        self.sample_time = controller.sample_time
        self.calls = 0
        self.seconds = 0.0

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        start = time.perf_counter()
        tau = self.inner.compute(q, v, y_desired, dy_desired, ddy_desired)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return tau

    def output(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.inner.output(q)

    def run_report(self) -> dict[str, Any]:
        return self.inner.run_report()

    def reset(self) -> None:
        self.inner.reset()
        self.calls, self.seconds = 0, 0.0


def _safe(name: str) -> str:
    if not _SAFE_NAME.match(name):
        raise InvalidArgument(f"{name!r} is not a safe file name (a-z, 0-9 and '-')")
    return name


def _choose(
    names: Sequence[str] | None, known: Sequence[str], what: str, default: Sequence[str]
) -> list[str]:
    if names is None:
        return list(default)
    if isinstance(names, str):
        names = [names]
    chosen = list(names)
    unknown = [name for name in chosen if name not in known]
    if unknown or not chosen:
        raise InvalidArgument(
            f"{what}: unknown {unknown or 'none given'}; choose from {list(known)}"
        )
    return list(dict.fromkeys(chosen))


def compare(
    scenarios: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    *,
    plants: Sequence[str] = PLANT_NAMES,
    out: str | Path | None = None,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    iterations: int | None = None,
    drive: GearedDrive = SMALL_ARM_DRIVE,
    cache: bool = True,
    progress: bool = True,
) -> Comparison:
    """Run every controller through every scenario, on each plant, and tabulate.

    Parameters
    ----------
    scenarios : sequence of str, optional
        Names from ``SCENARIOS``; all by default.
    controllers : sequence of str, optional
        Registry names, or network laws with ``-retrained`` (module notes);
        ``default_controllers`` by default.
    plants : sequence of str
        ``"pinocchio"`` and/or ``"mujoco"``; a scenario runs on those it supports.
    out : str or Path, optional
        Folder for ``table.md``, ``table.json`` and ``figures/``; nothing is written
        without it.
    seed : int
        Seed of every excitation, initial weights and validation split.
    samples : int
        Measured training samples per network (the thesis: 10,000).
    iterations : int, optional
        Levenberg-Marquardt iterations of every network; the recipes' defaults if
        ``None``.
    drive : GearedDrive
        The drive of every joint in the drive scenarios.
    cache : bool
        Keep trained networks in the network cache and reuse them (module notes); with
        ``False`` every network is trained now.
    progress : bool
        Show a progress bar over the runs.

    Returns
    -------
    Comparison

    Raises
    ------
    InvalidArgument
        For an unknown scenario, controller or plant, or a bad training size.
    """
    chosen = _choose(scenarios, list(SCENARIOS), "scenarios", list(SCENARIOS))
    entries = [
        Entry.parse(name)
        for name in _choose(controllers, _entry_names(), "controllers", default_controllers())
    ]
    on = _choose(plants, PLANT_NAMES, "plants", PLANT_NAMES)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InvalidArgument(f"seed must be an integer; got {seed!r}")
    if iterations is not None and (
        isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1
    ):
        raise InvalidArgument(f"iterations must be a positive integer or None; got {iterations!r}")
    if not isinstance(drive, GearedDrive):
        raise InvalidArgument(f"drive must be a GearedDrive; got {type(drive).__name__}")
    robots: dict[str, Robot] = {}
    networks = _Networks(seed, samples, iterations, cache)
    runs_todo = [
        (SCENARIOS[name], plant, entry)
        for name in chosen
        for plant in on
        if plant in SCENARIOS[name].plants
        for entry in entries
    ]
    if not runs_todo:
        raise InvalidArgument(
            f"no scenario of {chosen} runs on the plants {on}: the drive scenarios run on "
            "'mujoco' only"
        )
    rows: list[ComparisonRow] = []
    runs: dict[tuple[str, str, str], Results] = {}
    bar = tqdm(runs_todo, desc="compare", unit="run", disable=not progress)
    for scenario, plant_name, entry in bar:
        bar.set_postfix_str(f"{scenario.name} {plant_name} {entry.name}")
        if scenario.robot not in robots:
            robots[scenario.robot] = load_robot(scenario.robot)
        robot = robots[scenario.robot]
        plant = _plant(scenario, plant_name, robot, drive)
        controller = _Timed(_controller(entry, scenario, robot, plant, drive, networks))
        row, results = _run(scenario, plant_name, entry.name, plant, controller, robot)
        rows.append(row)
        if results is not None:
            runs[(scenario.name, plant_name, entry.name)] = results
    comparison = Comparison(
        rows,
        runs,
        settings={
            "seed": seed,
            "training_samples": samples,
            "training_iterations": iterations,
            "drive": drive.joint_values(),
            "final_window_s": FINAL_WINDOW,
            "networks": networks.described,
        },
    )
    if out is not None:
        comparison.save(out)
    return comparison


#: Network roles this study trains (the literal NFL is a reading shown by the reproduction).
_TRAINED_ROLES = ("nctc", "nfl")


def _entry_names() -> list[str]:
    names = [
        name
        for name, law in LAWS.items()
        if not law.task_space and (law.network is None or law.network in _TRAINED_ROLES)
    ]
    return names + [name + RETRAINED for name in names if LAWS[name].network is not None]


def _plant(scenario: Scenario, name: str, robot: Robot, drive: GearedDrive) -> Plant:
    if name == "pinocchio":
        return PinocchioPlant(robot)
    if not scenario.drive:
        return MuJoCoPlant(robot)
    return unmodelled_plant(
        robot,
        drive,
        friction="friction" in scenario.drive,
        armature="armature" in scenario.drive,
        encoder="encoder" in scenario.drive,
        delay="delay" in scenario.drive,
    )


#: Sources of the drive plants: a network trained on one is keyed by their code too.
_PLANT_SOURCES = ("sim/plants/mujoco.py", "sim/plants/drives.py", "sim/plants/wrapper.py")


def _plant_digest() -> str:
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for name in _PLANT_SOURCES:
        path = package / name
        digest.update(path.read_bytes() if path.exists() else b"")
    return digest.hexdigest()[:16]


class _Networks:
    """The networks of a comparison, trained once per role and training plant.

    With ``cache`` they are kept in the network cache of :mod:`fbl_pin.learning`
    (``<cache>/networks``), keyed by everything they depend on: role, inputs, the
    training plant's description, seed, samples, iterations and the training code (and,
    for the drive plants, the plants' code).
    """

    def __init__(self, seed: int, samples: int, iterations: int | None, cache: bool):
        self.seed, self.samples, self.iterations = seed, samples, iterations
        self.cache = cache
        self._trained: dict[tuple[str, str], Network] = {}
        self.described: dict[str, Any] = {}

    def get(
        self,
        role: str,
        robot: str,
        key: str,
        plant: Robot | Plant,
        friction: bool = False,
        smoothing_window: int = 1,
    ) -> Network:
        """The ``role`` network trained on ``plant`` (``key`` names the plant).

        ``friction``: the plant has joint friction, so NCTC's networks see every input.
        ``smoothing_window``: the measured positions are smoothed before differencing
        (:func:`~fbl_pin.learning.collect_plant_data`; the encoder plants').
        """
        if (role, key) in self._trained:
            return self._trained[(role, key)]
        inputs: InputSelection = "all" if role == "nctc" and friction else "thesis"
        iterations = self.iterations or (
            DEFAULT_NCTC_ITERATIONS if role == "nctc" else DEFAULT_NFL_ITERATIONS
        )
        reports: list[TrainingReport] = []

        def train_nctc_network() -> NeuralModel:
            data = nctc_data(
                plant, seed=self.seed, samples=self.samples, smoothing_window=smoothing_window
            )
            network, report = train_nctc(
                plant, seed=self.seed, iterations=iterations, data=data, inputs=inputs
            )
            reports.append(report)
            return network

        def train_nfl_network() -> AffineNeuralModel:
            data = nfl_data(
                plant,
                seed=self.seed + 2,
                samples=self.samples,
                smoothing_window=smoothing_window,
            )
            network, report = train_nfl(plant, seed=self.seed + 2, iterations=iterations, data=data)
            reports.append(report)
            return network

        start = time.perf_counter()
        description = {
            "study": "compare",
            "role": role,
            "inputs": inputs,
            "plant": key,
            "seed": self.seed,
            "samples": self.samples,
            "iterations": iterations,
            **({"plant_code": _plant_digest()} if friction else {}),
            **({"smoothing_window": smoothing_window} if smoothing_window > 1 else {}),
        }
        network: Network
        if not self.cache:
            network, hit = (train_nctc_network() if role == "nctc" else train_nfl_network()), False
        elif role == "nctc":
            network, hit = cached_network(description, train_nctc_network, robot=robot, role=role)
        else:
            network, hit = cached_network(description, train_nfl_network, robot=robot, role=role)
        self._trained[(role, key)] = network
        described: dict[str, Any] = {
            "seconds": time.perf_counter() - start,
            "samples": self.samples,
            "max_iterations": iterations,
            "inputs": inputs if role == "nctc" else "x = [q, q̇] (α and β)",
            "smoothing_window": smoothing_window,
            "cached": hit,
        }
        if reports:
            described.update(
                iterations=reports[0].iterations,
                stop_reasons=list(reports[0].stop_reasons),
                train_rms=reports[0].train_rms.tolist(),
                validation_rms=None
                if reports[0].validation_rms is None
                else reports[0].validation_rms.tolist(),
            )
        self.described[f"{role} on {key}"] = described
        return network


def _controller(
    entry: Entry,
    scenario: Scenario,
    robot: Robot,
    plant: Plant,
    drive: GearedDrive,
    networks: _Networks,
) -> Controller:
    law = get_law(entry.law)
    network: Network | None = None
    if law.network is not None:
        if not entry.retrained:
            network = networks.get(
                law.network, robot.name, f"{robot.name} (nominal, Pinocchio)", robot
            )
        elif scenario.drive:
            key = (
                f"{robot.name} ({'+'.join(scenario.drive)}, MuJoCo with drives "
                f"{json_text(drive.joint_values())})"
            )
            network = networks.get(
                law.network,
                robot.name,
                key,
                _plant(scenario, "mujoco", robot, drive),
                friction="friction" in scenario.drive,
                smoothing_window=ENCODER_SMOOTHING_WINDOW if "encoder" in scenario.drive else 1,
            )
        else:
            key = f"{robot.name} ({scenario.change}, Pinocchio)"
            network = networks.get(law.network, robot.name, key, scenario.true_robot(robot))
    return make_controller(entry.law, robot, network=network, dt=plant.dt)


def _run(
    scenario: Scenario,
    plant_name: str,
    name: str,
    plant: Plant,
    controller: _Timed,
    robot: Robot,
) -> tuple[ComparisonRow, Results | None]:
    trajectory = scenario.trajectory(robot)
    try:
        results = simulate(plant, controller, trajectory, events=scenario.events(robot))
    except SimulationDiverged as error:
        return ComparisonRow(
            scenario.name, plant_name, name, None, None, None, None, str(error)
        ), None
    if isinstance(plant, PlantWrapper):
        true_q, true_v = plant.true_states()
        results = replace(results, q=true_q, v=true_v, y=true_q.copy())
    window = results.metrics_between(float(results.time[-1]) - FINAL_WINDOW)
    row = ComparisonRow(
        scenario.name,
        plant_name,
        name,
        max_error=results.metrics.max_abs_error,
        final_error=window.max_abs_error,
        peak_torque=np.max(np.abs(results.tau), axis=0).tolist(),
        compute_time=controller.seconds / max(controller.calls, 1),
    )
    return row, results
