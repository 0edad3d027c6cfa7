"""The description of a sweep: grids and seeded distributions, read from TOML.

A :class:`Sweep` is plain, picklable data. Its runs are enumerated deterministically: the
grid cells (controller × robot × natural frequency × payload × velocity noise × mass-error
grid) in a fixed order, and ``runs`` random draws per cell. Run ``i`` is cell
``i // runs``, draw ``i % runs``; the draw's random numbers (mass errors, noise seed) come
from ``numpy.random.default_rng([seed, draw])`` only, so they depend on nothing but
``(spec, seed, i)`` -- not on the worker count or the chunk size -- and every cell sees
the same random plants (common random numbers: controllers are compared on equal terms).

The TOML file::

    runs = 20                       # random draws per grid cell
    seed = 0
    dt = 0.001                      # sample time [s]
    controllers = ["ctc", "nctc"]   # joint-space registry names (SWEEP_LAWS)
    robots = ["two_link"]
    natural_frequency = [10.0]      # ω_n of the outer loop [rad/s]; a number or a list
    mass_error = 0.5                # δ_max: uniform in [−δ_max, δ_max] per link; or
                                    # {uniform = 0.5} or {grid = [-0.5, 0.0, 0.5]}
    payload = [0.0]                 # point mass at payload_frame [kg]; a number or a list
    payload_frame = "tip"           # default: the robot's last frame
    velocity_noise = [0.0]          # std of the velocity measurement noise [rad/s]

    [trajectory]                    # the thesis quintic: start → goal on every joint
    kind = "quintic"
    start = 0.0                     # [rad]
    goal = 1.0                      # [rad]
    duration = 2.0                  # [s]

A grid of trajectories is an array of tables, ``[[trajectory]]`` once per reference (the
grid's innermost parameter but the mass grid).

    [networks]                      # the trained network of each role a law needs
    nctc = "nets/nctc.npz"          # files of `fbl-pin train`, relative to the spec file
    nfl = "nets/nfl.npz"

A network travels to the workers as the bytes of its file (never as a pickled model or a
compiled library); each worker writes them to a file named by their SHA-256 and loads it
there. The SHA-256 of each network enters the spec's digest: a dataset written with one
network is refused to a resume with another.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sys
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controllers import get_law, law_names
from ..exceptions import InvalidArgument
from ..neural.serialization import MAX_FILE_BYTES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: Laws a sweep can run: every joint-space law (the sweep's reference is a joint quintic).
#: Laws with a CasADi form run in the compiled closed loop; the others (``nctc-online``,
#: which learns while it runs) in the Python loop, :func:`fbl_pin.simulate`.
SWEEP_LAWS: tuple[str, ...] = tuple(law_names(task_space=False))
#: Roles of the networks a sweep can ship (``[networks]`` keys).
NETWORK_ROLES: tuple[str, ...] = ("nctc", "nfl")

_KEYS = (
    "runs",
    "seed",
    "dt",
    "controllers",
    "robots",
    "natural_frequency",
    "mass_error",
    "payload",
    "payload_frame",
    "velocity_noise",
    "trajectory",
    "networks",
)
_TRAJECTORY_KEYS = ("kind", "start", "goal", "duration")


@dataclass(frozen=True)
class TrajectorySpec:
    """The reference of every run: a quintic from ``start`` to ``goal`` on every joint.

    Attributes
    ----------
    start, goal : float
        Joint positions at t = 0 and at t = duration [rad].
    duration : float
        Length of the move [s].
    """

    start: float = 0.0
    goal: float = 1.0
    duration: float = 2.0


@dataclass(frozen=True)
class NetworkFile:
    """A trained network as the bytes of its file: what travels to the workers.

    Attributes
    ----------
    role : {"nctc", "nfl"}
        The role of the network (the laws that use it, see the law registry).
    data : bytes
        The ``.npz`` file written by :func:`fbl_pin.neural.save_model` or
        :func:`~fbl_pin.neural.save_affine_model` (``fbl-pin train --out``).
    name : str
        Where the bytes came from (for messages only; not part of the spec's identity).
    """

    role: str
    data: bytes = field(repr=False)
    name: str = ""

    def __post_init__(self) -> None:
        if self.role not in NETWORK_ROLES:
            raise InvalidArgument(
                f"networks: unknown role {self.role!r}; expected one of {list(NETWORK_ROLES)}"
            )
        if not isinstance(self.data, bytes) or not self.data:
            raise InvalidArgument(f"networks.{self.role}: expected the bytes of a network file")
        if len(self.data) > MAX_FILE_BYTES:
            raise InvalidArgument(
                f"networks.{self.role}: {self.name or 'the file'} holds {len(self.data):,} "
                f"bytes; a network file holds at most {MAX_FILE_BYTES:,}"
            )

    @classmethod
    def from_path(cls, role: str, path: str | Path) -> NetworkFile:
        """The network file at ``path`` for ``role``.

        Raises
        ------
        InvalidArgument
            If there is no file at ``path`` or it is too large.
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidArgument(
                f"networks.{role}: no network file at {path}; write one with "
                f"`fbl-pin train --role {role} --out {path}`"
            )
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InvalidArgument(
                f"networks.{role}: {path} holds {size:,} bytes; a network file holds at most "
                f"{MAX_FILE_BYTES:,}"
            )
        return cls(role, path.read_bytes(), str(path))

    @property
    def sha256(self) -> str:
        """SHA-256 of the file's bytes (hex): the network's identity in the spec digest."""
        return hashlib.sha256(self.data).hexdigest()


@dataclass(frozen=True)
class RunParameters:
    """The swept parameters of one run (what its table row holds besides the metrics).

    Attributes
    ----------
    run : int
        Index of the run in the sweep.
    draw : int
        Index of its random draw (the same draws repeat in every grid cell).
    controller, robot : str
        Registry name of the law; robot name or URDF path.
    natural_frequency : float
        ω_n of the outer-loop gains [rad/s].
    payload : float
        Point mass at the payload frame [kg].
    velocity_noise : float
        Standard deviation of the velocity noise [rad/s].
    mass_error : tuple of float
        Relative mass error δ of each link (plant = nominal · (1 + δ)); only the first
        ``nq`` entries of the robot are used (the draw has ``max_links`` of them).
    noise_seed : int
        Seed of the velocity noise of this run.
    trajectory : TrajectorySpec
        The reference of this run.
    """

    run: int
    draw: int
    controller: str
    robot: str
    natural_frequency: float
    payload: float
    velocity_noise: float
    mass_error: tuple[float, ...]
    noise_seed: int
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)


