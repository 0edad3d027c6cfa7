"""Network-training grids as sweeps: one training per task, its network saved as a file.

A :class:`TrainingSweep` is a grid over the network's role (NCTC or NFL), the training
recipe (by name), the hidden layers, the number of training samples and the seed. Run
``i`` is the ``i``-th cell of that grid in the fixed order role × recipe × hidden ×
samples × seed; a training depends only on its cell (its data, initial weights and
validation split come from its seed), and it runs with one BLAS thread
(:func:`threadpoolctl.threadpool_limits`, held while any training of the process runs),
so the table and the networks are the same whatever the worker count and the chunk size.
Each row holds the swept parameters and the training's metrics: the final training and
validation losses and RMS errors, and the closed-loop max tracking error of the trained
network's law (``nctc`` or ``nfl``) on the nominal plant along the sweep's trajectory. The
networks travel back to the driver as the bytes of their files, which it writes to
``OUT/networks/`` under names built only from ``[a-z0-9_-]`` (the recipe name is
sanitised) and the run index.

The TOML file::

    kind = "training"
    robot = "two_link"
    roles = ["nctc"]                # "nctc" and/or "nfl"
    recipes = ["default", "backprop"]
    hidden = [[10, 5], [20, 10]]    # hidden layers of each joint's sub-network
    samples = [2000]                # training samples (a number or a list)
    seeds = [0, 1, 2]               # or {count = 3, first = 0}
    iterations = 100                # optional: LM iterations / epochs (recipe default)
    dt = 0.001
    natural_frequency = 10.0        # ω_n of the closed-loop check [rad/s]

    [trajectory]                    # the closed-loop check's quintic
    duration = 2.0

Recipes by name (:func:`training_recipes`): ``"default"`` is the recipe function's own
default (:func:`fbl_pin.learning.train_nctc`, :func:`~fbl_pin.learning.train_nfl`), ``"lm"``
Levenberg–Marquardt and ``"backprop"`` (NCTC only) back-propagation with momentum. When the
recipe function takes a ``recipe`` keyword, the learning layer's recipe names
(:data:`fbl_pin.learning.recipes.RECIPES`, such as ``"thesis"``) are passed to it as
``recipe=NAME``; any other name is refused.
"""

from __future__ import annotations

import hashlib
import inspect
import io
import itertools
import json
import re
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pyarrow as pa
from threadpoolctl import threadpool_limits

from ..controllers import make_controller
from ..exceptions import InvalidArgument, SimulationDiverged, TrainingDiverged
from ..gains import Gains
from ..learning import DEFAULT_SAMPLES, MAX_TRAINING_SAMPLES, train_nctc, train_nfl
from ..learning.recipes import RECIPES
from ..neural import AffineNeuralModel, NeuralModel, save_affine_model, save_model
from ..robot import load_robot
from ..sim import simulate
from ..trajectory import Quintic
from .sweep_spec import (
    TrajectorySpec,
    check_finite,
    check_int,
    check_number,
    chunk_bounds,
    read_toml,
    trajectory_spec,
)

#: Roles of the networks a training sweep trains (the law that checks each has its name).
TRAINING_ROLES: tuple[str, ...] = ("nctc", "nfl")
#: Folder of the trained networks in a training sweep's output folder.
NETWORKS_FOLDER = "networks"
#: Largest number of hidden layers / width a training sweep accepts.
MAX_HIDDEN_LAYERS, MAX_WIDTH = 8, 512

#: Keyword arguments of the learning recipe function for each recipe name this module names.
_RECIPES: dict[str, dict[str, dict[str, Any]]] = {
    "nctc": {"default": {}, "lm": {"method": "lm"}, "backprop": {"method": "backprop"}},
    "nfl": {"default": {}, "lm": {}},
}
_TRAINERS: dict[str, Callable[..., Any]] = {"nctc": train_nctc, "nfl": train_nfl}
_KEYS = (
    "kind",
    "robot",
    "roles",
    "recipes",
    "hidden",
    "samples",
    "seeds",
    "iterations",
    "dt",
    "natural_frequency",
    "trajectory",
)
_SAFE = re.compile(r"[^a-z0-9_-]+")


