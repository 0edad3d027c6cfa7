"""The two kinds of sweep behind one task: runs of controllers, and trainings of networks.

A spec is a :class:`~.sweep_spec.Sweep` (closed-loop runs, ``kind = "runs"``, partitioned
by controller) or a :class:`~.sweep_training.TrainingSweep` (network trainings,
``kind = "training"``, partitioned by role). Executors run :func:`run_task` on either: it
returns a :class:`ChunkResult`, the chunk's table and the files it made (the trained
networks, as bytes: the driver writes them, so a remote worker needs no shared disk).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import pyarrow as pa

from ..controllers import get_law, make_controller
from ..exceptions import InvalidArgument
from ..robot import load_robot
from .sweep_runs import chunk_schema, law_network, run_chunk
from .sweep_spec import Sweep, read_toml
from .sweep_training import TrainingSweep, run_training_chunk

#: A sweep's spec: runs of controllers, or trainings of networks.
SweepSpec = Sweep | TrainingSweep

#: Values of a spec file's ``kind`` key and what they describe.
KINDS = {"runs": Sweep, "training": TrainingSweep}


class ChunkResult(NamedTuple):
    """What one task returns.

    Attributes
    ----------
    table : pyarrow.Table
        One row per run of the chunk.
    files : dict of str to bytes
        Files to write in the output folder, by path relative to it (trained networks).
    """

    table: pa.Table
    files: dict[str, bytes]


def run_task(spec: SweepSpec, start: int, stop: int) -> ChunkResult:
    """Run runs ``start`` to ``stop - 1`` of ``spec`` (in any process)."""
    if isinstance(spec, TrainingSweep):
        return ChunkResult(*run_training_chunk(spec, start, stop))
    return ChunkResult(run_chunk(spec, start, stop), {})


def task_schema(spec: SweepSpec) -> pa.Schema:
    """Columns of the table of ``spec``."""
    return spec.schema() if isinstance(spec, TrainingSweep) else chunk_schema(spec)


def partition_of(spec: SweepSpec) -> str:
    """The column the dataset of ``spec`` is partitioned by."""
    return TrainingSweep.partition if isinstance(spec, TrainingSweep) else "controller"


def default_chunk_size(spec: SweepSpec) -> int:
    """Runs per task by default: 200 closed-loop runs, or one training."""
    return TrainingSweep.default_chunk_size if isinstance(spec, TrainingSweep) else 200


def load_spec(path: str | Path) -> SweepSpec:
    """The sweep in the TOML file ``path``: its ``kind`` key picks the kind (``"runs"``).

    Raises
    ------
    InvalidArgument
        If the file is not TOML, its kind is unknown, or a key has a bad value.
    """
    path = Path(path)
    document = read_toml(path)
    kind = document.get("kind", "runs")
    if kind not in KINDS:
        raise InvalidArgument(f"kind: expected one of {list(KINDS)}; got {kind!r}")
    if kind == "training":
        return TrainingSweep.from_mapping(document, source=str(path))
    body = {key: value for key, value in document.items() if key != "kind"}
    return Sweep.from_mapping(body, source=str(path), base=path.parent)


def check_spec(spec: SweepSpec) -> None:
    """Everything the driver can check before any worker runs a task.

    For runs: every robot loads, has at most ``max_links`` joints and holds the payload
    frame, and every neural law accepts its network on every robot (trained for that
    robot and role). For trainings: the robot loads.

    Raises
    ------
    RobotNotFound
        If a robot name or path does not resolve.
    InvalidArgument, NetworkMismatch
        For a robot the sweep cannot run, or a network that does not fit it.
    """
    if isinstance(spec, TrainingSweep):
        spec.check()
        return
    for name in spec.robots:
        robot = load_robot(name, geometry=False)
        if robot.nq > spec.max_links:
            raise InvalidArgument(
                f"robots: {name!r} has {robot.nq} joints; the sweep draws mass errors for "
                f"max_links = {spec.max_links}"
            )
        if spec.payload_frame is not None and any(spec.payload):
            robot.frame_id(spec.payload_frame)  # raises, naming the frame
        for controller in spec.controllers:
            if get_law(controller).network is not None:
                make_controller(
                    controller, robot, network=law_network(spec, controller), dt=spec.dt
                )