@dataclass(frozen=True)
class Sweep:
    """A sweep: grids and seeded distributions of the runs (see the module notes).

    Attributes
    ----------
    controllers, robots : tuple of str
        Grids of laws (:data:`SWEEP_LAWS`) and robots.
    natural_frequency, payload, velocity_noise : tuple of float
        Grids of ω_n [rad/s], payload [kg] and velocity-noise std [rad/s].
    mass_error : float
        δ_max of the uniform mass error per link (``mass_grid`` empty), in [0, 1).
    mass_grid : tuple of float
        Grid of mass errors, crossed over the first two links (replaces the random draw;
        the other links keep their mass).
    runs : int
        Random draws per grid cell (1 with a mass grid and no noise is typical).
    seed : int
        Seed of every draw.
    dt : float
        Sample time [s].
    payload_frame : str or None
        Frame carrying the payload; the robot's last frame if ``None``.
    trajectory : TrajectorySpec or tuple of TrajectorySpec
        The reference, or a grid of references.
    max_links : int
        Mass errors drawn per run (the largest robot's joint count is enough; 6 by default).
    networks : tuple of NetworkFile
        The trained network of each role the neural laws of ``controllers`` need.
    """

    controllers: tuple[str, ...] = ("ctc",)
    robots: tuple[str, ...] = ("two_link",)
    natural_frequency: tuple[float, ...] = (10.0,)
    payload: tuple[float, ...] = (0.0,)
    velocity_noise: tuple[float, ...] = (0.0,)
    mass_error: float = 0.5
    mass_grid: tuple[float, ...] = ()
    runs: int = 100
    seed: int = 0
    dt: float = 1e-3
    payload_frame: str | None = None
    trajectory: TrajectorySpec | tuple[TrajectorySpec, ...] = field(default_factory=TrajectorySpec)
    max_links: int = 6
    networks: tuple[NetworkFile, ...] = ()

    def __post_init__(self) -> None:
        check_int("runs", self.runs, 1)
        check_int("seed", self.seed, 0)
        check_int("max_links", self.max_links, 1)
        check_number("dt", self.dt, positive=True)
        if not self.controllers:
            raise InvalidArgument("controllers: give at least one controller")
        for name in self.controllers:
            if name not in SWEEP_LAWS:
                raise InvalidArgument(
                    f"controllers: cannot sweep {name!r}; choose from {list(SWEEP_LAWS)} "
                    "(the joint-space laws)"
                )
        self._check_networks()
        if not self.robots or not all(isinstance(r, str) and r for r in self.robots):
            raise InvalidArgument(f"robots: give robot names; got {list(self.robots)!r}")
        for key in ("natural_frequency", "payload", "velocity_noise"):
            values = getattr(self, key)
            if not values:
                raise InvalidArgument(f"{key}: give at least one value")
            for value in values:
                check_number(key, value, positive=key == "natural_frequency")
        check_number("mass_error", self.mass_error)
        for value in (self.mass_error, *self.mass_grid):
            if not -1.0 < value < 1.0 or (value < 0 and not self.mass_grid):
                raise InvalidArgument(
                    f"mass_error: {value!r} is out of range; expected δ_max in [0, 1) or "
                    "grid values in (−1, 1) (no negative mass)"
                )
        if self.payload_frame is not None and not isinstance(self.payload_frame, str):
            raise InvalidArgument(
                f"payload_frame: expected a frame name; got {self.payload_frame!r}"
            )
        if not self.trajectories or not all(
            isinstance(t, TrajectorySpec) for t in self.trajectories
        ):
            raise InvalidArgument(
                f"trajectory: expected one or more TrajectorySpec; got {self.trajectory!r}"
            )
        for trajectory in self.trajectories:
            check_finite("trajectory.start", trajectory.start)
            check_finite("trajectory.goal", trajectory.goal)
            check_number("trajectory.duration", trajectory.duration, positive=True)
            if trajectory.duration < 2 * self.dt:
                raise InvalidArgument(
                    f"trajectory.duration: {trajectory.duration!r} s is shorter than two "
                    f"samples of dt = {self.dt!r} s"
                )

    @property
    def trajectories(self) -> tuple[TrajectorySpec, ...]:
        """The grid of references (one for a single ``trajectory``)."""
        t = self.trajectory
        return t if isinstance(t, tuple) else (t,)

    def _check_networks(self) -> None:
        roles = [network.role for network in self.networks]
        if not all(isinstance(network, NetworkFile) for network in self.networks):
            raise InvalidArgument("networks: expected NetworkFile entries")
        if len(set(roles)) != len(roles):
            raise InvalidArgument(f"networks: one network per role; got roles {roles}")
        needed = {get_law(name).network for name in self.controllers} - {None}
        for name in self.controllers:
            role = get_law(name).network
            if role is not None and role not in roles:
                raise InvalidArgument(
                    f"controllers: {name!r} needs a trained {role!r} network; add "
                    f'[networks] {role} = "PATH" (a file of `fbl-pin train --role {role}`)'
                )
        for shipped in roles:
            if shipped not in needed:
                raise InvalidArgument(
                    f"networks.{shipped}: no controller of the sweep uses an {shipped!r} network; "
                    "drop it (it would change the spec's digest for nothing)"
                )

    def network(self, role: str) -> NetworkFile:
        """The network of ``role``."""
        for network in self.networks:
            if network.role == role:
                return network
        raise InvalidArgument(f"the sweep holds no {role!r} network")

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> Sweep:
        """Read a sweep from a TOML file (keys of the module notes).

        Raises
        ------
        InvalidArgument
            If the file is not TOML, or a key is unknown or has a bad value (the message
            names the key and the value).
        OSError
            If the file cannot be read.
        """
        path = Path(path)
        return cls.from_mapping(read_toml(path), source=str(path), base=path.parent)

    @classmethod
    def from_mapping(
        cls, document: Mapping[str, Any], *, source: str = "sweep", base: Path | None = None
    ) -> Sweep:
        """A sweep from the parsed TOML document (a mapping of the module notes' keys).

        Network paths are relative to ``base`` (the spec file's folder; the current folder
        if ``None``).
        """
        unknown = [key for key in document if key not in _KEYS]
        if unknown:
            key = unknown[0]
            raise InvalidArgument(
                f"{source}: unknown key {key!r} (= {document[key]!r}); expected one of "
                f"{list(_KEYS)}"
            )
        kwargs: dict[str, Any] = {}
        for key in ("runs", "seed"):
            if key in document:
                kwargs[key] = _integer(key, document[key])
        if "dt" in document:
            kwargs["dt"] = _float(key="dt", value=document["dt"])
        for key in ("controllers", "robots"):
            if key in document:
                kwargs[key] = _strings(key, document[key])
        for key in ("natural_frequency", "payload", "velocity_noise"):
            if key in document:
                kwargs[key] = _floats(key, document[key])
        if "payload_frame" in document:
            value = document["payload_frame"]
            if not isinstance(value, str):
                raise InvalidArgument(f"payload_frame: expected a frame name; got {value!r}")
            kwargs["payload_frame"] = value
        if "mass_error" in document:
            kwargs.update(_mass_error(document["mass_error"]))
        if "trajectory" in document:
            value = document["trajectory"]
            if isinstance(value, list):  # [[trajectory]]: a grid of references
                if not value:
                    raise InvalidArgument("trajectory: give at least one [[trajectory]] table")
                kwargs["trajectory"] = tuple(trajectory_spec(v) for v in value)
            else:
                kwargs["trajectory"] = trajectory_spec(value)
        if "networks" in document:
            kwargs["networks"] = _networks(document["networks"], base or Path())
        return cls(**kwargs)

    # -- enumeration ----------------------------------------------------------------------

    def cells(
        self,
    ) -> list[tuple[str, str, float, float, float, TrajectorySpec, tuple[float, ...]]]:
        """The grid cells, in run order.

        Each is (controller, robot, ω_n, payload, noise, trajectory, δ grid).
        """
        # A mass grid is crossed over the first two links (the heatmap's plane); the
        # other links keep their nominal mass.
        pad = (0.0,) * (self.max_links - 2)
        mass_cells: list[tuple[float, ...]] = (
            [(*c, *pad)[: self.max_links] for c in itertools.product(self.mass_grid, repeat=2)]
            if self.mass_grid
            else [()]
        )
        return [
            (*head, masses)
            for head in itertools.product(
                self.controllers,
                self.robots,
                self.natural_frequency,
                self.payload,
                self.velocity_noise,
                self.trajectories,
            )
            for masses in mass_cells
        ]

    @property
    def total_runs(self) -> int:
        """Number of runs: grid cells × random draws."""
        return len(self.cells()) * self.runs

    def draw(self, draw: int) -> tuple[NDArray[np.float64], int]:
        """Random numbers of draw ``draw``: mass errors (max_links,) and the noise seed."""
        rng = np.random.default_rng([self.seed, draw])
        errors = rng.uniform(-self.mass_error, self.mass_error, self.max_links)
        return errors, int(rng.integers(0, 2**63))

    def run(self, index: int) -> RunParameters:
        """The parameters of run ``index`` (a function of the spec and ``index`` only)."""
        return self.runs_in(index, index + 1)[0]

    def runs_in(self, start: int, stop: int) -> list[RunParameters]:
        """The parameters of runs ``start`` to ``stop - 1``."""
        cells = self.cells()
        if not 0 <= start <= stop <= len(cells) * self.runs:
            raise InvalidArgument(
                f"runs {start}..{stop} are outside the sweep's {len(cells) * self.runs}"
            )
        out = []
        for index in range(start, stop):
            cell, draw = divmod(index, self.runs)
            controller, robot, omega, payload, noise, trajectory, grid = cells[cell]
            errors, noise_seed = self.draw(draw)
            masses = grid if grid else tuple(float(e) for e in errors)
            out.append(
                RunParameters(
                    index,
                    draw,
                    controller,
                    robot,
                    omega,
                    payload,
                    noise,
                    masses,
                    noise_seed,
                    trajectory,
                )
            )
        return out

    def iter_chunks(self, chunk_size: int) -> Iterator[tuple[int, int, int]]:
        """(chunk index, first run, stop run) of every chunk of ``chunk_size`` runs."""
        return chunk_bounds(self.total_runs, chunk_size)

    # -- identity -------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON-ready data (lists for tuples; a network as its role and SHA-256)."""
        document = asdict(self)
        document["networks"] = [
            {"role": network.role, "sha256": network.sha256} for network in self.networks
        ]
        return json.loads(json.dumps(document))

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of the spec: equal specs, equal digests."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def chunk_bounds(total: int, chunk_size: int) -> Iterator[tuple[int, int, int]]:
    """(chunk index, first run, stop run) of every chunk of ``chunk_size`` of ``total`` runs.

    Raises
    ------
    InvalidArgument
        If ``chunk_size`` is not a positive integer.
    """
    check_int("chunk_size", chunk_size, 1)
    return (
        (chunk, start, min(start + chunk_size, total))
        for chunk, start in enumerate(range(0, total, chunk_size))
    )


