"""The thesis's chapter-5 studies on the two-link arm, rerun and set beside its numbers.

:func:`reproduce` runs, on the embedded two-link arm and the thesis's quintic (both joints
0 → 1 rad in 2 s, 1 ms sampling with zero-order hold, K_p = 100, K_v = 20):

- CTC against NCTC on the nominal plant (thesis Fig. 5.1-5.3);
- CTC keeping the nominal model after the mass change m1 2 → 2.5 kg, m2 3 → 1 kg
  (Fig. 5.4-5.6);
- NCTC retrained on data of the changed plant (Fig. 5.7-5.9): with the library's recipe
  a new network from scratch; with the thesis recipe the nominal network *fine-tuned* on the
  changed plant's data (the thesis's "after training on new mass change data"), and, for
  comparison, the thesis recipe from scratch;
- the thesis's feedback-linearized law, outer loop K_D ė + K_p e (Fig. 5.10-5.12);
- NFL with its training data, positions and velocities (Fig. 5.13-5.19): with the library's
  recipe the structured network τ = α̂ + β̂ v; with the thesis recipe the thesis's black box
  (q, q̇, v) → τ (two bipolar 10-5-1 sub-networks without biases, pattern
  back-propagation, backward differences; :func:`~fbl_pin.learning.train_nfl`), v the
  realised acceleration, and the same with biases; the literal reading (v the PD output)
  by both recipes; and NFL under the mass change, with the nominal network and retrained
  (from scratch by the library's recipe, fine-tuned by the thesis's; the promise of the
  thesis's conclusion, §5.4);

and writes every figure (PNG), a table of each number the thesis reports beside ours
(``table.md`` and ``table.json``: columns thesis | ours, thesis recipe | ours, library
default | MuJoCo plant, each row naming its measurement in
:mod:`fbl_pin.studies.reproduction` and, where ours differs by more than 20 %, why), an
offline 3-D animation and one self-contained HTML report. Every default-recipe run is also
repeated with MuJoCo as the plant (the same controllers, the networks trained on
Pinocchio-plant data): the "MuJoCo plant" column.

The networks come from the user cache when they were trained before with the same recipe,
seed and data (:mod:`fbl_pin.learning.network_cache`): training all of them takes about
150 CPU-s, so only the first run pays for it.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from .._files import json_text
from ..controllers import (
    ComputedTorque,
    FeedbackLinearization,
    NeuralComputedTorque,
    NeuroFeedbackLinearization,
)
from ..controllers.literal_nfl import LiteralNeuroFeedbackLinearization
from ..exceptions import SimulationDiverged
from ..learning import DEFAULT_NFL_ITERATIONS, nctc_data, nfl_data, train_nctc, train_nfl
from ..learning.experiment import Differences
from ..learning.network_cache import cached_arrays, cached_network
from ..learning.recipes import (
    THESIS_RECIPE,
    THESIS_RECIPE_WITH_BIASES,
    NflReading,
    ThesisRecipe,
    thesis_model,
    thesis_nfl_model,
    train_literal_nfl,
    train_thesis_nctc,
    train_thesis_nfl,
)
from ..neural import train_levenberg_marquardt
from ..plotting import Quantity, plot_comparison
from ..results import Results
from ..robot import load_robot
from ..sim import MassChange, MuJoCoPlant, simulate
from ..trajectory import Quintic
from ..viz import export_html
from . import reproduction as measure
from .report import write_report
from .reproduction import Reproduction, Row

#: The thesis's mass change (§5.1): link 1 gains 0.5 kg, link 2 loses 2 kg.
THESIS_CHANGED_MASSES = (2.5, 1.0)
#: The thesis's training-set size (§4.5).
THESIS_SAMPLES = 10_000


def at_rest_error(nominal: Any, changed: Any, q: Any, kp: float = 100.0) -> Any:
    """The error CTC with the nominal model settles to at rest at ``q`` on the changed arm.

    At rest the law gives ``τ = M̂(q) K_p e + Ĝ(q)`` and the arm needs ``G(q)``, so
    ``e = M̂(q)⁻¹ (G(q) − Ĝ(q)) / K_p`` [rad]: with equal gains on both links the ratio
    of the links' final errors is fixed by ``M̂⁻¹ ΔG`` alone.
    """
    q = np.asarray(q, dtype=float)
    delta = changed.gravity_torque(q) - nominal.gravity_torque(q)
    return np.linalg.solve(nominal.mass_matrix(q), delta) / kp


def reproduce(
    folder: str | Path,
    *,
    quick: bool = False,
    seed: int = 0,
    animation: bool = True,
    progress: bool = True,
) -> Reproduction:
    """Rerun the thesis's studies and write figures, table and report into ``folder``.

    Parameters
    ----------
    folder : str or Path
        Output folder (created).
    quick : bool
        Train the networks with fewer iterations (Levenberg–Marquardt 250 instead of 500,
        NFL 150 instead of 300, pattern back-propagation 30 instead of 100 epochs, 90
        instead of 300 with biases) for CI;
        the data and the runs themselves are the full ones.
    seed : int
        Seed of every excitation, initial weights and presentation order.
    animation : bool
        Also export the CTC run as an offline meshcat page (``animation.html``).
    progress : bool
        Show a progress bar.

    Returns
    -------
    Reproduction
        The table, runs, figures and timings.
    """
    folder = Path(folder)
    figures_folder = folder / "figures"
    figures_folder.mkdir(parents=True, exist_ok=True)
    plant = load_robot("two_link")
    mujoco_plant = MuJoCoPlant(plant)
    changed = plant.with_masses(THESIS_CHANGED_MASSES)
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    samples = THESIS_SAMPLES
    iterations = 250 if quick else 500  # NCTC: LM iterations
    nfl_iterations = 150 if quick else DEFAULT_NFL_ITERATIONS
    epochs = 30 if quick else THESIS_RECIPE.max_epochs
    runs: dict[str, Results] = {}
    mujoco_runs: dict[str, Results] = {}
    timings: dict[str, float] = {}
    models: dict[str, Any] = {}
    cache_hits: dict[str, bool] = {}
    diverged: list[str] = []
    data_cache: dict[str, Any] = {}

    def data(name: str) -> Any:
        """Each experiment once, only when a network has to be trained on it."""
        if name not in data_cache:
            robot = changed if name.endswith("changed") else plant
            offset = 1 if name.endswith("changed") else 0
            if name.startswith("nctc-backward"):
                made = nctc_data(robot, seed=seed + offset, samples=samples, differences="backward")
            elif name.startswith("nctc"):
                made = nctc_data(robot, seed=seed + offset, samples=samples)
            elif name.startswith("nfl-backward"):
                made = nfl_data(
                    robot, seed=seed + 2 + offset, samples=samples, differences="backward"
                )
            else:
                made = nfl_data(robot, seed=seed + 2 + offset, samples=samples)
            data_cache[name] = made
        return data_cache[name]

    def described(role: str, recipe: str, dataset: str, **extra: Any) -> dict[str, Any]:
        robot = changed if dataset.endswith("changed") else plant
        return {
            "role": role,
            "recipe": recipe,
            "seed": seed,
            "data": dataset,
            "robot": robot.name,
            "masses": robot.masses.tolist(),
            "samples": samples,
            **extra,
        }

    def network(key: str, description: dict[str, Any], train: Callable[[], Any]) -> None:
        role = description["role"]
        models[key], cache_hits[key] = cached_network(
            description, train, robot=plant.name, role=role
        )

    def run(name: str, controller: Any, mujoco: bool = True, **options: Any) -> str:
        try:
            runs[name] = simulate(plant, controller, quintic, **options)
        except SimulationDiverged:
            if mujoco:  # only a thesis-recipe network may leave the loop unstable
                raise
            diverged.append(name)  # its rows read "—", its curve is left out
            return name
        if mujoco:
            mujoco_runs[name] = simulate(mujoco_plant, controller, quintic, **options)
        return name

    def nctc_default(key: str, dataset: str) -> None:
        network(
            key,
            described("nctc", "default", dataset, iterations=iterations),
            lambda: train_nctc(
                changed if dataset.endswith("changed") else plant,
                seed=seed,
                data=data(dataset),
                iterations=iterations,
            )[0],
        )

    def thesis_network(
        key: str,
        dataset: str,
        start_from: str | None = None,
        recipe: ThesisRecipe = THESIS_RECIPE,
        reading: NflReading | None = None,
    ) -> None:
        """A thesis-recipe network: NCTC, or with ``reading`` the black-box NFL."""
        budget = epochs * recipe.max_epochs // THESIS_RECIPE.max_epochs
        network_seed = seed if reading is None else seed + 2

        def train() -> Any:
            # fine-tuning starts from a copy of the trained network, weights and scalers
            if start_from is not None:
                model = copy.deepcopy(models[start_from])
            elif reading is None:
                model = thesis_model(plant.nq, network_seed, recipe)
            else:
                model = thesis_nfl_model(plant.nq, network_seed, recipe)
            if reading is None:
                train_thesis_nctc(
                    model, data(dataset), seed=network_seed, recipe=recipe, max_epochs=budget
                )
            else:
                train_thesis_nfl(
                    model,
                    data(dataset),
                    reading,
                    seed=network_seed,
                    recipe=recipe,
                    max_epochs=budget,
                )
            return model

        # the NFL network is the black box (q, q̇, v) → τ of the literal law's file
        extra = {} if reading is None else {"reading": reading}
        network(
            key,
            described(
                "nctc" if reading is None else "nfl-literal",
                "thesis",
                dataset,
                epochs=budget,
                **extra,
                recipe_settings=recipe.to_dict(),
                fine_tuned_from=start_from,
            ),
            train,
        )

    def nfl_structured(key: str, dataset: str) -> None:
        network(
            key,
            described("nfl", "default", dataset, iterations=nfl_iterations),
            lambda: train_nfl(plant, seed=seed + 2, data=data(dataset), iterations=nfl_iterations)[
                0
            ],
        )

    def nfl_literal() -> None:
        network(
            "nfl-literal",
            described("nfl-literal", "default", "nfl", iterations=iterations),
            lambda: train_literal_nfl(
                plant, seed=seed + 2, data=data("nfl"), iterations=iterations
            )[0],
        )

    mass_change = [MassChange(0.0, THESIS_CHANGED_MASSES)]
    steps: list[tuple[str, Callable[[], Any]]] = [
        ("CTC, nominal plant", lambda: run("ctc", ComputedTorque(plant))),
        ("NCTC training (default recipe)", lambda: nctc_default("nctc", "nctc")),
        ("NCTC training (thesis recipe)", lambda: thesis_network("nctc-thesis", "nctc-backward")),
        (
            "NCTC training (thesis recipe with biases)",
            lambda: thesis_network(
                "nctc-thesis-biases", "nctc-backward", recipe=THESIS_RECIPE_WITH_BIASES
            ),
        ),
        ("NCTC, nominal plant", lambda: run("nctc", NeuralComputedTorque(models["nctc"]))),
        (
            "NCTC (thesis recipe with biases), nominal plant",
            lambda: run(
                "nctc-thesis-biases",
                NeuralComputedTorque(models["nctc-thesis-biases"]),
                mujoco=False,
            ),
        ),
        (
            "NCTC (thesis recipe), nominal plant",
            lambda: run("nctc-thesis", NeuralComputedTorque(models["nctc-thesis"]), mujoco=False),
        ),
        (
            "CTC, mass change",
            lambda: run("ctc-mass-change", ComputedTorque(plant), events=mass_change),
        ),
        (
            "NCTC retraining from scratch (default recipe)",
            lambda: nctc_default("nctc-retrained", "nctc-changed"),
        ),
        (
            "NCTC fine-tuning (thesis recipe)",
            lambda: thesis_network(
                "nctc-thesis-retrained", "nctc-backward-changed", start_from="nctc-thesis"
            ),
        ),
        (
            "NCTC retraining from scratch (thesis recipe)",
            lambda: thesis_network("nctc-thesis-scratch", "nctc-backward-changed"),
        ),
        (
            "NCTC retrained, mass change",
            lambda: [
                run(
                    name,
                    NeuralComputedTorque(models[name]),
                    mujoco=name == "nctc-retrained",
                    events=mass_change,
                )
                for name in ("nctc-retrained", "nctc-thesis-retrained", "nctc-thesis-scratch")
            ],
        ),
        (
            "FL, thesis law",
            lambda: run("fl-thesis", FeedbackLinearization(plant, feedforward=False)),
        ),
        ("NFL training", lambda: nfl_structured("nfl", "nfl")),
        ("NFL training (literal reading)", nfl_literal),
        (
            "NFL, thesis outer loop",
            lambda: run("nfl", NeuroFeedbackLinearization(models["nfl"], feedforward=False)),
        ),
        (
            "NFL, literal reading",
            lambda: run(
                "nfl-literal",
                LiteralNeuroFeedbackLinearization(models["nfl-literal"]),
                mujoco=False,
            ),
        ),
        (
            "NFL training (thesis recipe)",
            lambda: thesis_network("nfl-thesis", "nfl-backward", reading="acceleration"),
        ),
        (
            "NFL training (thesis recipe, literal reading)",
            lambda: thesis_network("nfl-literal-thesis", "nfl-backward", reading="pd-output"),
        ),
        (
            "NFL training (thesis recipe with biases)",
            lambda: thesis_network(
                "nfl-thesis-biases",
                "nfl-backward",
                recipe=THESIS_RECIPE_WITH_BIASES,
                reading="acceleration",
            ),
        ),
        (
            "NFL (thesis recipe), thesis outer loop",
            lambda: [
                run(name, LiteralNeuroFeedbackLinearization(models[name]), mujoco=False)
                for name in ("nfl-thesis", "nfl-literal-thesis", "nfl-thesis-biases")
            ],
        ),
        ("NFL retraining, changed plant", lambda: nfl_structured("nfl-retrained", "nfl-changed")),
        (
            "NFL fine-tuning (thesis recipe)",
            lambda: thesis_network(
                "nfl-thesis-retrained",
                "nfl-backward-changed",
                start_from="nfl-thesis",
                reading="acceleration",
            ),
        ),
        (
            "NFL, mass change",
            lambda: [
                run(
                    "nfl-mass-change",
                    NeuroFeedbackLinearization(models["nfl"]),
                    events=mass_change,
                ),
                run(
                    "nfl-retrained",
                    NeuroFeedbackLinearization(models["nfl-retrained"]),
                    events=mass_change,
                ),
                *(
                    run(
                        run_name,
                        LiteralNeuroFeedbackLinearization(models[model_name]),
                        mujoco=False,
                        events=mass_change,
                    )
                    for run_name, model_name in (
                        ("nfl-thesis-mass-change", "nfl-thesis"),
                        ("nfl-thesis-retrained", "nfl-thesis-retrained"),
                    )
                ),
            ],
        ),
    ]
    bar = tqdm(steps, desc="reproduce", unit="step", disable=not progress)
    for label, step in bar:
        bar.set_postfix_str(label)
        start = time.perf_counter()
        step()
        timings[label] = time.perf_counter() - start

    figures = _figures(runs, _nfl_points(data, seed, samples), figures_folder)
    rest = at_rest_error(plant, changed, [1.0, 1.0])
    rows = _rows(runs, mujoco_runs, rest)
    reproduction = Reproduction(
        rows,
        runs,
        figures,
        timings,
        folder,
        settings={
            "quick": quick,
            "seed": seed,
            "training_samples": samples,
            "default_recipe": {
                "nctc_lm_iterations": iterations,
                "nfl_lm_iterations": nfl_iterations,
            },
            "thesis_recipe": {**THESIS_RECIPE.to_dict(), "max_epochs": epochs},
            "thesis_recipe_with_biases": {
                **THESIS_RECIPE_WITH_BIASES.to_dict(),
                "max_epochs": epochs
                * THESIS_RECIPE_WITH_BIASES.max_epochs
                // THESIS_RECIPE.max_epochs,
            },
            "networks_from_cache": cache_hits,
            "diverged_runs": diverged,
            "at_rest_error_ctc_mass_change": rest.tolist(),
        },
        mujoco_runs=mujoco_runs,
    )
    if animation:
        ctc = runs["ctc-mass-change"]
        export_html(
            plant, ctc.time, ctc.q, folder / "animation.html", ctc.y_desired, trace_frame="tip"
        )
    (folder / "table.md").write_text(reproduction.markdown() + "\n")
    (folder / "table.json").write_text(json_text([asdict(r) for r in rows], indent=2) + "\n")
    write_report(
        reproduction, folder / "report.html", animation="animation.html" if animation else None
    )
    return reproduction


def _nfl_points(data: Callable[[str], Any], seed: int, samples: int) -> dict[str, Any]:
    """The NFL data's (time, q) for Fig. 5.13-5.14, cached like the networks."""
    return cached_arrays(
        {"what": "nfl training points", "seed": seed, "samples": samples},
        lambda: {"time": data("nfl").time, "q": data("nfl").q},
    )


