"""Running a chunk of a sweep's runs: what a worker does, in any process.

:func:`run_chunk` receives only picklable data (the :class:`~.sweep_spec.Sweep` and a
range of run indices); each process builds its controllers and loads their compiled
closed loops from the on-disk cache (:func:`fbl_pin.sim.compiled_closed_loop`, keyed by
content) once, and keeps them for its later chunks. Nothing ctypes crosses the wire. A
neural law's network arrives as the bytes of its file (:class:`~.sweep_spec.NetworkFile`);
the process writes them once to a file named by their SHA-256 (:func:`network_path`) and
loads the network from there, through the same checked reader as any network file.

Laws without a CasADi form (``nctc-online``, which learns while it runs) have no compiled
loop: their runs go through the Python loop, :func:`fbl_pin.simulate`, on the same plant,
reference, gains and noise, with a fresh controller per run (it keeps state).
"""

from __future__ import annotations

import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..controllers import Controller, get_law, make_controller
from ..exceptions import SimulationDiverged
from ..gains import Gains
from ..robot import Robot, load_robot
from ..sim import CompiledClosedLoop, compiled_closed_loop, simulate
from ..sim.setup import nominal_setup, velocity_noise_draw
from ..symbolic import dynamic_parameters
from ..trajectory import Quintic, Trajectory
from .sweep_spec import NetworkFile, RunParameters, Sweep, TrajectorySpec


@dataclass
class _Prepared:
    """One (controller, robot) of a process: the loop and the run's fixed arrays."""

    robot: Robot
    controller: Controller
    loop: CompiledClosedLoop | None  # None: a law without CasADi form (Python loop)
    network: Path | None  # the network file of a neural law
    q0: NDArray[np.float64]
    v0: NDArray[np.float64]
    reference: Any  # sampled trajectory: position, velocity, acceleration
    samples: int
    dt: float
    params: NDArray[np.float64]  # the nominal plant's inertial parameters
    payloads: dict[float, NDArray[np.float64]]  # parameter change of each payload


_cache: dict[tuple[str, str, float, tuple[float, float, float], str], _Prepared] = {}
_cache_lock = threading.Lock()
_networks: dict[str, Path] = {}


def network_path(network: NetworkFile) -> Path:
    """The file of ``network`` in this process: its bytes, written once, named by SHA-256.

    The file lives in ``$TMPDIR/fbl_pin-networks/<sha256>.npz``; it is written under a
    temporary name and renamed, and rewritten if its bytes are not the network's.
    """
    digest = network.sha256
    with _cache_lock:
        found = _networks.get(digest)
    if found is not None and found.is_file():
        return found
    folder = Path(tempfile.gettempdir()) / "fbl_pin-networks"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{digest}.npz"
    if not path.is_file() or path.read_bytes() != network.data:
        temporary = folder / f".{digest}.{os.getpid()}.{threading.get_ident()}.tmp"
        try:
            temporary.write_bytes(network.data)
            os.replace(temporary, path)
        finally:
            temporary.unlink(missing_ok=True)
    with _cache_lock:
        _networks[digest] = path
    return path


def law_network(spec: Sweep, controller_name: str) -> Path | None:
    """The network file of ``controller_name`` in this process (``None`` for model laws)."""
    role = get_law(controller_name).network
    return None if role is None else network_path(spec.network(role))


def sweep_trajectory(spec: Sweep, nq: int, trajectory: TrajectorySpec | None = None) -> Trajectory:
    """A reference of the sweep (its first by default) for an arm of ``nq`` joints."""
    t = spec.trajectories[0] if trajectory is None else trajectory
    return Quintic(np.full(nq, t.start), np.full(nq, t.goal), t.duration)


def plant_of(spec: Sweep, robot: Robot, run: RunParameters) -> Robot:
    """The plant of ``run``: masses scaled by 1 + δ, then the payload (for checks)."""
    plant = robot.with_mass_scale(1.0 + np.asarray(run.mass_error[: robot.nq]))
    if run.payload:
        plant = plant.with_payload(run.payload, spec.payload_frame or robot.frame_names()[-1])
    return plant


def _prepared(spec: Sweep, controller_name: str, robot_name: str, t: TrajectorySpec) -> _Prepared:
    role = get_law(controller_name).network
    network_key = "" if role is None else spec.network(role).sha256
    key = (controller_name, robot_name, spec.dt, (t.start, t.goal, t.duration), network_key)
    with _cache_lock:
        found = _cache.get(key)
    if found is not None:
        return found
    robot = load_robot(robot_name, geometry=False)
    network = law_network(spec, controller_name)
    controller = make_controller(controller_name, robot, network=network, dt=spec.dt)
    casadi_form = get_law(controller_name).casadi_form
    loop = compiled_closed_loop(controller, robot) if casadi_form else None
    reference = sweep_trajectory(spec, robot.nq, t)
    setup = nominal_setup(robot, controller, reference, spec.dt)
    prepared = _Prepared(
        robot,
        controller,
        loop,
        network,
        setup.q0,
        setup.v0,
        reference.sample(setup.time),
        setup.samples,
        setup.dt,
        dynamic_parameters(robot.model),
        {},
    )
    with _cache_lock:
        _cache.setdefault(key, prepared)
    return prepared