def read_toml(path: Path) -> dict[str, Any]:
    """The parsed TOML document at ``path``.

    Raises
    ------
    InvalidArgument
        If the file is not TOML.
    OSError
        If it cannot be read.
    """
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise InvalidArgument(f"{path}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise InvalidArgument(f"{path}: not a UTF-8 text file ({error})") from None


def _networks(value: Any, base: Path) -> tuple[NetworkFile, ...]:
    if not isinstance(value, dict):
        raise InvalidArgument(f"networks: expected a table of role = PATH; got {value!r}")
    out = []
    for role, path in value.items():
        if role not in NETWORK_ROLES:
            raise InvalidArgument(
                f"networks: unknown role {role!r} (= {path!r}); expected one of "
                f"{list(NETWORK_ROLES)}"
            )
        if not isinstance(path, str) or not path:
            raise InvalidArgument(f"networks.{role}: expected a file path; got {path!r}")
        out.append(NetworkFile.from_path(role, base / path))
    return tuple(out)


def check_int(key: str, value: Any, minimum: int) -> int:
    """``value`` if it is an integer ≥ ``minimum``; else an error naming ``key`` and it."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InvalidArgument(f"{key}: expected an integer ≥ {minimum}; got {value!r}")
    return value


def check_finite(key: str, value: Any) -> float:
    """``value`` as a float if it is a finite number; else an error naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InvalidArgument(f"{key}: expected a finite number; got {value!r}")
    return float(value)


def check_number(key: str, value: Any, *, positive: bool = False) -> float:
    """``value`` as a float if finite and non-negative (positive); else an error."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InvalidArgument(f"{key}: expected a finite number; got {value!r}")
    if value < 0 or (positive and value == 0):
        raise InvalidArgument(
            f"{key}: expected a {'positive' if positive else 'non-negative'} number; got {value!r}"
        )
    return float(value)


def _integer(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidArgument(f"{key}: expected an integer; got {value!r}")
    return value


def _float(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidArgument(f"{key}: expected a number; got {value!r}")
    return float(value)


def _floats(key: str, value: Any) -> tuple[float, ...]:
    values = value if isinstance(value, list) else [value]
    return tuple(_float(key, v) for v in values)


def _strings(key: str, value: Any) -> tuple[str, ...]:
    values = value if isinstance(value, list) else [value]
    if not all(isinstance(v, str) for v in values):
        raise InvalidArgument(f"{key}: expected names (strings); got {value!r}")
    return tuple(values)


def _mass_error(value: Any) -> dict[str, Any]:
    if isinstance(value, dict):
        if set(value) == {"uniform"}:
            return {"mass_error": _float("mass_error.uniform", value["uniform"])}
        if set(value) == {"grid"}:
            grid = _floats("mass_error.grid", value["grid"])
            if not grid:
                raise InvalidArgument(f"mass_error.grid: give at least one value; got {value!r}")
            return {"mass_grid": grid, "mass_error": 0.0}
        raise InvalidArgument(
            f"mass_error: expected a number, {{uniform = δ_max}} or {{grid = [...]}}; got {value!r}"
        )
    return {"mass_error": _float("mass_error", value)}


def trajectory_spec(value: Any) -> TrajectorySpec:
    """The :class:`TrajectorySpec` of a TOML ``[trajectory]`` table (keys checked)."""
    if not isinstance(value, dict):
        raise InvalidArgument(f"trajectory: expected a table; got {value!r}")
    for key in value:
        if key not in _TRAJECTORY_KEYS:
            raise InvalidArgument(
                f"trajectory: unknown key {key!r} (= {value[key]!r}); expected one of "
                f"{list(_TRAJECTORY_KEYS)}"
            )
    kind = value.get("kind", "quintic")
    if kind != "quintic":
        raise InvalidArgument(f"trajectory.kind: only 'quintic' is supported; got {kind!r}")
    return TrajectorySpec(
        **{
            key: _float(f"trajectory.{key}", value[key])
            for key in ("start", "goal", "duration")
            if key in value
        }
    )