#: (key, quantity, thesis, unit, measurement, run, joint, why-key)
_SPEC: list[tuple[str, str, float | None, str, str, str, int, str]] = [
    (
        "ctc-max-1",
        "CTC nominal, max error link 1 (Fig. 5.1)",
        1e-5,
        "rad",
        "max_error",
        "ctc",
        0,
        "ctc",
    ),
    (
        "ctc-max-2",
        "CTC nominal, max error link 2 (Fig. 5.2)",
        1e-5,
        "rad",
        "max_error",
        "ctc",
        1,
        "ctc",
    ),
    (
        "ctc-rms-1",
        "CTC nominal, error 'in the range of 1e-6' link 1 (§5.1)",
        1e-6,
        "rad",
        "rms_error",
        "ctc",
        0,
        "ctc",
    ),
    (
        "ctc-rms-2",
        "CTC nominal, error 'in the range of 1e-6' link 2 (§5.1)",
        1e-6,
        "rad",
        "rms_error",
        "ctc",
        1,
        "ctc",
    ),
    (
        "nctc-max-1",
        "NCTC nominal, max error link 1 (Fig. 5.1)",
        4.5e-3,
        "rad",
        "max_error",
        "nctc",
        0,
        "nctc",
    ),
    (
        "nctc-max-2",
        "NCTC nominal, max error link 2 (Fig. 5.2)",
        4.5e-3,
        "rad",
        "max_error",
        "nctc",
        1,
        "nctc",
    ),
    (
        "nctc-rms-1",
        "NCTC nominal, error 'in the range of 1e-3' link 1 (§5.1)",
        1e-3,
        "rad",
        "rms_error",
        "nctc",
        0,
        "nctc",
    ),
    (
        "nctc-rms-2",
        "NCTC nominal, error 'in the range of 1e-3' link 2 (§5.1)",
        1e-3,
        "rad",
        "rms_error",
        "nctc",
        1,
        "nctc",
    ),
    (
        "nctcb-max-1",
        "NCTC nominal, thesis recipe + biases, 300 epochs, max error link 1 (Fig. 5.1)",
        4.5e-3,
        "rad",
        "max_error",
        "nctc-thesis-biases",
        0,
        "nctc",
    ),
    (
        "nctcb-max-2",
        "NCTC nominal, thesis recipe + biases, 300 epochs, max error link 2 (Fig. 5.2)",
        4.5e-3,
        "rad",
        "max_error",
        "nctc-thesis-biases",
        1,
        "nctc",
    ),
    (
        "ctcm-peak-1",
        "CTC mass change, peak error link 1 within the motion (Fig. 5.5)",
        0.027,
        "rad",
        "peak_within_motion",
        "ctc-mass-change",
        0,
        "peak",
    ),
    (
        "ctcm-peakt-1",
        "CTC mass change, time of link 1 peak (Fig. 5.5)",
        0.6,
        "s",
        "peak_within_motion_time",
        "ctc-mass-change",
        0,
        "peak",
    ),
    (
        "ctcm-dip-1",
        "CTC mass change, dip after the peak link 1 (Fig. 5.5)",
        0.005,
        "rad",
        "dip_after_peak",
        "ctc-mass-change",
        0,
        "dip",
    ),
    (
        "ctcm-final-1",
        "CTC mass change, final error link 1 (Fig. 5.5)",
        0.01,
        "rad",
        "final_error",
        "ctc-mass-change",
        0,
        "rest",
    ),
    (
        "ctcm-peak-2",
        "CTC mass change, peak error link 2 within the motion (Fig. 5.6)",
        0.09,
        "rad",
        "peak_within_motion",
        "ctc-mass-change",
        1,
        "peak",
    ),
    (
        "ctcm-peakt-2",
        "CTC mass change, time of link 2 peak (Fig. 5.6)",
        0.6,
        "s",
        "peak_within_motion_time",
        "ctc-mass-change",
        1,
        "peak",
    ),
    (
        "ctcm-final-2",
        "CTC mass change, final error link 2 (Fig. 5.6)",
        0.065,
        "rad",
        "final_error",
        "ctc-mass-change",
        1,
        "rest",
    ),
    (
        "nctcr-max-1",
        "NCTC retrained, max error link 1 (Fig. 5.8)",
        0.005,
        "rad",
        "max_error",
        "nctc-retrained",
        0,
        "retrained",
    ),
    (
        "nctcr-maxt-1",
        "NCTC retrained, time of link 1 max 'at the end of two seconds' (Fig. 5.8)",
        2.0,
        "s",
        "peak_time",
        "nctc-retrained",
        0,
        "retrained",
    ),
    (
        "nctcr-final-2",
        "NCTC retrained, final error link 2 (Fig. 5.9)",
        0.045,
        "rad",
        "final_error",
        "nctc-retrained",
        1,
        "retrained",
    ),
    (
        "fl-max-1",
        "FL thesis law, max error link 1 (Fig. 5.10)",
        0.015,
        "rad",
        "max_error",
        "fl-thesis",
        0,
        "",
    ),
    (
        "fl-max-2",
        "FL thesis law, max error link 2 (Fig. 5.10)",
        0.015,
        "rad",
        "max_error",
        "fl-thesis",
        1,
        "",
    ),
    (
        "fl-cross-1",
        "FL thesis law, time link 1 meets the reference (Fig. 5.11)",
        1.25,
        "s",
        "crossing_time",
        "fl-thesis",
        0,
        "crossing",
    ),
    (
        "fl-cross-2",
        "FL thesis law, time link 2 meets the reference (Fig. 5.12)",
        1.20,
        "s",
        "crossing_time",
        "fl-thesis",
        1,
        "crossing",
    ),
    (
        "nfl-peak-1",
        "NFL, peak error link 1 (Fig. 5.15)",
        0.008,
        "rad",
        "max_error",
        "nfl",
        0,
        "nfl",
    ),
    (
        "nfl-peak-2",
        "NFL, peak error link 2 (Fig. 5.15)",
        0.027,
        "rad",
        "max_error",
        "nfl",
        1,
        "nfl",
    ),
    (
        "nfl-low-1",
        "NFL, link 1 error range, low end (Fig. 5.15)",
        -0.008,
        "rad",
        "error_low",
        "nfl",
        0,
        "nfl-range",
    ),
    (
        "nfl-high-1",
        "NFL, link 1 error range, high end (Fig. 5.15)",
        -0.005,
        "rad",
        "error_high",
        "nfl",
        0,
        "nfl-range",
    ),
    (
        "nflb-peak-1",
        "NFL, thesis recipe + biases, 300 epochs, peak error link 1 (Fig. 5.15)",
        0.008,
        "rad",
        "max_error",
        "nfl-thesis-biases",
        0,
        "nfl",
    ),
    (
        "nflb-peak-2",
        "NFL, thesis recipe + biases, 300 epochs, peak error link 2 (Fig. 5.15)",
        0.027,
        "rad",
        "max_error",
        "nfl-thesis-biases",
        1,
        "nfl",
    ),
    (
        "nfll-peak-1",
        "NFL, literal reading (v = the PD output), peak error link 1 (Fig. 5.15)",
        0.008,
        "rad",
        "max_error",
        "nfl-literal",
        0,
        "nfl-literal",
    ),
    (
        "nfll-peak-2",
        "NFL, literal reading (v = the PD output), peak error link 2 (Fig. 5.15)",
        0.027,
        "rad",
        "max_error",
        "nfl-literal",
        1,
        "nfl-literal",
    ),
    (
        "nflm-1",
        "NFL under the mass change, nominal network, max error link 1 (§5.4)",
        None,
        "rad",
        "max_error",
        "nfl-mass-change",
        0,
        "",
    ),
    (
        "nflm-2",
        "NFL under the mass change, nominal network, max error link 2 (§5.4)",
        None,
        "rad",
        "max_error",
        "nfl-mass-change",
        1,
        "",
    ),
    (
        "nflr-1",
        "NFL under the mass change, retrained, max error link 1 (§5.4)",
        None,
        "rad",
        "max_error",
        "nfl-retrained",
        0,
        "",
    ),
    (
        "nflr-2",
        "NFL under the mass change, retrained, max error link 2 (§5.4)",
        None,
        "rad",
        "max_error",
        "nfl-retrained",
        1,
        "",
    ),
    (
        "nctcs-max-1",
        "NCTC retrained from scratch (not fine-tuned), max error link 1 (Fig. 5.8)",
        0.005,
        "rad",
        "max_error",
        "nctc-thesis-scratch",
        0,
        "retrained",
    ),
    (
        "nctcs-max-2",
        "NCTC retrained from scratch (not fine-tuned), max error link 2 (Fig. 5.9)",
        None,
        "rad",
        "max_error",
        "nctc-thesis-scratch",
        1,
        "",
    ),
]