class _OneBlasThread:
    """One BLAS thread while any training of this process runs, then the user's setting.

    :func:`threadpoolctl.threadpool_limits` changes the whole process: two trainings on
    the thread pool must not restore the limit while the other still runs, so the limit is
    restored by the last training to end. Every training sets it again as it starts: a
    limit set from one thread did not hold in the others (measured: about 1 in 5 grids on
    two threads rounded differently from one thread, at 1e-10; 0 in 10 with this).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._limits: threadpool_limits | None = None

    @contextmanager
    def __call__(self) -> Iterator[None]:
        with self._lock:
            limits = threadpool_limits(1)  # also in this thread, where a library keeps its own
            if self._users == 0:
                self._limits = limits
            self._users += 1
        try:
            yield
        finally:
            with self._lock:
                self._users -= 1
                if limits is not self._limits:
                    # this thread's own settings; the process-wide BLAS limit it recorded
                    # as original is the 1 another training holds
                    limits.restore_original_limits()
                if self._users == 0 and self._limits is not None:
                    self._limits.restore_original_limits()
                    self._limits = None


_one_blas_thread = _OneBlasThread()


def _takes_recipe(role: str) -> bool:
    return "recipe" in inspect.signature(_TRAINERS[role]).parameters


def training_recipes(role: str) -> tuple[str, ...]:
    """Recipe names a ``role`` training accepts: this module's, then the learning layer's.

    The learning layer's recipes (:data:`fbl_pin.learning.recipes.RECIPES`, such as the
    thesis's) are passed on as ``recipe=NAME`` when the role's recipe function takes it.
    """
    passed_on = RECIPES if _takes_recipe(role) else ()
    return tuple(_RECIPES[role]) + tuple(name for name in passed_on if name not in _RECIPES[role])


def recipe_arguments(role: str, recipe: str) -> dict[str, Any]:
    """Keyword arguments of the ``role`` recipe function for the recipe ``recipe``.

    Raises
    ------
    InvalidArgument
        If the recipe is unknown for the role (and the recipe function takes no
        ``recipe`` keyword to pass it on to).
    """
    known = _RECIPES[role]
    if recipe in known:
        return dict(known[recipe])
    if recipe in training_recipes(role):
        return {"recipe": recipe}
    raise InvalidArgument(
        f"recipes: no {role!r} recipe called {recipe!r}; choose from {list(training_recipes(role))}"
    )


@dataclass(frozen=True)
class TrainingRun:
    """The swept parameters of one training.

    Attributes
    ----------
    run : int
        Index of the training in the sweep.
    role, recipe : str
        Network role and recipe name.
    hidden : tuple of int
        Hidden layers of each sub-network.
    samples, seed : int
        Training samples and seed.
    """

    run: int
    role: str
    recipe: str
    hidden: tuple[int, ...]
    samples: int
    seed: int

    @property
    def file_name(self) -> str:
        """The network's file name: the run index and the sanitised parameters."""
        recipe = _SAFE.sub("_", self.recipe.lower())[:32] or "recipe"
        layers = "x".join(map(str, self.hidden))
        return f"run{self.run:05d}-{self.role}-{recipe}-h{layers}-n{self.samples}-s{self.seed}.npz"