def _payload_change(spec: Sweep, prepared: _Prepared, payload: float) -> NDArray[np.float64]:
    """Change of the inertial parameters a payload makes (they are additive in it)."""
    change = prepared.payloads.get(payload)
    if change is None:
        robot = prepared.robot
        loaded = robot.with_payload(payload, spec.payload_frame or robot.frame_names()[-1])
        change = dynamic_parameters(loaded.model) - prepared.params
        prepared.payloads[payload] = change
    return change


def run_metrics(spec: Sweep, run: RunParameters) -> tuple[NDArray[np.float64], bool]:
    """Run one run: max_t |e| of each joint [rad] (``inf`` if diverged), and diverged."""
    p = _prepared(spec, run.controller, run.robot, run.trajectory)
    n = p.robot.nq
    if p.loop is None:
        return _python_loop_metrics(spec, p, run)
    scale = 1.0 + np.asarray(run.mass_error[:n])
    # A density change scales all ten dynamic parameters of a body alike: these are the
    # parameters of robot.with_mass_scale(1 + δ); a payload adds its own on top.
    params = p.params * np.repeat(scale, 10)
    if run.payload:
        params = params + _payload_change(spec, p, run.payload)
    noise = velocity_noise_draw(run.velocity_noise, run.noise_seed, (p.samples + 1, n))
    gains = Gains.from_natural_frequency(p.loop.ny, run.natural_frequency)
    result = p.loop.run(
        p.q0,
        p.v0,
        p.reference.position,
        p.reference.velocity,
        p.reference.acceleration,
        p.dt,
        plant_params=params,
        kp=gains.kp,
        kv=gains.kv,
        noise=noise,
    )
    if result.status != 0:
        return np.full(n, np.inf), True
    return np.abs(p.reference.position - result.y).max(axis=0), False


def _python_loop_metrics(
    spec: Sweep, p: _Prepared, run: RunParameters
) -> tuple[NDArray[np.float64], bool]:
    """A run of a law without CasADi form: :func:`fbl_pin.simulate` on the run's plant."""
    gains = Gains.from_natural_frequency(p.controller.output_dimension, run.natural_frequency)
    controller = make_controller(run.controller, p.robot, gains, network=p.network, dt=spec.dt)
    try:
        results = simulate(
            plant_of(spec, p.robot, run),
            controller,
            sweep_trajectory(spec, p.robot.nq, run.trajectory),
            dt=spec.dt,
            velocity_noise=run.velocity_noise,
            seed=run.noise_seed,
        )
    except SimulationDiverged:
        return np.full(p.robot.nq, np.inf), True
    return np.abs(p.reference.position - results.y).max(axis=0), False


def chunk_schema(spec: Sweep) -> pa.Schema:
    """Columns of the sweep's table: the swept parameters, then the metrics."""
    links = spec.max_links
    return pa.schema(
        [
            ("run", pa.int64()),
            ("draw", pa.int64()),
            ("controller", pa.string()),
            ("robot", pa.string()),
            ("natural_frequency", pa.float64()),
            ("payload", pa.float64()),
            ("velocity_noise", pa.float64()),
            ("trajectory_start", pa.float64()),
            ("trajectory_goal", pa.float64()),
            ("trajectory_duration", pa.float64()),
            *[(f"mass_error_{k + 1}", pa.float64()) for k in range(links)],
            ("noise_seed", pa.uint64()),
            *[(f"max_error_{k + 1}", pa.float64()) for k in range(links)],
            ("worst", pa.float64()),
            ("diverged", pa.bool_()),
        ]
    )


def run_chunk(spec: Sweep, start: int, stop: int) -> pa.Table:
    """Run runs ``start`` to ``stop - 1`` of ``spec``; one table row per run.

    Parameters
    ----------
    spec : Sweep
        The sweep.
    start, stop : int
        Run indices (``stop`` excluded).

    Returns
    -------
    pyarrow.Table
        Columns of :func:`chunk_schema`: ``mass_error_k`` is δ of link k, ``max_error_k``
        max_t |e| of joint k [rad] (``inf`` for a diverged run; null beyond the robot's
        joints), ``worst`` the largest of them.
    """
    schema = chunk_schema(spec)
    columns: dict[str, list[Any]] = {name: [] for name in schema.names}
    for run in spec.runs_in(start, stop):
        errors, diverged = run_metrics(spec, run)
        n = errors.shape[0]
        columns["run"].append(run.run)
        columns["draw"].append(run.draw)
        columns["controller"].append(run.controller)
        columns["robot"].append(run.robot)
        columns["natural_frequency"].append(run.natural_frequency)
        columns["payload"].append(run.payload)
        columns["velocity_noise"].append(run.velocity_noise)
        columns["noise_seed"].append(run.noise_seed)
        columns["trajectory_start"].append(run.trajectory.start)
        columns["trajectory_goal"].append(run.trajectory.goal)
        columns["trajectory_duration"].append(run.trajectory.duration)
        for k in range(spec.max_links):
            columns[f"mass_error_{k + 1}"].append(run.mass_error[k] if k < n else None)
            columns[f"max_error_{k + 1}"].append(float(errors[k]) if k < n else None)
        columns["worst"].append(float(errors.max()))
        columns["diverged"].append(diverged)
    return pa.Table.from_pydict(columns, schema=schema)