#: Thesis-recipe runs standing in for the default runs (same study, other networks).
_THESIS_RUN = {
    "nctc": "nctc-thesis",
    "nctc-retrained": "nctc-thesis-retrained",
    "nfl": "nfl-thesis",
    "nfl-literal": "nfl-literal-thesis",
    "nfl-mass-change": "nfl-thesis-mass-change",
    "nfl-retrained": "nfl-thesis-retrained",
}


def _why(key: str, rest: Any) -> str:
    ratio = rest[0] / rest[1]
    notes = {
        "ctc": "CTC with a 1 ms zero-order hold has an O(dt) error set by the sampling "
        "(halving dt halves it; evaluated continuously it is ~1e-12 rad): the thesis's "
        "'on the order of 1e-5' / 'range of 1e-6' are orders of magnitude read off a figure.",
        "nctc": "Library default: Levenberg–Marquardt, a linear output layer and biases fit "
        "the torques to ~1e-2 N m and beat the thesis by an order of magnitude (seed 0; over "
        "seeds 0-7 by 2.8 times at least, 8-13 at the median: README). Thesis recipe: "
        "without biases (eq. 3.6-3.7 have none) every layer is odd, z(−x) = −z(x), so the "
        "network must give the middle of the torque range at the middle of the input box; "
        "the fit stalls at 13.5 / 8.8 N m RMS after 100 epochs, and the inertia it learns "
        "(∂τ̂/∂q̈; the loop gain M⁻¹ ∂τ̂/∂q̈ is 1 for a perfect model) has an eigenvalue of "
        "−9.5 at q = (0.2, 0.2): the loop is locally unstable in one direction. With biases "
        "and 300 epochs (THESIS_RECIPE_WITH_BIASES, its own rows) link 1 comes within the "
        "thesis's 4.5e-3 rad, link 2 not: the tracking error is not monotone in the fit "
        "(the loop needs the learned inertia, which the torque error does not control). "
        "That is seed 0; over seeds 0-7 (thesis_recipe_seeds: same data, each seed drawing "
        "initial weights and pattern order) the median is 6.8e-3 / 1.1e-2 rad, the best "
        "(seed 7) 2.8e-3 / 5.4e-3: 0 of 8 seeds within 4.5e-3 on both links. "
        "The smallest named change that gets there is the trainer and the data's pairing: "
        "the same bipolar 10-5-1 network with biases trained by Levenberg–Marquardt on "
        "interval-centred differences, 1.35e-3 / 2.49e-3 rad (seed 0; seeds 1, 2: "
        "1.75e-3 / 3.17e-3, 1.40e-3 / 2.41e-3). LM on the backward differences alone: "
        "3.2e-3 / 5.5e-3 (seed 0), within on seeds 1 and 2.",
        "peak": "Our link-1 error peaks within the motion and then changes sign on the way "
        "to its at-rest value, so 'peak' and 'final' are different events here; the thesis's "
        "times and heights are read off its figure.",
        "dip": "Our link-1 error passes through zero between the peak and the end (it changes "
        "sign), so its dip is ~0, not 0.005.",
        "rest": "At rest CTC with the nominal model settles to e = M̂⁻¹ΔG / K_p "
        f"(at_rest_error): ({rest[0]:.4f}, {rest[1]:.4f}) rad at q = (1, 1), a link-1/link-2 "
        f"ratio of {ratio:.2f} (link 2 / link 1 = {1 / ratio:.2f}), fixed by M̂⁻¹ΔG under equal "
        "gains whatever the trajectory. The thesis's 0.01 / 0.065 (ratio ±0.15) would need "
        "ΔG = K_p M̂ e = (76, 53) or (−43, −35) N m, not the (4.3, 12.2) N m this mass change "
        "makes: with link 2 at 0.065 rad, link 1 should settle near 0.03 rad. Ours at 2.0 s "
        "is still approaching these values.",
        "retrained": "Library default: retrained from scratch by LM on the changed plant's "
        "data, ~1e-4 rad. Thesis recipe, the thesis's reading (the nominal network fine-tuned "
        "on the changed plant's data, 100 more epochs): it fits those data better than the "
        "nominal network fitted its own (5.4 / 4.4 N m RMS; 2.6 / 1.2 N m at most on the "
        "quintic itself), but the inertia it learns is wrong off the data, the loop gain "
        "M⁻¹ ∂τ̂/∂q̈ has an eigenvalue of −0.7 at q = (0.9, 0.9), and the loop diverges. From "
        "scratch (4.1 / 2.8 N m RMS, eigenvalues ≥ −0.05 at the same states) it holds, at "
        "0.022 / 0.085 rad: the bias-free network fits torques, not their derivative in q̈.",
        "crossing": "The thesis law lacks q̈_d: ë + K_D ė + K_p e = q̈_d, so e follows q̈_d "
        "filtered by the critically damped loop and crosses zero shortly after q̈_d does "
        "(t = 1 s for this quintic).",
        "nfl": "Library default, the structured NFL (τ = α̂ + β̂ v, v the realised "
        "acceleration): it linearises the arm as well as the model does, so with the "
        "thesis's outer loop (no q̈_d) it sits on the FL law's floor (0.013 rad on both "
        "links, the FL rows). Thesis recipe, the thesis's own network (§4.5: a black box "
        "(q, q̇, v) → τ; two bipolar 10-5-1 sub-networks of all six inputs, no biases, "
        "pattern back-propagation on backward differences, v the realised acceleration): "
        "without biases every layer is odd, the fit stalls at 18 / 10 N m RMS (the noisy-sine "
        "torques span ±350 / ±200 N m), and the error is 3.0x / 5.6x the floor (0.039 / "
        "0.075 rad, 100 epochs; its link-1 error never changes sign, a lag). With biases and "
        "300 epochs (its own rows; 2.4 / 1.4 N m RMS) 0.016 / 0.029 rad: link 1 near the "
        "floor, link 2 on the thesis's 0.027. The thesis's link-1 0.008 lies below the "
        "floor that its own outer loop leaves an exact linearisation (its FL gives 0.015): "
        "a network gets under it only through a modelling error that happens to lead the "
        "reference.",
        "nfl-literal": "The literal reading (§4.5: 'the output of the PD controller v is "
        "taken to be equal to the torque value'): every training pattern has τ = v, so "
        "either recipe learns the identity in v (the thesis recipe's bias-free network can: "
        "τ = v is odd in the scaled units), and the controller is the PD loop τ = K_D ė + "
        "K_p e without gravity compensation: plain PD's 1.467 / 0.747 rad (library recipe "
        "to 1e-7 rad; thesis recipe 1.461 / 0.757). The links sag by tenths of a radian; "
        "the thesis's 0.008 / 0.027 cannot come from τ = v data.",
        "nfl-range": "Library default: our link-1 NFL error follows q̈_d / K_p and changes "
        "sign (its range straddles zero). Thesis recipe: its error stays on one side, "
        "0 … 0.039 rad (a lag). The thesis's stays between −0.008 and −0.005, an offset "
        "neither network has.",
    }
    return notes.get(key, "")