@dataclass(frozen=True)
class TrainingSweep:
    """A grid of trainings (see the module notes).

    Attributes
    ----------
    robot : str
        Robot name or URDF path; its Pinocchio plant is measured and the closed loop
        checked on it.
    roles : tuple of str
        ``"nctc"`` and/or ``"nfl"``.
    recipes : tuple of str
        Recipe names (:func:`training_recipes`, or names the recipe functions accept).
    hidden : tuple of tuple of int
        Hidden layers of each joint's sub-network (the α network's for NFL).
    samples : tuple of int
        Training samples.
    seeds : tuple of int
        Seeds (data, initial weights, validation split).
    iterations : int or None
        LM iterations / back-propagation epochs; each recipe's default if ``None``.
    dt : float
        Sample time of the data and of the closed-loop check [s].
    natural_frequency : float
        ω_n of the closed-loop check's gains [rad/s].
    trajectory : TrajectorySpec
        The closed-loop check's reference.
    """

    kind: ClassVar[str] = "training"
    partition: ClassVar[str] = "role"
    default_chunk_size: ClassVar[int] = 1

    robot: str = "two_link"
    roles: tuple[str, ...] = ("nctc",)
    recipes: tuple[str, ...] = ("default",)
    hidden: tuple[tuple[int, ...], ...] = ((10, 5),)
    samples: tuple[int, ...] = (DEFAULT_SAMPLES,)
    seeds: tuple[int, ...] = (0,)
    iterations: int | None = None
    dt: float = 1e-3
    natural_frequency: float = 10.0
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot:
            raise InvalidArgument(f"robot: expected a robot name or path; got {self.robot!r}")
        for key in ("roles", "recipes", "hidden", "samples", "seeds"):
            if not getattr(self, key):
                raise InvalidArgument(f"{key}: give at least one value")
        for role in self.roles:
            if role not in TRAINING_ROLES:
                raise InvalidArgument(
                    f"roles: cannot train {role!r}; choose from {list(TRAINING_ROLES)}"
                )
        for recipe in self.recipes:
            if not isinstance(recipe, str) or not recipe:
                raise InvalidArgument(f"recipes: expected recipe names; got {recipe!r}")
            for role in self.roles:
                recipe_arguments(role, recipe)
        for layers in self.hidden:
            if (
                not isinstance(layers, tuple)
                or not 1 <= len(layers) <= MAX_HIDDEN_LAYERS
                or not all(
                    isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH
                    for w in layers
                )
            ):
                raise InvalidArgument(
                    f"hidden: expected lists of 1 to {MAX_HIDDEN_LAYERS} layer widths in "
                    f"1..{MAX_WIDTH}; got {list(layers) if isinstance(layers, tuple) else layers!r}"
                )
        for samples in self.samples:
            check_int("samples", samples, 10)
            if samples > MAX_TRAINING_SAMPLES:
                raise InvalidArgument(
                    f"samples: {samples!r} exceeds the {MAX_TRAINING_SAMPLES:,} a training takes"
                )
        for seed in self.seeds:
            check_int("seeds", seed, 0)
        if self.iterations is not None:
            check_int("iterations", self.iterations, 1)
        check_number("dt", self.dt, positive=True)
        check_number("natural_frequency", self.natural_frequency, positive=True)
        t = self.trajectory
        check_finite("trajectory.start", t.start)
        check_finite("trajectory.goal", t.goal)
        check_number("trajectory.duration", t.duration, positive=True)
        if t.duration < 2 * self.dt:
            raise InvalidArgument(
                f"trajectory.duration: {t.duration!r} s is shorter than two samples of "
                f"dt = {self.dt!r} s"
            )

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> TrainingSweep:
        """Read a training sweep from a TOML file (keys of the module notes).

        Raises
        ------
        InvalidArgument
            If the file is not TOML, or a key is unknown or has a bad value (the message
            names the key and the value).
        """
        path = Path(path)
        return cls.from_mapping(read_toml(path), source=str(path))

    @classmethod
    def from_mapping(cls, document: Mapping[str, Any], *, source: str = "sweep") -> TrainingSweep:
        """A training sweep from the parsed TOML document."""
        unknown = [key for key in document if key not in _KEYS]
        if unknown:
            key = unknown[0]
            raise InvalidArgument(
                f"{source}: unknown key {key!r} (= {document[key]!r}) in a training sweep; "
                f"expected one of {list(_KEYS)}"
            )
        if document.get("kind", "training") != "training":
            raise InvalidArgument(f"kind: expected 'training'; got {document['kind']!r}")
        kwargs: dict[str, Any] = {}
        if "robot" in document:
            kwargs["robot"] = document["robot"]
        for key in ("roles", "recipes"):
            if key in document:
                value = document[key]
                values = value if isinstance(value, list) else [value]
                if not all(isinstance(v, str) for v in values):
                    raise InvalidArgument(f"{key}: expected names (strings); got {value!r}")
                kwargs[key] = tuple(values)
        if "hidden" in document:
            kwargs["hidden"] = _hidden(document["hidden"])
        if "samples" in document:
            value = document["samples"]
            kwargs["samples"] = tuple(value if isinstance(value, list) else [value])
        if "seeds" in document:
            kwargs["seeds"] = _seeds(document["seeds"])
        if "iterations" in document:
            kwargs["iterations"] = document["iterations"]
        for key in ("dt", "natural_frequency"):
            if key in document:
                value = document[key]
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise InvalidArgument(f"{key}: expected a number; got {value!r}")
                kwargs[key] = float(value)
        if "trajectory" in document:
            kwargs["trajectory"] = trajectory_spec(document["trajectory"])
        return cls(**kwargs)

    # -- enumeration ----------------------------------------------------------------------

    def cells(self) -> list[tuple[str, str, tuple[int, ...], int, int]]:
        """The grid, in run order: (role, recipe, hidden, samples, seed)."""
        return list(
            itertools.product(self.roles, self.recipes, self.hidden, self.samples, self.seeds)
        )

    @property
    def total_runs(self) -> int:
        """Number of trainings."""
        return len(self.cells())

    def runs_in(self, start: int, stop: int) -> list[TrainingRun]:
        """The trainings ``start`` to ``stop - 1``."""
        cells = self.cells()
        if not 0 <= start <= stop <= len(cells):
            raise InvalidArgument(f"runs {start}..{stop} are outside the sweep's {len(cells)}")
        return [TrainingRun(i, *cells[i]) for i in range(start, stop)]

    def iter_chunks(self, chunk_size: int) -> Iterator[tuple[int, int, int]]:
        """(chunk index, first run, stop run) of every chunk of ``chunk_size`` trainings."""
        return chunk_bounds(self.total_runs, chunk_size)

    # -- identity -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON-ready data, with its ``kind``."""
        return {"kind": self.kind, **json.loads(json.dumps(asdict(self)))}

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the spec."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def check(self) -> None:
        """Load the robot once in the driver (raises :class:`~fbl_pin.RobotNotFound`)."""
        load_robot(self.robot, geometry=False)

    def schema(self) -> pa.Schema:
        """Columns of the table: the swept parameters, then the training's metrics."""
        n = load_robot(self.robot, geometry=False).nq
        return training_schema(n)


