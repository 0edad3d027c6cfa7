"""Sampled-data closed-loop simulation: reference → controller → held torque → plant.

At each sampling instant t_k = k·dt the controller reads the (possibly noisy) state and the
reference and returns a torque. With ``evaluation="sampled"`` (the default, what a digital
controller does) the torque is held constant (zero-order hold) while the plant integrates
to t_{k+1}; with ``evaluation="continuous"`` the controller is evaluated at every
integrator stage, the idealisation of a continuous-time law. The plant is any
:class:`~fbl_pin.sim.Plant`; a :class:`~fbl_pin.Robot` stands for its Pinocchio plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..controllers.base import Controller
from ..exceptions import InvalidArgument
from ..results import Results
from ..robot import Robot
from ..trajectory import Trajectory
from .divergence import DEFAULT_DIVERGENCE_LIMIT, diverged
from .events import Event
from .plant import Plant, StageTorque
from .plants.pinocchio import PinocchioPlant
from .setup import RunSetup, prepare_run, run_info

Evaluation = Literal["sampled", "continuous"]
Integrator = Literal["rk4", "rk45"]


def as_plant(
    plant: Robot | Plant,
    *,
    dt: float | None = None,
    substeps: int | None = None,
    integrator: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> Plant:
    """``plant`` itself, or the :class:`PinocchioPlant` of a :class:`~fbl_pin.Robot`.

    A :class:`Plant` carries its own sample period, substeps and integrator: any of them
    given here must agree with it.

    Raises
    ------
    InvalidArgument
        If ``plant`` is neither, or a setting differs from the plant's own.
    """
    if isinstance(plant, Robot):
        return PinocchioPlant(
            plant,
            dt=1e-3 if dt is None else dt,
            substeps=1 if substeps is None else substeps,
            integrator="rk4" if integrator is None else integrator,
            rtol=1e-9 if rtol is None else rtol,
            atol=1e-11 if atol is None else atol,
        )
    if not isinstance(plant, Plant):
        raise InvalidArgument(
            f"plant must be a fbl_pin.Robot; got {type(plant).__name__} (or a fbl_pin.Plant "
            "of another engine, such as fbl_pin.MuJoCoPlant(robot))"
        )
    for label, given, own in (
        ("dt", dt, plant.dt),
        ("substeps", substeps, plant.substeps),
        ("integrator", integrator, plant.integrator),
        ("rtol", rtol, getattr(plant, "rtol", None)),
        ("atol", atol, getattr(plant, "atol", None)),
    ):
        if given is not None and given != own:
            raise InvalidArgument(
                f"{label} = {given!r} differs from the plant's own ({own!r}): a "
                f"{type(plant).__name__} carries its {label}; build it with {label}={given!r}"
            )
    return plant


def simulate(
    plant: Robot | Plant,
    controller: Controller,
    trajectory: Trajectory,
    duration: float | None = None,
    *,
    dt: float | None = None,
    evaluation: Evaluation = "sampled",
    integrator: Integrator | None = None,
    substeps: int | None = None,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    events: Sequence[Event] = (),
    velocity_noise: float = 0.0,
    torque_limit: ArrayLike | Literal["urdf"] | None = None,
    seed: int | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
) -> Results:
    """Simulate ``controller`` driving ``plant`` along ``trajectory``.

    Parameters
    ----------
    plant : Robot or Plant
        The true arm: a :class:`~fbl_pin.Robot` is simulated by its
        :class:`~fbl_pin.PinocchioPlant`; any :class:`~fbl_pin.Plant` (e.g.
        :class:`~fbl_pin.MuJoCoPlant`) is driven as it is. A robot is not modified
        (mass-change events act on copies); a plant is reset to its own robot's inertias
        at the start of the run.
    controller : Controller
        Control law; its model of the arm is its own business (exact or not).
    trajectory : Trajectory
        Reference of the controller's output.
    duration : float, optional
        Simulated time [s]; ``trajectory.duration`` by default.
    dt : float, optional
        Sampling period of the controller [s]: 1 ms by default (as in the thesis), or the
        plant's own.
    evaluation : {"sampled", "continuous"}
        Zero-order hold of the torque between samples, or the controller evaluated at every
        integrator stage (plants that support it).
    integrator : {"rk4", "rk45"}, optional
        For a robot: fixed-step classical Runge-Kutta with ``substeps`` steps per sample
        (the default), or adaptive Dormand-Prince (SciPy's RK45, like Matlab's ode45)
        restarted at every sample. A plant uses its own.
    substeps : int, optional
        RK4 steps per sampling period (1 by default, or the plant's own).
    q0, v0 : array_like, shape (nq,), optional
        Initial state [rad, rad/s]; the reference's start (joint-space controllers only)
        and zero by default.
    events : sequence of MassChange, PlantChange, TorqueDisturbance
        Changes of the plant and external torques during the run; a change the plant
        cannot apply is refused before the run starts.
    velocity_noise : float
        Standard deviation of white noise on the measured velocity [rad/s] (tachogenerator).
        Needs ``seed``.
    torque_limit : array_like, shape (nq,), or "urdf", optional
        Symmetric saturation of the applied torque [N m]; ``"urdf"`` uses the model's effort
        limits.
    seed : int, optional
        Seed of the measurement noise; the same seed gives the same run.
    rtol, atol : float, optional
        Tolerances of the adaptive integrator (1e-9 and 1e-11 by default).
    divergence_limit : float
        Runs stop with :class:`SimulationDiverged` when ‖[q; q̇]‖ exceeds this.

    Returns
    -------
    Results
        Histories at the sampling instants 0, dt, ..., duration.

    Raises
    ------
    InvalidArgument
        For inconsistent sizes, non-positive times, or what the plant cannot do.
    SimulationDiverged
        If the state or the torque becomes non-finite or the state leaves the limit; the
        error carries the time and the state.
    """
    if evaluation not in ("sampled", "continuous"):
        raise InvalidArgument(f"evaluation must be 'sampled' or 'continuous'; got {evaluation!r}")
    if integrator is not None and integrator not in ("rk4", "rk45"):
        raise InvalidArgument(f"integrator must be 'rk4' or 'rk45'; got {integrator!r}")
    engine = as_plant(plant, dt=dt, substeps=substeps, integrator=integrator, rtol=rtol, atol=atol)
    engine.check_run(integrator=engine.integrator, continuous=evaluation == "continuous")
    setup = prepare_run(
        engine,
        controller,
        trajectory,
        duration,
        q0=q0,
        v0=v0,
        events=events,
        velocity_noise=velocity_noise,
        torque_limit=torque_limit,
        seed=seed,
        divergence_limit=divergence_limit,
        evaluation=evaluation,
    )
    if controller.sample_time is not None and evaluation != "sampled":
        raise InvalidArgument(
            f"controller {controller.name!r} learns from its samples: it needs "
            "evaluation='sampled' (one call per sample)"
        )
    histories = _loop(engine, controller, trajectory, setup, evaluation)
    info = run_info(
        setup,
        engine,
        controller,
        trajectory,
        events,
        evaluation=evaluation,
        integrator=engine.integrator,
        velocity_noise=velocity_noise,
        seed=seed,
    )
    return Results(time=setup.time, **histories, info=info)


def _allocate(samples: int, nq: int, ny: int) -> dict[str, NDArray[np.float64]]:
    shape_q, shape_y = (samples + 1, nq), (samples + 1, ny)
    return {
        "q": np.empty(shape_q),
        "v": np.empty(shape_q),
        "tau": np.empty(shape_q),
        "y": np.empty(shape_y),
    }


def _loop(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    setup: RunSetup,
    evaluation: Evaluation,
) -> dict[str, NDArray[np.float64]]:
    """The sampled-data loop over any plant.

    The hot path of the library: it does no check or allocation that the bare physics would
    not need (the benchmark holds it to 1.5x a hand-written loop).
    """
    time, samples, limit = setup.time, setup.samples, setup.torque_limit
    continuous = evaluation == "continuous"
    adaptive = plant.integrator == "rk45"
    half_step = plant.dt / plant.substeps / 2
    # The reference on the grid of RK4 stage times (spacing h/2) when evaluated
    # continuously with fixed steps, on the sampling instants otherwise (RK45 samples it
    # at its own stage times).
    fine = continuous and not adaptive
    stride = 2 * plant.substeps if fine else 1
    grid = np.arange(samples * stride + 1) * half_step if fine else time
    reference = trajectory.sample(grid)
    ref_q, ref_v, ref_a = reference.position, reference.velocity, reference.acceleration
    record = _allocate(samples, plant.nq, controller.output_dimension)
    out_q, out_v, out_tau, out_y = record["q"], record["v"], record["tau"], record["y"]
    compute, output, advance = controller.compute, controller.output, plant.advance
    changes, disturbance, noise = setup.plants, setup.disturbance, setup.noise
    bound = setup.divergence_limit**2
    zero = np.zeros(plant.nq)
    plant.reset(setup.q0, setup.v0)
    controller.reset()

    def law(index: int, k: int, qs: NDArray, vs: NDArray) -> NDArray:
        measured_v = vs if noise is None else vs + noise[k]
        tau = compute(qs, measured_v, ref_q[index], ref_v[index], ref_a[index])
        if limit is not None:
            tau = np.clip(tau, -limit, limit)
        return tau

    def law_at_time(t: float, k: int, qs: NDArray, vs: NDArray) -> NDArray:
        measured_v = vs if noise is None else vs + noise[k]
        ref = trajectory.sample(t)
        tau = compute(qs, measured_v, ref.position, ref.velocity, ref.acceleration)
        return tau if limit is None else np.clip(tau, -limit, limit)

    def stage_law(k: int, tau_d: NDArray) -> StageTorque:
        """The torque at the integrator's stages of sample ``k`` (continuous evaluation)."""
        if adaptive:
            return lambda t, qs, vs: law_at_time(t, k, qs, vs) + tau_d
        return lambda t, qs, vs: law(round(t / half_step), k, qs, vs) + tau_d

    # The common run (sampled, no noise, no limit, no disturbance) calls the law and the
    # plant directly: the same arithmetic, without a closure or an addition of zero.
    direct = not continuous and noise is None and limit is None
    # y = q for the base class's output: recorded once after the run, not per sample.
    identity_output = type(controller).output is Controller.output
    q, v = plant.q, plant.v
    # Only PinocchioPlant's own steps: a subclass's `advance` is honoured (general loop).
    kind = type(plant)
    plain = (
        direct
        and disturbance is None
        and kind.advance is PinocchioPlant.advance
        and getattr(kind, "advance_into", None) is PinocchioPlant.advance_into
    )
    for k in range(0 if plain else samples + 1):
        if k in changes:
            plant.set_inertias(changes[k])
        if direct:
            tau = compute(q, v, ref_q[k], ref_v[k], ref_a[k])
        elif continuous and adaptive:
            tau = law_at_time(float(time[k]), k, q, v)
        else:
            tau = law(k * stride, k, q, v)
        out_q[k], out_v[k], out_tau[k] = q, v, tau
        if not identity_output:
            out_y[k] = output(q)
        # ndarray.dot: the cheapest finiteness test of a short vector (a third of `@`'s cost)
        if not tau.dot(tau) < np.inf:
            raise diverged(float(time[k]), q, v, "the controller returned a non-finite torque")
        if k == samples:
            break
        if disturbance is None and not continuous:
            q, v = advance(tau)
            if not q.dot(q) + v.dot(v) < bound:
                raise diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
            continue
        tau_d = zero if disturbance is None else disturbance[k]
        if continuous:
            q, v = advance(tau + tau_d, stage_law(k, tau_d))
        else:
            q, v = advance(tau + tau_d)
        if not q.dot(q) + v.dot(v) < bound:
            raise diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
    if plain:
        assert isinstance(plant, PinocchioPlant)  # for mypy
        _plain_loop(plant, controller, setup, (ref_q, ref_v, ref_a), record, identity_output)
    if identity_output:
        out_y[:] = out_q
    y_desired = ref_q[::stride].copy()
    if controller.joint_space:  # a continuous joint's reference on the state's turn
        y_desired = plant.robot.on_same_turn(y_desired, record["y"])
    return {
        **record,
        "y_desired": y_desired,
        "dy_desired": ref_v[::stride].copy(),
        "ddy_desired": ref_a[::stride].copy(),
    }


def _plain_loop(
    plant: PinocchioPlant,
    controller: Controller,
    setup: RunSetup,
    reference: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    record: dict[str, NDArray[np.float64]],
    identity_output: bool,
) -> None:
    """The plain run on the Pinocchio plant: sampled, no noise, limit or disturbance.

    The same arithmetic as the general loop with fewer Python operations per sample: the
    plant writes the new state straight into the histories' next rows (which then are the
    state the controller reads) and returns the squares that the divergence checks compare
    (computed by the compiled step). A non-finite torque is reported at its sample with the
    state it was computed from, the plant left at that state and time, as the general loop
    does. At the end (or the divergence) the plant's state becomes copies of those rows.
    """
    time, samples, changes = setup.time, setup.samples, setup.plants
    ref_q, ref_v, ref_a = reference
    out_q, out_v, out_tau, out_y = record["q"], record["v"], record["tau"], record["y"]
    compute, output, advance_into = controller.compute, controller.output, plant.advance_into
    bound, infinity = setup.divergence_limit**2, math.inf
    q, v = out_q[0], out_v[0]
    q[...] = plant.q
    v[...] = plant.v
    try:
        for k in range(samples):
            if k in changes:
                plant.set_inertias(changes[k])
            tau = out_tau[k] = compute(q, v, ref_q[k], ref_v[k], ref_a[k])
            if not identity_output:
                out_y[k] = output(q)
            q, v = out_q[k + 1], out_v[k + 1]
            state, torque = advance_into(tau, q, v)
            if not torque < infinity:  # the plant back where the torque was computed
                plant._rewind(out_q[k], out_v[k], k)
                raise diverged(
                    float(time[k]),
                    out_q[k],
                    out_v[k],
                    "the controller returned a non-finite torque",
                )
            if not state < bound:
                raise diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
        if samples in changes:
            plant.set_inertias(changes[samples])
        tau = out_tau[samples] = compute(q, v, ref_q[samples], ref_v[samples], ref_a[samples])
        if not identity_output:
            out_y[samples] = output(q)
        if not tau.dot(tau) < infinity:
            raise diverged(
                float(time[samples]), q, v, "the controller returned a non-finite torque"
            )
    finally:  # the plant's state, rows of the histories, becomes its own
        plant._set_state(plant.q.copy(), plant.v.copy())