def _finite(value: float | None) -> float | None:
    return None if value is None or not np.isfinite(value) else float(value)


def _rows(runs: dict[str, Results], mujoco_runs: dict[str, Results], rest: Any) -> list[Row]:
    rows = []
    for _, quantity, thesis, unit, name, run, joint, why_key in _SPEC:
        function = measure.MEASUREMENTS[name]
        thesis_only = run.startswith(("nctc-thesis", "nfl-thesis"))  # thesis recipe only
        default_run = run if run in runs and not thesis_only else None
        thesis_run = _THESIS_RUN.get(run, run)
        ours: float | None = function(runs[run], joint) if run in runs else None
        thesis_recipe = function(runs[thesis_run], joint) if thesis_run in runs else None
        if thesis_only:
            ours, thesis_recipe = None, function(runs[run], joint) if run in runs else None
        mujoco = (
            function(mujoco_runs[run], joint)
            if default_run is not None and run in mujoco_runs
            else None
        )
        ours, thesis_recipe, mujoco = (_finite(v) for v in (ours, thesis_recipe, mujoco))
        values = [v for v in (ours, thesis_recipe) if v is not None]
        differs = thesis is not None and any(abs(v - thesis) > 0.2 * abs(thesis) for v in values)
        rows.append(
            Row(
                quantity,
                thesis,
                ours,
                unit,
                mujoco=mujoco,
                thesis_recipe=thesis_recipe,
                # the thesis recipe's run after the slash where it is another network's
                measurement=f"{name}({run}{'' if thesis_run == run else ' / ' + thesis_run}, "
                f"link {joint + 1})",
                why=_why(why_key, rest) if differs else "",
            )
        )
    return rows