def training_schema(n_joints: int) -> pa.Schema:
    """Columns of a training sweep's table for an arm of ``n_joints`` joints."""
    return pa.schema(
        [
            ("run", pa.int64()),
            ("role", pa.string()),
            ("recipe", pa.string()),
            ("hidden", pa.string()),
            ("samples", pa.int64()),
            ("seed", pa.int64()),
            ("iterations", pa.int64()),
            ("train_loss", pa.float64()),
            ("validation_loss", pa.float64()),
            ("train_rms", pa.float64()),
            ("validation_rms", pa.float64()),
            *[(f"max_error_{k + 1}", pa.float64()) for k in range(n_joints)],
            ("worst", pa.float64()),
            ("diverged", pa.bool_()),
            ("training_diverged", pa.bool_()),
            ("network", pa.string()),
            ("weights_sha256", pa.string()),
        ]
    )


def network_bytes(model: NeuralModel | AffineNeuralModel, robot: str, n_joints: int) -> bytes:
    """The network file of ``model`` (as :func:`~fbl_pin.neural.save_model` writes it)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "network.npz"
        if isinstance(model, NeuralModel):
            save_model(model, path, robot=robot, n_joints=n_joints, role="nctc")
        else:
            save_affine_model(model, path, robot=robot, role="nfl")
        return path.read_bytes()


def weights_digest(data: bytes) -> str:
    """SHA-256 of a network file's arrays (weights, biases, scalers), not its metadata.

    The metadata holds the creation time, so two trainings with equal weights write
    different files; this digest is equal for equal weights.
    """
    digest = hashlib.sha256()
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        for name in sorted(archive.files):
            if name != "metadata":
                array = np.ascontiguousarray(archive[name])
                digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
                digest.update(array.tobytes())
    return digest.hexdigest()


def train_one(spec: TrainingSweep, run: TrainingRun) -> tuple[dict[str, Any], bytes | None]:
    """Train the network of ``run`` and check it in closed loop: its row and its file.

    A training that diverges (:class:`~fbl_pin.TrainingDiverged`) gives a row with
    ``training_diverged`` set, no network file (``None``) and infinite errors, so one
    unstable recipe does not stop the grid.
    """
    plant = load_robot(spec.robot, geometry=False)
    n = plant.nq
    kwargs = recipe_arguments(run.role, run.recipe)
    if spec.iterations is not None:
        kwargs["iterations"] = spec.iterations
    swept = {
        "run": run.run,
        "role": run.role,
        "recipe": run.recipe,
        "hidden": "-".join(map(str, run.hidden)),
        "samples": run.samples,
        "seed": run.seed,
    }
    with _one_blas_thread():  # the same arithmetic in every process and thread
        try:
            model, report = _TRAINERS[run.role](
                plant, seed=run.seed, samples=run.samples, hidden=run.hidden, **kwargs
            )
        except TrainingDiverged:
            return _diverged_training_row(swept, n), None
        gains = Gains.from_natural_frequency(n, spec.natural_frequency)
        controller = make_controller(run.role, plant, gains, network=model, dt=spec.dt)
        t = spec.trajectory
        reference = Quintic(np.full(n, t.start), np.full(n, t.goal), t.duration)
        try:
            results = simulate(plant, controller, reference, dt=spec.dt)
            errors = np.abs(results.y_desired - results.y).max(axis=0)
            diverged = False
        except SimulationDiverged:
            errors, diverged = np.full(n, np.inf), True
    data = network_bytes(model, plant.name, n)
    row: dict[str, Any] = {
        **swept,
        "iterations": int(report.iterations),
        "train_loss": float(report.train_loss),
        "validation_loss": None
        if report.validation_loss is None
        else float(report.validation_loss),
        "train_rms": float(np.max(report.train_rms)),
        "validation_rms": None
        if report.validation_rms is None
        else float(np.max(report.validation_rms)),
        **{f"max_error_{k + 1}": float(errors[k]) for k in range(n)},
        "worst": float(errors.max()),
        "diverged": diverged,
        "training_diverged": False,
        "network": f"{NETWORKS_FOLDER}/{run.file_name}",
        "weights_sha256": weights_digest(data),
    }
    return row, data


def _diverged_training_row(swept: dict[str, Any], n: int) -> dict[str, Any]:
    """The row of a training that diverged: no metrics, no network, infinite errors."""
    missing = ("iterations", "train_loss", "validation_loss", "train_rms", "validation_rms")
    return {
        **swept,
        **dict.fromkeys(missing),
        **{f"max_error_{k + 1}": np.inf for k in range(n)},
        "worst": np.inf,
        "diverged": True,
        "training_diverged": True,
        "network": None,
        "weights_sha256": None,
    }


def run_training_chunk(
    spec: TrainingSweep, start: int, stop: int
) -> tuple[pa.Table, dict[str, bytes]]:
    """Train networks ``start`` to ``stop - 1``: their rows, and their files by name."""
    rows, files = [], {}
    for run in spec.runs_in(start, stop):
        row, data = train_one(spec, run)
        rows.append(row)
        if data is not None:
            files[row["network"]] = data
    return pa.Table.from_pylist(rows, schema=spec.schema()), files


def _hidden(value: Any) -> tuple[tuple[int, ...], ...]:
    if not isinstance(value, list) or not value:
        raise InvalidArgument(
            f"hidden: expected a list of layer lists, e.g. [[10, 5]]; got {value!r}"
        )
    if all(isinstance(v, int) for v in value):  # one architecture: [10, 5]
        value = [value]
    out = []
    for layers in value:
        if not isinstance(layers, list):
            raise InvalidArgument(f"hidden: expected lists of layer widths; got {layers!r}")
        out.append(tuple(layers))
    return tuple(out)


def _seeds(value: Any) -> tuple[int, ...]:
    if isinstance(value, dict):
        if not set(value) <= {"count", "first"} or "count" not in value:
            raise InvalidArgument(
                f"seeds: expected a list of seeds or {{count = N, first = S}}; got {value!r}"
            )
        count = check_int("seeds.count", value["count"], 1)
        first = check_int("seeds.first", value.get("first", 0), 0)
        return tuple(range(first, first + count))
    values = value if isinstance(value, list) else [value]
    return tuple(values)
