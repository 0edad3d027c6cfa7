"""Monte Carlo robustness: tracking under mass errors of the plant, for every controller.

The controllers keep their nominal model (or the network trained on the nominal plant)
while the plant's body masses are off by a relative error δ_i on each link, drawn
uniformly in [−δ_max, δ_max] (the thesis cites tracking under parametric errors up to
50 %), optionally with velocity measurement noise. Every run is the thesis's 2 s quintic at
1 ms with zero-order hold, through the compiled closed loop
(:func:`fbl_pin.sim.compiled_closed_loop`; the Python loop for a law without CasADi form).

The study is two sweeps (:func:`robustness_sweeps`): ``runs`` random draws of the mass
errors (the ranking), and a (δ1, δ2) grid of them (the heatmaps). They run on a sweep
executor -- the thread pool of this process by default (zero set-up; the C call releases
the GIL), or Dask worker processes or a cluster (:class:`~.executors.DaskExecutor`) -- into
Parquet datasets, and the summary (:class:`~.sweep_ranking.Robustness`) is read from them.
Run ``i``'s mass errors and noise seed come from ``numpy.random.default_rng([seed, i])``:
they depend on the seed and the run only, not on the executor, the worker count or the
chunk size.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._validation import check_positive
from ..controllers import Controller, get_law, law_names, make_controller
from ..exceptions import InvalidArgument, InvalidRobot, RobotNotFound
from ..gains import DEFAULT_NATURAL_FREQUENCY
from ..neural import AffineNeuralModel, NeuralModel
from ..robot import Robot, load_robot
from ..symbolic import dynamic_parameters
from ..trajectory import Quintic, Trajectory
from .executors import ThreadExecutor
from .sweep import Executor, run_sweep
from .sweep_ranking import Robustness, robustness_summary
from .sweep_spec import NetworkFile, Sweep, TrajectorySpec
from .sweep_training import network_bytes, weights_digest

#: Laws the study can run: the joint-space laws (the study's reference is a joint quintic).
SWEEPABLE_LAWS: tuple[str, ...] = tuple(law_names(task_space=False))

#: Sub-folders of a study's output folder holding its two datasets.
RUNS_DATASET, GRID_DATASET = "runs", "grid"

__all__ = [
    "GRID_DATASET",
    "RUNS_DATASET",
    "SWEEPABLE_LAWS",
    "Robustness",
    "mass_error_sweep",
    "robustness_sweeps",
]


def robustness_sweeps(
    robot: str,
    controllers: tuple[str, ...],
    *,
    runs: int = 1000,
    max_relative_error: float = 0.5,
    velocity_noise: float = 0.0,
    grid_points: int = 11,
    trajectory: TrajectorySpec | None = None,
    dt: float = 1e-3,
    seed: int = 0,
    networks: tuple[NetworkFile, ...] = (),
    n_joints: int = 2,
) -> tuple[Sweep, Sweep | None]:
    """The robustness study as two sweeps: random mass errors, and the (δ1, δ2) grid.

    Parameters
    ----------
    robot : str
        Robot name or URDF path.
    controllers : tuple of str
        Laws (:data:`SWEEPABLE_LAWS`), each at its default gains (ω_n = 10 rad/s).
    runs, max_relative_error, velocity_noise, grid_points, dt, seed
        As :func:`mass_error_sweep`.
    trajectory : TrajectorySpec, optional
        The reference; the thesis's quintic (0 → 1 rad in 2 s) by default.
    networks : tuple of NetworkFile
        The networks of the neural laws.
    n_joints : int
        Joints of the robot (no grid below two).

    Returns
    -------
    runs : Sweep
        ``runs`` random draws, δ_i uniform in [−δ_max, δ_max].
    grid : Sweep or None
        One run per cell of ``linspace(−δ_max, δ_max, grid_points)`` for links 1 and 2
        (the other links keep their mass); ``None`` without a grid.
    """
    random = Sweep(
        controllers=tuple(controllers),
        robots=(robot,),
        natural_frequency=(DEFAULT_NATURAL_FREQUENCY,),
        velocity_noise=(velocity_noise,),
        mass_error=max_relative_error,
        runs=runs,
        seed=seed,
        dt=dt,
        trajectory=trajectory or TrajectorySpec(),
        networks=networks,
        max_links=max(n_joints, 2),
    )
    if grid_points <= 0 or n_joints < 2:
        return random, None
    axis = np.linspace(-max_relative_error, max_relative_error, grid_points)
    grid = dataclasses.replace(
        random, mass_error=0.0, mass_grid=tuple(float(v) for v in axis), runs=1
    )
    return random, grid


def mass_error_sweep(
    plant: Robot,
    controllers: Mapping[str, Controller],
    *,
    runs: int = 1000,
    max_relative_error: float = 0.5,
    velocity_noise: float = 0.0,
    grid_points: int = 11,
    trajectory: Trajectory | None = None,
    dt: float = 1e-3,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    executor: Executor | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    network_files: Mapping[str, str | Path] | None = None,
) -> Robustness:
    """Run every controller on plants with random mass errors, and on a grid of them.

    Parameters
    ----------
    plant : Robot
        The nominal arm, as :func:`~fbl_pin.load_robot` loads it (every worker reloads it
        by name); each run's plant is ``plant.with_mass_scale(1 + δ)``.
    controllers : mapping of str to Controller
        Registry name of each law (:data:`SWEEPABLE_LAWS`) to the law built on the
        nominal model with its default gains (``make_controller(name, plant,
        network=...)``); a neural law's network is shipped to the workers as the bytes of
        its file.
    runs : int
        Random runs per controller.
    max_relative_error : float
        δ_max: each link's mass error is uniform in [−δ_max, δ_max] (0.5 is ±50 %).
    velocity_noise : float
        Standard deviation of the velocity measurement noise [rad/s].
    grid_points : int
        Points per axis of the (δ1, δ2) heatmap grid (0 to skip it).
    trajectory : Quintic, optional
        Reference: a quintic with one start and one goal for every joint, from rest at
        t = 0; the thesis's quintic (0 → 1 rad in 2 s on every joint) by default.
    dt : float
        Sample time [s].
    seed : int
        Seed of the mass errors and of the noise: the same seed gives the same numbers.
    workers : int, optional
        Threads of the default executor; the number of cores by default.
    progress : bool
        Show a progress bar (runs per second).
    executor : ThreadExecutor or DaskExecutor, optional
        Where the runs go; a thread pool of ``workers`` threads by default.
    out : str or pathlib.Path, optional
        Folder of the two Parquet datasets (``runs/``, ``grid/``); a temporary folder,
        removed afterwards, by default.
    resume : bool
        Finish the study already in ``out`` (same spec) instead of refusing it.
    network_files : mapping of str to path, optional
        The file of each role's network (``"nctc"``, ``"nfl"``), checked to hold the
        controllers' network, whose bytes are shipped; without it the networks are
        written anew, and a new file's bytes (its creation time) make a new spec: give
        the files to resume a study of neural laws.

    Raises
    ------
    InvalidArgument
        For bad numbers, a controller that is not its registry law on ``plant`` at default
        gains, a robot that its name does not reload, or a trajectory that is not such a
        quintic.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InvalidArgument(f"runs must be a positive integer; got {runs!r}")
    if not controllers:
        raise InvalidArgument("controllers must name at least one controller")
    delta_max = check_positive("max_relative_error", max_relative_error)
    if delta_max >= 1.0:
        raise InvalidArgument(
            f"max_relative_error must be below 1 (no negative mass); got {delta_max}"
        )
    noise_std = check_positive("velocity_noise", velocity_noise, allow_zero=True)
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InvalidArgument(f"workers must be a positive integer; got {workers!r}")
    if isinstance(grid_points, bool) or not isinstance(grid_points, int) or grid_points < 0:
        raise InvalidArgument(f"grid_points must be a non-negative integer; got {grid_points!r}")
    robot_name = _reloadable_name(plant)
    networks = _check_controllers(plant, controllers, dt, network_files or {})
    reference = _trajectory_spec(trajectory, plant.nq)
    random, grid = robustness_sweeps(
        robot_name,
        tuple(controllers),
        runs=runs,
        max_relative_error=delta_max,
        velocity_noise=noise_std,
        grid_points=grid_points,
        trajectory=reference,
        dt=dt,
        seed=seed,
        networks=networks,
        n_joints=plant.nq,
    )
    settings = {
        "robot": plant.name,
        "runs": runs,
        "max_relative_error": delta_max,
        "velocity_noise": noise_std,
        "seed": seed,
        "dt": dt,
        "duration": reference.duration,
    }
    temporary = tempfile.TemporaryDirectory(prefix="fbl_pin-robustness-") if out is None else None
    folder = Path(temporary.name if temporary is not None else out)  # type: ignore[arg-type]
    try:
        threads: ThreadExecutor | None = None
        runner: Executor
        if executor is None:  # the zero-set-up default: threads of this process
            runner = threads = ThreadExecutor(workers)
        else:
            runner = executor
        try:
            for spec, name in ((random, RUNS_DATASET), (grid, GRID_DATASET)):
                if spec is not None:
                    run_sweep(
                        spec, folder / name, executor=runner, resume=resume, progress=progress
                    )
        finally:
            if threads is not None:
                threads.close()
        return robustness_summary(
            folder / RUNS_DATASET, None if grid is None else folder / GRID_DATASET, settings
        )
    finally:
        if temporary is not None:
            temporary.cleanup()