def _figures(runs: dict[str, Results], nfl_data: Any, folder: Path) -> dict[str, Path]:
    def save(key: str, figure: Figure) -> None:
        path = folder / f"fig_{key.replace('.', '_').replace('-', '_to_')}.png"
        figure.savefig(path, dpi=110)
        figures[key] = path

    figures: dict[str, Path] = {}

    def present(
        names: list[str], labels: list[str], panels: list[Quantity]
    ) -> tuple[list[Results], list[Quantity], list[str]]:
        """The runs that exist (a diverged thesis-recipe run has none), panels, labels."""
        kept = [(runs[n], label) for n, label in zip(names, labels, strict=True) if n in runs]
        return [r for r, _ in kept], panels, [label for _, label in kept]

    save(
        "5.1-5.2",
        plot_comparison(
            *present(
                ["ctc", "nctc", "nctc-thesis"],
                ["CTC", "NCTC (library default)", "NCTC (thesis recipe)"],
                ["error"],
            ),
            title="Position error, CTC and NCTC, nominal plant (thesis Fig. 5.1-5.2)",
        ),
    )
    save(
        "5.3",
        plot_comparison(
            [runs["ctc"], runs["nctc"]],
            ["position"],
            ["CTC", "NCTC"],
            title="Positions, CTC and NCTC (thesis Fig. 5.3)",
        ),
    )
    save(
        "5.4-5.6",
        plot_comparison(
            [runs["ctc-mass-change"]],
            ["position", "error"],
            ["CTC, nominal model"],
            title="CTC after the mass change m = [2.5, 1] kg (thesis Fig. 5.4-5.6)",
        ),
    )
    save(
        "5.7-5.9",
        plot_comparison(
            *present(
                [
                    "nctc-retrained",
                    "nctc-thesis-retrained",
                    "nctc-thesis-scratch",
                    "ctc-mass-change",
                ],
                [
                    "NCTC retrained (default, scratch)",
                    "NCTC fine-tuned (thesis recipe)",
                    "NCTC from scratch (thesis recipe)",
                    "CTC, nominal model",
                ],
                ["position", "error"],
            ),
            title="NCTC retrained on the changed plant (thesis Fig. 5.7-5.9)",
        ),
    )
    save(
        "5.10-5.12",
        plot_comparison(
            [runs["fl-thesis"]],
            ["error", "position"],
            ["FL, K_D ė + K_p e"],
            title="Feedback-linearized law of the thesis (Fig. 5.10-5.12)",
        ),
    )
    save("5.13-5.14", _training_points(nfl_data))
    save(
        "4.5-literal",
        plot_comparison(
            *present(
                ["nfl-literal", "nfl-literal-thesis", "nfl-thesis", "nfl"],
                [
                    "NFL, literal (q, q̇, v = PD output) → τ, library training",
                    "NFL, literal, thesis recipe",
                    "NFL, (q, q̇, v = q̈) → τ, thesis recipe",
                    "NFL, structured α̂ + β̂ v, library default",
                ],
                ["error"],
            ),
            title="NFL as the thesis states it (§4.5) beside the structured reading",
        ),
    )
    save(
        "5.15-5.19",
        plot_comparison(
            *present(
                ["nfl", "nfl-thesis", "nfl-thesis-biases", "fl-thesis"],
                [
                    "NFL (library default)",
                    "NFL (thesis recipe)",
                    "NFL (thesis recipe + biases)",
                    "FL (model)",
                ],
                ["error", "position", "velocity"],
            ),
            title="Neuro feedback linearization (thesis Fig. 5.15-5.19)",
        ),
    )
    return figures


