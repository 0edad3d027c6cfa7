"""Training data of the neural controllers, measured on the plant (thesis Fig. 3.5, §4.5).

The data come from the *plant* only: an excitation reference drives a model-free PD loop
around the arm with :func:`~fbl_pin.simulate`, and at every sampling instant ``t_k`` the
applied torque ``τ_k`` and the measured position ``q_k`` are recorded — what a real
experiment measures. The dynamic model is never evaluated.

Differences: which sample each estimate belongs to
--------------------------------------------------
The torque ``τ_k`` is held (zero-order hold) over ``[t_k, t_{k+1}]``; the first position it
moves is ``q_{k+1}``. It is paired with the motion *of its own interval*, described at the
interval's midpoint ``t_{k+½}``, from the thesis's backward differences
``∇q_j = q_j − q_{j−1}`` (§3.5)::

    q̄_k  = (q_k + q_{k+1}) / 2                    position at t_{k+½}
    q̇_k  = ∇q_{k+1} / dt                          mean velocity over [t_k, t_{k+1}]
    q̈_k  = (∇²q_{k+1} + ∇²q_{k+2}) / (2 dt²)      acceleration τ_k produced
         = (q_{k+2} − q_{k+1} − q_k + q_{k−1}) / (2 dt²)
    τ_k                                           torque held over [t_k, t_{k+1}]

Why this pairing: the second difference ``∇²q_{j+1} / dt² = (q_{j+1} − 2 q_j + q_{j−1}) / dt²``
is the triangle-weighted mean of the acceleration over ``[t_{j−1}, t_{j+1}]``, half under
the torque before ``t_j`` and half under the one after. Paired with ``τ_k`` alone at
``t_k`` it therefore mixes in ``τ_{k−1}``: a bias of ``(τ_k − τ_{k−1}) / 2`` that is
0.1-0.2 N m RMS on the two-link excitation (measured against Pinocchio's inverse dynamics
on the same samples). The mean of ``∇²q_{k+1}`` and ``∇²q_{k+2}`` (centred on ``t_k`` and
``t_{k+1}``) puts half its weight uniformly on ``τ_k``'s own interval and a quarter on each
neighbour, symmetrically, so the torque ramp cancels and the residual
``ID(q̄_k, q̇_k, q̈_k) − τ_k`` drops to ~5e-4 N m RMS (all three
estimates are second-order accurate at ``t_{k+½}``). The records are time-stamped
``t_k + dt/2``. The network so learns the continuous-time inverse dynamics
``τ = M(q) q̈ + h(q, q̇)``, which the sampled controller then evaluates at ``t_k`` exactly
as model-based computed torque does. The data are processed after the experiment, so
using ``q_{k+2}`` costs nothing.

Is it causal? Every quantity above is a combination of *backward* differences
(``∇q_{k+1}``, ``∇²q_{k+1}``, ``∇²q_{k+2}``), all known at ``t_{k+2}``: the record of
``τ_k`` is a causal estimate delayed by two samples, not a look into the future. What it
is not is the thesis's literal pairing, which labels ``τ_k`` with the backward differences
*at* ``t_k`` (§3.5: "τ_k and q_k ... measured at each sampling instant", "q̇_k and q̈_k are
estimated from values of q_k using the backward difference")::

    q_k,  q̇_k = ∇q_k / dt,  q̈_k = ∇²q_k / dt² = (q_k − 2 q_{k−1} + q_{k−2}) / dt²,  τ_k

That estimate is causal with no delay, but ``∇²q_k / dt²`` is the mean acceleration over
``[t_{k−2}, t_k]``, produced by ``τ_{k−2}`` and ``τ_{k−1}``, not by ``τ_k``: the
label lags the torque by 1.5 samples. ``differences="backward"`` gives this pairing (the
thesis recipe, :mod:`fbl_pin.learning.recipes`, uses it); ``"interval"`` (the default) the
delayed one above. The library default stays ``"interval"`` because it is what the
network must learn to be exact at the instant the controller evaluates it.

Measurement noise on ``q`` (``position_noise``) is amplified by about ``1 / dt²`` in
``q̈`` (1e6 at 1 ms): 1e-6 rad of encoder noise already gives ~1 rad/s² of acceleration
noise. ``smoothing_window`` passes the positions through a zero-phase Savitzky-Golay
filter first (``fbl_pin.learning.smoothing``): on the small arm's encoder (1.53e-5 rad
per count) it brings the accelerations' error from 4 rad/s² RMS to 0.07.

A plant behind a :class:`~fbl_pin.ComputationDelay` applies each command ``d`` samples
after it was computed; each motion is then paired with the command that drove it, that of
``d`` samples earlier (``torque_delay``), not with the one recorded beside it.

NFL data and the meaning of ``v`` (thesis §4.5)
-----------------------------------------------
The thesis generates NFL data with a sine reference plus random noise through a PD loop,
saves 10,000 samples of ``q``, ``q̇`` and ``τ`` and states that "the output of the PD
controller v is taken to be equal to the torque value". Read literally, the network would
learn ``τ = v`` (the identity), which cannot linearise anything. The reading implemented
here is the one that makes NFL the learned feedback-linearising law
``τ = α(x) + β(x) v`` of §4.1: ``v`` is the input of the *linear* loop, ``ÿ = v``, so the
``v`` each torque realised is the acceleration it produced, ``v_k := q̈_k`` (same estimate
as above). For the joint output ``α(x) = h(q, q̇)`` and ``β(x) = M(q)``. The PD output
(the thesis's literal ``v``) is kept in :attr:`PlantData.pd_output` for comparison.

NFL versus NCTC: both learn the inverse dynamics from measured data, but NCTC learns an
unstructured map ``(q, q̇, q̈) → τ`` from a broad multisine excitation and is driven with
``u = q̈_d + K_v ė + K_p e``; NFL learns the control-affine structure
``α(x) + β(x) v`` (see :mod:`fbl_pin.neural.affine`) from the thesis's noisy-sine PD
experiment and is driven by the outer loop ``v = K_D ė + K_p e`` (eq. 4.42, no
feed-forward) or ``v = ÿ_d + K_D ė + K_p e``.

Excitation region
-----------------
The evaluation trajectory of the thesis (quintic 0 → 1 rad in 2 s: ``|q̇| ≤ 0.94 rad/s``,
``|q̈| ≤ 1.44 rad/s²``) never appears in the training data. The excitations are seeded
random multisines centred on the middle of the evaluation range that cover and exceed it
(positions about ±1.1 rad around 0.5 rad, velocities up to ~3 rad/s, accelerations up to
~8 rad/s² by default); :meth:`PlantData.ranges` reports what was actually covered.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import check_count, check_positive, check_vector
from ..controllers import PD
from ..differences import interval_motion
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..neural import joint_feature_names
from ..robot import Robot
from ..sim import Event, Plant, command_delay, simulate
from ..sim.setup import MAX_SAMPLES
from ..trajectory import Trajectory
from .excitation import QuinticMoves, noisy_sine
from .smoothing import check_smoothing_window, smooth_positions, smoothing_margin

#: How a torque is paired with the motion estimated from positions (module docstring).
Differences = Literal["interval", "backward"]
_DIFFERENCES: tuple[str, ...] = ("interval", "backward")

#: Samples the thesis records for training (§4.5: "ten thousand data points").
DEFAULT_SAMPLES = 10_000
#: Natural frequency of the model-free PD loop that runs the experiment [rad/s].
DEFAULT_EXCITATION_FREQUENCY = 30.0
#: Most samples one experiment may record: 50 times the thesis's. With the default
#: stride of 10 the experiment then lasts 5,000,000 sample periods, within one run's
#: :data:`~fbl_pin.sim.setup.MAX_SAMPLES`.
MAX_TRAINING_SAMPLES = 500_000


def check_experiment_size(samples: int, stride: int = 1, discard: int = 0, margin: int = 0) -> int:
    """The sample periods an experiment runs, refused before any work if too many.

    Parameters
    ----------
    samples : int
        Samples kept, 2 to :data:`MAX_TRAINING_SAMPLES`.
    stride : int
        Every ``stride``-th interval is kept (positive).
    discard : int
        Intervals dropped at the start (non-negative).
    margin : int
        Extra samples run before and after the experiment, for the smoothing
        (``fbl_pin.learning.smoothing.smoothing_margin``).

    Returns
    -------
    int
        ``discard + samples · stride + 2``, the sample periods the kept experiment spans
        (the PD loop simulates ``2 · margin`` more).

    Raises
    ------
    InvalidArgument
        For a bad count, more than :data:`MAX_TRAINING_SAMPLES` samples, or an experiment
        longer than one run may be (:data:`~fbl_pin.sim.setup.MAX_SAMPLES` periods).
    """
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise InvalidArgument(f"samples must be an integer >= 2; got {samples!r}")
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise InvalidArgument(f"stride must be a positive integer; got {stride!r}")
    if isinstance(discard, bool) or not isinstance(discard, int) or discard < 0:
        raise InvalidArgument(f"discard must be a non-negative integer; got {discard!r}")
    if samples > MAX_TRAINING_SAMPLES:
        raise InvalidArgument(
            f"samples = {samples:,} exceeds the limit of {MAX_TRAINING_SAMPLES:,} training "
            f"samples per experiment (the thesis uses {DEFAULT_SAMPLES:,}): use fewer, or "
            "concatenate the data of several experiments (PlantData.concatenate)"
        )
    periods = discard + samples * stride + 2
    if periods + 2 * margin > MAX_SAMPLES:
        raise InvalidArgument(
            f"an experiment of {samples:,} samples at stride {stride} (plus {discard:,} "
            f"discarded and {2 * margin:,} for the smoothing) runs {periods + 2 * margin:,} "
            "sample periods; one run holds at most "
            f"{MAX_SAMPLES:,}: lower samples or stride"
        )
    return periods


def default_excitation_gains(
    plant: Robot,
    natural_frequency: float = DEFAULT_EXCITATION_FREQUENCY,
    configuration: ArrayLike = 0.5,
    dt: float = 1e-3,
) -> Gains:
    """PD gains of the excitation experiment: unit-inertia gains, or per-joint scaled ones.

    The unit-inertia gains ``K_p = ω_n²``, ``K_v = 2 ω_n`` (in N m/rad and N m s/rad) are
    kept when the sampled loop is far from its stability limit ``K_v dt < 2 λ_min(M)``
    (a margin of 4: ``K_v dt ≤ λ_min(M) / 2``), as on the thesis's two-link arm
    (λ_min ≈ 0.7 kg m²). Otherwise (the UR5: wrist inertia 0.017 kg m², where ω_n = 30
    diverges) each joint gets ``K_p,i = ω_n² M_ii``, ``K_v,i = 2 ω_n M_ii``, so every joint
    sees about the same bandwidth ω_n: the shoulder no longer sags by ~0.6 rad under gravity
    and the wrist stays stable. ``M`` is the arm's nominal inertia at ``configuration``
    [rad] (what a datasheet or URDF gives); it only tunes the experiment, the recorded data
    remain measurements.
    """
    omega = check_positive("natural_frequency", natural_frequency)
    n = plant.nq
    inertia = plant.mass_matrix(check_vector("configuration", configuration, n))
    if 2.0 * omega * check_positive("dt", dt) <= 0.5 * float(np.linalg.eigvalsh(inertia)[0]):
        return Gains.from_natural_frequency(n, omega)
    diagonal = np.diag(inertia).copy()
    return Gains.from_values(n, omega**2 * diagonal, 2.0 * omega * diagonal)


@dataclass(frozen=True)
class PlantData:
    """Measured samples of one experiment on the plant, one row per sampling instant.

    Attributes
    ----------
    time : numpy.ndarray, shape (N,)
        Midpoints t_k + dt/2 of the intervals over which τ_k was held [s].
    q : numpy.ndarray, shape (N, n)
        Measured positions at those midpoints, (q_k + q_{k+1}) / 2 [rad] (with
        measurement noise if any).
    dq : numpy.ndarray, shape (N, n)
        Velocity estimates from backward differences [rad/s] (module docstring).
    ddq : numpy.ndarray, shape (N, n)
        Acceleration estimates q̈_k [rad/s²]: the acceleration τ_k produced; also the NFL
        linear-loop input v_k.
    tau : numpy.ndarray, shape (N, n)
        Applied torques τ_k [N m]: the torque that drove each interval (behind a
        computation delay, the command of ``torque_delay`` samples earlier).
    pd_output : numpy.ndarray, shape (N, n)
        Output of the PD loop that ran the experiment [N m] (equal to ``tau`` without a
        delay and without saturation); the thesis's literal "v".
    dt : float
        Sampling period [s].
    robot : str
        Name of the plant.
    info : dict
        How the data were generated (reference, gains, seed, noise).
    """

    time: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    tau: NDArray[np.float64]
    pd_output: NDArray[np.float64]
    dt: float
    robot: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.time.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.q.shape[1])

    def nctc_features(self) -> NDArray[np.float64]:
        """NCTC inputs ``[q, q̇, q̈]`` (N, 3n), the layout of ``nctc_input_indices``."""
        return np.hstack([self.q, self.dq, self.ddq])

    def nfl_state(self) -> NDArray[np.float64]:
        """NFL state ``x = [q, q̇]`` (N, 2n)."""
        return np.hstack([self.q, self.dq])

    def nfl_input(self) -> NDArray[np.float64]:
        """NFL linear-loop input ``v`` (N, n): the realised acceleration q̈."""
        return self.ddq

    def feature_names(self) -> tuple[str, ...]:
        """Names of :meth:`nctc_features`: ``q1 .. qn dq1 .. dqn ddq1 .. ddqn``."""
        return joint_feature_names(self.n_joints)

    def ranges(self) -> dict[str, tuple[list[float], list[float]]]:
        """Per-joint (min, max) of q, q̇, q̈ and τ: the region the data cover."""
        return {
            name: (value.min(axis=0).tolist(), value.max(axis=0).tolist())
            for name, value in (
                ("q", self.q),
                ("dq", self.dq),
                ("ddq", self.ddq),
                ("tau", self.tau),
            )
        }

    def concatenate(self, other: PlantData) -> PlantData:
        """The samples of ``self`` followed by those of ``other`` (same robot and dt)."""
        if other.dt != self.dt or other.n_joints != self.n_joints:
            raise InvalidArgument("can only concatenate data with the same dt and joint count")
        stacked = {
            name: np.vstack([getattr(self, name), getattr(other, name)])
            for name in ("q", "dq", "ddq", "tau", "pd_output")
        }
        return PlantData(
            time=np.concatenate([self.time, other.time]),
            **stacked,
            dt=self.dt,
            robot=self.robot,
            info={"parts": [self.info, other.info]},
        )


def differentiate(
    q: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Midpoint state and acceleration of each ZOH interval from sampled positions.

    Parameters
    ----------
    q : array_like, shape (L + 1, n)
        Positions q_0, ..., q_L [rad] at spacing ``dt``, L >= 3.
    dt : float
        Sampling period [s].

    Returns
    -------
    q_mid, dq, ddq : numpy.ndarray, shape (L − 2, n)
        For the intervals ``k = 1 .. L − 2`` (module docstring): ``(q_k + q_{k+1}) / 2``
        [rad], ``(q_{k+1} − q_k) / dt`` [rad/s] and
        ``(q_{k+2} − q_{k+1} − q_k + q_{k−1}) / (2 dt²)`` [rad/s²]; row ``i`` belongs to the
        torque ``τ_{i+1}``.
    """
    positions = np.asarray(q, dtype=float)
    if positions.ndim != 2 or positions.shape[0] < 4:
        raise InvalidArgument(f"q must have shape (L + 1, n) with L >= 3; got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise InvalidArgument("q must be finite")
    dt = check_positive("dt", dt)
    # Interval k = 1 .. L − 2 takes q_{k−1} .. q_{k+2}.
    q_mid, dq, ddq = interval_motion(
        positions[:-3], positions[1:-2], positions[2:-1], positions[3:], dt
    )
    return q_mid, dq, ddq


def backward_differences(
    q: ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The thesis's causal estimates at each sampling instant (§3.5, module docstring).

    Parameters
    ----------
    q : array_like, shape (L + 1, n)
        Positions q_0, ..., q_L [rad] at spacing ``dt``, L >= 2.
    dt : float
        Sampling period [s].

    Returns
    -------
    q, dq, ddq : numpy.ndarray, shape (L − 1, n)
        For the instants ``k = 2 .. L``: ``q_k`` [rad], ``(q_k − q_{k−1}) / dt`` [rad/s] and
        ``(q_k − 2 q_{k−1} + q_{k−2}) / dt²`` [rad/s²]; row ``i`` belongs to ``τ_{i+2}``.
    """
    positions = np.asarray(q, dtype=float)
    if positions.ndim != 2 or positions.shape[0] < 3:
        raise InvalidArgument(f"q must have shape (L + 1, n) with L >= 2; got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise InvalidArgument("q must be finite")
    dt = check_positive("dt", dt)
    first = np.diff(positions, axis=0)
    second = np.diff(first, axis=0)
    return positions[2:].copy(), first[1:] / dt, second / (dt * dt)


def collect_plant_data(
    plant: Robot | Plant,
    reference: Trajectory,
    samples: int = DEFAULT_SAMPLES,
    *,
    dt: float = 1e-3,
    gains: Gains | None = None,
    events: Sequence[Event] = (),
    position_noise: float = 0.0,
    seed: int | None = None,
    discard: int = 0,
    stride: int = 1,
    differences: Differences = "interval",
    smoothing_window: int = 1,
    torque_delay: int | None = None,
) -> PlantData:
    """Run ``reference`` through a model-free PD loop on ``plant`` and record τ_k, q_k.

    Parameters
    ----------
    plant : Robot or Plant
        The true arm: a robot's Pinocchio plant, or any :class:`~fbl_pin.Plant` (data
        measured on MuJoCo, say). For retraining data: the changed plant, e.g.
        ``plant.with_masses([2.5, 1.0])``.
    reference : Trajectory
        Excitation reference, e.g. ``MultiSine.random`` or ``noisy_sine``.
    samples : int
        Number of samples N kept, 2 to ``MAX_TRAINING_SAMPLES``.
    dt : float
        Sampling period [s].
    gains : Gains, optional
        PD gains of the experiment; ``default_excitation_gains`` by default: ω_n = 30
        rad/s, ρ = 1 (stiff enough that gravity sag stays ~0.1 rad on the two-link arm),
        scaled per joint by the joint's inertia on arms with small inertias such as the
        UR5's wrist (the sampled PD loop needs ``K_v dt < 2 λ_min(M)``).
    events : sequence of Event
        Plant changes during the experiment.
    position_noise : float
        Standard deviation of white noise added to the measured positions [rad] before
        differencing; needs ``seed``.
    seed : int, optional
        Seed of the measurement noise.
    discard : int
        Samples dropped at the start (initial transient from rest).
    stride : int
        Keep every ``stride``-th interval: the experiment lasts ``samples · stride · dt``.
        Consecutive 1 ms samples are nearly identical, so for a fixed training-set size a
        longer, decimated experiment covers far more of the state space (the differences
        are still taken at the sampling period ``dt``).
    differences : {"interval", "backward"}
        How ``τ_k`` is paired with the motion (module docstring): ``"interval"`` (default)
        the motion of its own hold interval, at ``t_k + dt/2``, from samples up to
        ``q_{k+2}``; ``"backward"`` the thesis's backward differences at ``t_k`` from
        ``q_{k−2} .. q_k`` (causal, no delay; ``PlantData.time`` is then ``t_k``).
    smoothing_window : int
        Samples of the zero-phase Savitzky-Golay filter (cubic) applied to the measured
        positions before differencing (``fbl_pin.learning.smoothing``), odd; 1 (the
        default) differences them as recorded. An encoder's counts need it: their
        quantisation ``r`` makes second differences wrong by up to ``r / dt²``
        (that module's ``ENCODER_SMOOTHING_WINDOW``, 201, suits the small arm's drives at
        1 ms). The experiment then runs ``smoothing_window // 2`` samples more at each
        end, so that every kept position has its centred window. The filter is
        non-causal: with ``differences="backward"`` the estimates are no longer causal.
    torque_delay : int, optional
        Sample periods between a commanded torque and the arm. Each motion is paired
        with the torque that drove it, the command of ``torque_delay`` samples earlier
        (before the run: its first command). By default the plant's own computation
        delay (``fbl_pin.sim.command_delay``: 0 unless it is wrapped in a
        :class:`~fbl_pin.ComputationDelay`). ``PlantData.pd_output`` keeps the commands.

    Returns
    -------
    PlantData

    Raises
    ------
    InvalidArgument
        For a bad argument, or an experiment too large (``check_experiment_size``).
    SimulationDiverged
        If the PD loop cannot hold the arm (lower the excitation or raise the gains).
    """
    margin = _margin_checked(smoothing_window, torque_delay)  # before the experiment runs
    window = 2 * margin + 1  # smoothing_window, an int
    total = check_experiment_size(samples, stride, discard, margin)  # q_0 .. q_total
    if differences not in _DIFFERENCES:
        raise InvalidArgument(f"differences must be one of {_DIFFERENCES}; got {differences!r}")
    noise = check_positive("position_noise", position_noise, allow_zero=True)
    if noise > 0.0 and seed is None:
        raise InvalidArgument(
            "position_noise needs an explicit seed so that data can be reproduced"
        )
    robot = plant if isinstance(plant, Robot) else plant.robot
    delay = command_delay(plant) if isinstance(plant, Plant) else 0
    if torque_delay is not None:
        delay = int(torque_delay)
    if gains is None:
        gains = default_excitation_gains(robot, dt=dt)
    loop = PD(robot, gains)
    # With smoothing the loop runs `margin` samples more at each end: every kept position
    # is then smoothed by a centred window (smoothing_margin), and the experiment's
    # q_0 .. q_total are the run's samples margin .. margin + total.
    results = simulate(plant, loop, reference, (total + 2 * margin) * dt, dt=dt, events=events)
    measured = results.q
    if noise > 0.0:
        measured = measured + np.random.default_rng(seed).normal(0.0, noise, measured.shape)
    measured = smooth_positions(measured, window)[margin : margin + total + 1]
    keep = slice(discard, discard + samples * stride, stride)
    if differences == "interval":
        q_mid, dq, ddq = differentiate(measured, dt)
        first, offset = 1 + discard, 0.5 * dt  # interval k's torque τ_k, at t_k + dt/2
    else:
        q_mid, dq, ddq = backward_differences(measured, dt)
        first, offset = 2 + discard, 0.0  # τ_k at t_k
    rows = margin + np.arange(first, first + samples * stride, stride)  # rows of the run
    time = results.time[rows] + offset
    commanded = results.tau[rows]
    # the torque that drove each interval: the command of `delay` samples earlier
    tau = results.tau[np.maximum(rows - delay, 0)]
    info = {
        "reference": type(reference).__name__,
        "samples": samples,
        "stride": stride,
        "dt": dt,
        "kp": gains.kp.tolist(),
        "kv": gains.kv.tolist(),
        "position_noise": noise,
        "differences": differences,
        "smoothing_window": window,
        "torque_delay": delay,
        "seed": seed,
        "masses": robot.masses.tolist(),
        "plant": results.info["plant"],
        "events": results.info["events"],
    }
    return PlantData(
        time=np.ascontiguousarray(time),
        q=np.ascontiguousarray(q_mid[keep]),
        dq=np.ascontiguousarray(dq[keep]),
        ddq=np.ascontiguousarray(ddq[keep]),
        tau=np.ascontiguousarray(tau),
        pd_output=np.ascontiguousarray(commanded),
        dt=dt,
        robot=robot.name,
        info=info,
    )


def _margin_checked(smoothing_window: Any, torque_delay: Any) -> int:
    """The smoothing margin of an experiment, its two options checked (before any work)."""
    if torque_delay is not None:
        check_count("torque_delay", torque_delay, 0, "sample periods")
    return smoothing_margin(check_smoothing_window(smoothing_window))


def _check_seed(seed: Any) -> int:
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool):
        raise InvalidArgument(f"seed must be an integer; got {seed!r}")
    return int(seed)


def nctc_data(
    plant: Robot | Plant,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    dt: float = 1e-3,
    gains: Gains | None = None,
    position_noise: float = 0.0,
    low: ArrayLike = -0.6,
    high: ArrayLike = 1.6,
    max_velocity: float = 2.5,
    max_acceleration: float = 8.0,
    events: Sequence[Event] = (),
    stride: int = 10,
    differences: Differences = "interval",
    smoothing_window: int = 1,
    torque_delay: int | None = None,
) -> PlantData:
    """NCTC training data (thesis Fig. 3.5): seeded random moves through a PD loop.

    The excitation is ``QuinticMoves.random`` over ``[low, high]`` [rad] per joint with
    peaks ``max_velocity`` [rad/s] and ``max_acceleration`` [rad/s²]; the defaults cover
    and exceed the thesis's evaluation move (0 → 1 rad, ≤ 0.94 rad/s, ≤ 1.44 rad/s²) on
    every joint without containing it. See :func:`collect_plant_data` for the rest
    (``differences``, ``smoothing_window`` and ``torque_delay`` among them).
    """
    seed = _check_seed(seed)
    margin = _margin_checked(smoothing_window, torque_delay)  # before the excitation is drawn
    check_experiment_size(samples, stride, 0, margin)
    reference = QuinticMoves.random(
        plant.nq,
        seed=seed,
        duration=(samples * stride + 3 + 2 * margin) * dt,
        low=low,
        high=high,
        max_velocity=max_velocity,
        max_acceleration=max_acceleration,
    )
    data = collect_plant_data(
        plant,
        reference,
        samples,
        dt=dt,
        gains=gains,
        events=events,
        position_noise=position_noise,
        seed=None if position_noise == 0.0 else seed + 1,
        stride=stride,
        differences=differences,
        smoothing_window=smoothing_window,
        torque_delay=torque_delay,
    )
    data.info.update(role="nctc", excitation="random-moves", excitation_seed=seed)
    return data


def nfl_data(
    plant: Robot | Plant,
    *,
    seed: int = 0,
    samples: int = DEFAULT_SAMPLES,
    dt: float = 1e-3,
    gains: Gains | None = None,
    position_noise: float = 0.0,
    center: ArrayLike = 0.5,
    amplitude: ArrayLike = 0.9,
    frequency: ArrayLike | None = None,
    noise_amplitude: float = 0.25,
    stride: int = 10,
    discard: int = 1000,
    events: Sequence[Event] = (),
    differences: Differences = "interval",
    smoothing_window: int = 1,
    torque_delay: int | None = None,
) -> PlantData:
    """NFL training data (thesis §4.5): a sine plus seeded noise through a PD loop.

    ``samples`` (10,000 by default, as in the thesis) records of ``q``, ``q̇``, ``τ`` and
    ``v`` (the realised acceleration). The sine frequencies default to
    ``0.2 + 0.07 j`` Hz for joint ``j`` (0-based): different frequencies make the joints'
    positions sweep a Lissajous figure that fills the square instead of one curve. The first
    ``discard`` intervals (the transient from rest onto the moving sine) are dropped, and
    every ``stride``-th interval is kept (see :func:`collect_plant_data`). See
    ``noisy_sine`` for the reference and :func:`collect_plant_data` for
    ``differences``, ``smoothing_window`` and ``torque_delay``.
    """
    seed = _check_seed(seed)
    margin = _margin_checked(smoothing_window, torque_delay)  # before the excitation is drawn
    check_experiment_size(samples, stride, discard, margin)
    n = plant.nq
    frequencies = 0.2 + 0.07 * np.arange(n) if frequency is None else frequency
    reference = noisy_sine(
        n,
        seed=seed,
        duration=(discard + samples * stride + 3 + 2 * margin) * dt,
        center=center,
        amplitude=amplitude,
        frequency=frequencies,
        noise_amplitude=noise_amplitude,
    )
    data = collect_plant_data(
        plant,
        reference,
        samples,
        dt=dt,
        gains=gains,
        events=events,
        position_noise=position_noise,
        seed=None if position_noise == 0.0 else seed + 1,
        discard=discard,
        stride=stride,
        differences=differences,
        smoothing_window=smoothing_window,
        torque_delay=torque_delay,
    )
    data.info.update(role="nfl", excitation="noisy-sine", excitation_seed=seed)
    return data