def _reloadable_name(plant: Robot) -> str:
    """The name or path that :func:`~fbl_pin.load_robot` turns back into ``plant``.

    Raises
    ------
    InvalidArgument
        If neither the robot's source nor its name reloads the same arm (an edited robot:
        save it as a URDF and load that).
    """
    if not isinstance(plant, Robot):
        raise InvalidArgument(f"plant must be a fbl_pin.Robot; got {type(plant).__name__}")
    params = dynamic_parameters(plant.model)
    for candidate in dict.fromkeys((str(plant.source), plant.name)):
        try:
            loaded = load_robot(candidate, geometry=False)
        except (RobotNotFound, InvalidRobot):
            continue
        if loaded.kinematic_signature() == plant.kinematic_signature() and np.array_equal(
            dynamic_parameters(loaded.model), params
        ):
            return candidate
    raise InvalidArgument(
        f"plant: robot {plant.name!r} is not what load_robot({str(plant.source)!r}) loads "
        "(edited inertias?); the study's workers rebuild the robot from its name: write "
        "the edited robot to a URDF file and load that"
    )


def _check_controllers(
    plant: Robot,
    controllers: Mapping[str, Controller],
    dt: float,
    files: Mapping[str, str | Path],
) -> tuple[NetworkFile, ...]:
    """The networks of the neural laws, after checking each controller is its law.

    Each controller must be what ``make_controller(name, plant, network=...)`` builds: the
    two give the same torque (to 1e-9 relative) at three seeded random states. A network
    file of ``files`` must hold the same weights as the controller's network.
    """
    networks: dict[str, NetworkFile] = {}
    rng = np.random.default_rng(0)
    n = plant.nq
    for name, controller in controllers.items():
        if name not in SWEEPABLE_LAWS:
            raise InvalidArgument(
                f"controllers: cannot sweep {name!r}; choose from {list(SWEEPABLE_LAWS)}"
            )
        role = get_law(name).network
        network = getattr(controller, "model", None) if role is not None else None
        rebuilt = make_controller(name, plant, network=network, dt=dt)
        if type(rebuilt) is not type(controller):
            raise InvalidArgument(
                f"controllers[{name!r}]: a {type(controller).__name__}, not the registry's "
                f"{name!r} law ({type(rebuilt).__name__})"
            )
        for _ in range(3):
            q, v, y, dy, ddy = (rng.uniform(-1.0, 1.0, n) for _ in range(5))
            expected = rebuilt.compute(q, v, y, dy, ddy)
            got = controller.compute(q, v, y, dy, ddy)
            if not np.allclose(got, expected, rtol=1e-9, atol=1e-9):
                raise InvalidArgument(
                    f"controllers[{name!r}]: not the registry's {name!r} law on the plant's "
                    "model at default gains (another model or other gains give other "
                    "torques); the study rebuilds each law by name in its workers"
                )
        controller.reset()
        if role is not None and role not in networks:
            if not isinstance(network, NeuralModel | AffineNeuralModel):
                raise InvalidArgument(f"controllers[{name!r}]: holds no trained network")
            data = network_bytes(network, plant.name, n)
            if role in files:
                shipped = NetworkFile.from_path(role, files[role])
                if weights_digest(shipped.data) != weights_digest(data):
                    raise InvalidArgument(
                        f"network_files[{role!r}]: {files[role]} does not hold the network "
                        f"of controllers[{name!r}] (other weights)"
                    )
                networks[role] = shipped
            else:
                networks[role] = NetworkFile(role, data, role)
    return tuple(networks.values())


def _trajectory_spec(trajectory: Trajectory | None, n: int) -> TrajectorySpec:
    if trajectory is None:
        return TrajectorySpec()
    if isinstance(trajectory, Quintic):
        start, goal = trajectory.start, trajectory.goal
        if start.shape == (n,) and np.all(start == start[0]) and np.all(goal == goal[0]):
            return TrajectorySpec(float(start[0]), float(goal[0]), float(trajectory.duration))
    raise InvalidArgument(
        "trajectory: the study's runs follow a quintic with one start and one goal for "
        f"every joint (Quintic(start * ones({n}), goal * ones({n}), duration)); got "
        f"{trajectory!r}"
    )