def _training_points(data: Any) -> Figure:
    figure = Figure(figsize=(8.4, 3.0), layout="constrained")
    axes = figure.subplots(1, data["q"].shape[1], squeeze=False)[0]
    for joint, axis in enumerate(axes):
        axis.plot(data["time"], data["q"][:, joint], ".", markersize=1.5)
        axis.set_title(f"link {joint + 1}: measured positions used for NFL training")
        axis.set_xlabel("time [s]")
        axis.set_ylabel("q [rad]")
        axis.grid(True, alpha=0.3)
    figure.suptitle("NFL training data (thesis Fig. 5.13-5.14)")
    return figure


#: Sample counts of :func:`retraining_curve` by default.
RETRAINING_SAMPLES = (500, 1000, 2000, 5000, 10_000)


def retraining_curve(
    samples: Sequence[int] = RETRAINING_SAMPLES,
    *,
    seed: int = 0,
    iterations: int = 100,
    progress: bool = False,
) -> dict[str, list[float]]:
    """NCTC after the mass change: fine-tuning the nominal network vs training from scratch.

    For each sample count ``n``: ``n`` samples of NCTC data measured on the changed arm
    (m = [2.5, 1] kg; :func:`~fbl_pin.learning.nctc_data`, seed ``seed + 1``), then

    - *fine-tuned* (the thesis's "after training on new mass change data", §5.1): the
      nominal network (library recipe, seed ``seed``, 10,000 nominal samples) keeps its
      weights and scalers and Levenberg–Marquardt continues on the new data;
    - *from scratch*: a new network of the same seed trained on the new data alone;

    each for ``iterations`` LM iterations, evaluated on the thesis's quintic with the
    plant changed at t = 0 (the max over both links of ``max_t |e|``). Networks are cached
    (:mod:`fbl_pin.learning.network_cache`).

    Returns
    -------
    dict
        ``{"samples": [...], "fine_tuned": [...], "scratch": [...]}``, errors in rad.
    """
    plant = load_robot("two_link")
    changed = plant.with_masses(THESIS_CHANGED_MASSES)
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    events = [MassChange(0.0, THESIS_CHANGED_MASSES)]

    def describe(kind: str, n: int) -> dict[str, Any]:
        return {
            "role": "nctc",
            "recipe": "default",
            "study": "retraining-curve",
            "kind": kind,
            "seed": seed,
            "samples": n,
            "iterations": iterations,
        }

    nominal, _ = cached_network(
        describe("nominal", THESIS_SAMPLES),
        lambda: train_nctc(plant, seed=seed, samples=THESIS_SAMPLES, iterations=iterations)[0],
        robot=plant.name,
        role="nctc",
    )
    curve: dict[str, list[float]] = {"samples": [], "fine_tuned": [], "scratch": []}
    for n in tqdm(list(samples), desc="retraining curve", disable=not progress):
        measured: dict[str, Any] = {}

        def new_data(n: int = n, measured: dict[str, Any] = measured) -> Any:
            if "data" not in measured:
                measured["data"] = nctc_data(changed, seed=seed + 1, samples=n)
            return measured["data"]

        def fine_tune() -> Any:
            return train_nctc(
                changed, seed=seed, data=new_data(), iterations=iterations, start_from=nominal
            )[0]

        tuned, _ = cached_network(
            describe("fine-tuned", n), fine_tune, robot=plant.name, role="nctc"
        )
        scratch, _ = cached_network(
            describe("scratch", n),
            lambda: train_nctc(changed, seed=seed, data=new_data(), iterations=iterations)[0],
            robot=plant.name,
            role="nctc",
        )
        curve["samples"].append(float(n))
        for key, model in (("fine_tuned", tuned), ("scratch", scratch)):
            run = simulate(plant, NeuralComputedTorque(model), quintic, events=events)
            curve[key].append(float(max(run.metrics.max_abs_error)))
    return curve


#: Seeds of :func:`thesis_recipe_seeds` by default.
SEED_STUDY_SEEDS = tuple(range(8))
#: Trainers of :func:`thesis_recipe_seeds`: the thesis's pattern back-propagation, or
#: Levenberg–Marquardt on the same network (the smallest named change).
SeedStudyTrainer = Literal["pattern-backprop", "lm"]
#: LM iterations of the ``trainer="lm"`` variant (the library default's budget).
SEED_STUDY_LM_ITERATIONS = 500


def thesis_recipe_seeds(
    seeds: Sequence[int] = SEED_STUDY_SEEDS,
    *,
    recipe: ThesisRecipe = THESIS_RECIPE_WITH_BIASES,
    trainer: SeedStudyTrainer = "pattern-backprop",
    differences: Differences | None = None,
    samples: int = THESIS_SAMPLES,
    progress: bool = False,
) -> dict[str, list[float]]:
    """NCTC nominal max error of the thesis network over seeds: the spread behind one run.

    The data are fixed: :func:`~fbl_pin.learning.nctc_data` on the nominal two-link arm,
    seed 0, ``samples`` samples, backward differences (the thesis's, §3.5). Each seed ``s``
    draws the initial weights (:func:`~fbl_pin.learning.recipes.thesis_model`) and the
    pattern order of every epoch. ``trainer="pattern-backprop"`` is the thesis's training
    (``recipe``'s η, goal and epochs); ``trainer="lm"`` trains the *same* 10-5-1 network,
    bipolar output and biases included, by Levenberg–Marquardt
    (:func:`~fbl_pin.neural.train_levenberg_marquardt`, :data:`SEED_STUDY_LM_ITERATIONS`
    iterations; the seed also draws its validation split). ``differences`` replaces the
    recipe's backward differences (``"interval"``: the library's interval-centred ones,
    :func:`~fbl_pin.learning.collect_plant_data`). Each network is evaluated on the
    thesis's quintic (both joints 0 → 1 rad in 2 s) and cached
    (:mod:`fbl_pin.learning.network_cache`); seed 0 with pattern back-propagation is the
    entry ``fbl-pin reproduce`` trains.

    Returns
    -------
    dict
        ``{"seed": [...], "link1": [...], "link2": [...]}``: each seed's ``max_t |e_i|``
        [rad] (``inf`` where the closed loop diverged).
    """
    plant = load_robot("two_link")
    quintic = Quintic([0.0, 0.0], [1.0, 1.0], 2.0)
    measured: dict[str, Any] = {}
    differences = recipe.differences if differences is None else differences

    def data() -> Any:
        if "data" not in measured:
            measured["data"] = nctc_data(plant, seed=0, samples=samples, differences=differences)
        return measured["data"]

    table: dict[str, list[float]] = {"seed": [], "link1": [], "link2": []}
    for seed in tqdm(list(seeds), desc=f"thesis network, {trainer}", disable=not progress):

        def train(seed: int = seed) -> Any:
            model = thesis_model(plant.nq, seed, recipe)
            if trainer == "lm":
                train_levenberg_marquardt(
                    model,
                    data().nctc_features(),
                    data().tau,
                    max_iterations=SEED_STUDY_LM_ITERATIONS,
                    seed=seed,
                    progress=False,
                )
            else:
                train_thesis_nctc(model, data(), seed=seed, recipe=recipe)
            return model

        description: dict[str, Any] = {
            "role": "nctc",
            "recipe": "thesis",
            "seed": seed,
            "data": "nctc-backward" if differences == "backward" else f"nctc-{differences}",
            "robot": plant.name,
            "masses": plant.masses.tolist(),
            "samples": samples,
            "epochs": recipe.max_epochs,
            "recipe_settings": recipe.to_dict(),
            "fine_tuned_from": None,
        }
        if seed != 0:  # seed 0's data are the reproduction's; other seeds keep them
            description["data_seed"] = 0
        if trainer == "lm":
            description["trainer"] = {"lm_iterations": SEED_STUDY_LM_ITERATIONS}
        model, _ = cached_network(description, train, robot=plant.name, role="nctc")
        try:
            errors = simulate(plant, NeuralComputedTorque(model), quintic).metrics.max_abs_error
        except SimulationDiverged:
            errors = [float("inf"), float("inf")]
        table["seed"].append(float(seed))
        table["link1"].append(float(errors[0]))
        table["link2"].append(float(errors[1]))
    return table
