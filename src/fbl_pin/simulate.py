"""Sampled-data closed-loop simulation: reference → controller → ZOH torque → plant.

At each sampling instant t_k = k·dt the controller reads the (possibly noisy) state and the
reference and returns a torque. With ``evaluation="sampled"`` (the default, what a digital
controller does) the torque is held constant (zero-order hold) while the plant integrates
to t_{k+1}; with ``evaluation="continuous"`` the controller is evaluated at every
integrator stage, the idealisation of a continuous-time law. The plant's accelerations come
from Pinocchio's ABA on the plant's own model.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._validation import check_nonnegative_vector, check_positive, check_vector
from .controllers.base import Controller
from .events import Event, MassChange, PlantChange, TorqueDisturbance
from .exceptions import InvalidArgument, SimulationDiverged
from .results import Results
from .robot import Robot
from .trajectory import Trajectory

Evaluation = Literal["sampled", "continuous"]
Integrator = Literal["rk4", "rk45"]

#: A state whose norm ‖[q; q̇]‖ exceeds this is taken as diverged [rad, rad/s].
DEFAULT_DIVERGENCE_LIMIT = 1e3


@dataclass(frozen=True)
class _Schedule:
    """Per-sample inputs prepared before the loop, so the loop itself only does physics."""

    plants: dict[int, Robot]  # sample index -> plant from that sample on
    disturbance: NDArray[np.float64] | None  # (N, nq) torque added to the plant input
    noise: NDArray[np.float64] | None  # (N + 1, nq) velocity measurement noise


def simulate(
    plant: Robot,
    controller: Controller,
    trajectory: Trajectory,
    duration: float | None = None,
    *,
    dt: float = 1e-3,
    evaluation: Evaluation = "sampled",
    integrator: Integrator = "rk4",
    substeps: int = 1,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    events: Sequence[Event] = (),
    velocity_noise: float = 0.0,
    torque_limit: ArrayLike | Literal["urdf"] | None = None,
    seed: int | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    divergence_limit: float = DEFAULT_DIVERGENCE_LIMIT,
) -> Results:
    """Simulate ``controller`` driving ``plant`` along ``trajectory``.

    Parameters
    ----------
    plant : Robot
        The true arm. It is not modified (mass-change events act on copies).
    controller : Controller
        Control law; its model of the arm is its own business (exact or not).
    trajectory : Trajectory
        Reference of the controller's output.
    duration : float, optional
        Simulated time [s]; ``trajectory.duration`` by default.
    dt : float
        Sampling period of the controller [s] (1 ms by default, as in the thesis).
    evaluation : {"sampled", "continuous"}
        Zero-order hold of the torque between samples, or the controller evaluated at every
        integrator stage.
    integrator : {"rk4", "rk45"}
        Fixed-step classical Runge-Kutta with ``substeps`` steps per sample, or adaptive
        Dormand-Prince (SciPy's RK45, like Matlab's ode45) restarted at every sample.
    substeps : int
        RK4 steps per sampling period.
    q0, v0 : array_like, shape (nq,), optional
        Initial state [rad, rad/s]; the reference's start (joint-space controllers only)
        and zero by default.
    events : sequence of MassChange, PlantChange, TorqueDisturbance
        Changes of the plant and external torques during the run.
    velocity_noise : float
        Standard deviation of white noise on the measured velocity [rad/s] (tachogenerator).
        Needs ``seed``.
    torque_limit : array_like, shape (nq,), or "urdf", optional
        Symmetric saturation of the applied torque [N m]; ``"urdf"`` uses the model's effort
        limits.
    seed : int, optional
        Seed of the measurement noise; the same seed gives the same run.
    rtol, atol : float
        Tolerances of the adaptive integrator.
    divergence_limit : float
        Runs stop with :class:`SimulationDiverged` when ‖[q; q̇]‖ exceeds this.

    Returns
    -------
    Results
        Histories at the sampling instants 0, dt, ..., duration.

    Raises
    ------
    InvalidArgument
        For inconsistent sizes or non-positive times.
    SimulationDiverged
        If the state or the torque becomes non-finite or the state leaves the limit; the
        error carries the time and the state.
    """
    duration = check_positive("duration", trajectory.duration if duration is None else duration)
    dt = check_positive("dt", dt)
    if evaluation not in ("sampled", "continuous"):
        raise InvalidArgument(f"evaluation must be 'sampled' or 'continuous'; got {evaluation!r}")
    if integrator not in ("rk4", "rk45"):
        raise InvalidArgument(f"integrator must be 'rk4' or 'rk45'; got {integrator!r}")
    if not isinstance(substeps, int) or substeps < 1:
        raise InvalidArgument(f"substeps must be a positive integer; got {substeps!r}")
    if controller.nq != plant.nq:
        raise InvalidArgument(
            f"controller {controller.name!r} drives {controller.nq} joints; "
            f"plant {plant.name!r} has {plant.nq}"
        )
    if trajectory.dimension != controller.output_dimension:
        raise InvalidArgument(
            f"trajectory has dimension {trajectory.dimension}; controller "
            f"{controller.name!r} expects a reference of dimension {controller.output_dimension}"
        )
    samples = round(duration / dt)
    if samples < 1 or abs(samples * dt - duration) > 1e-9 * max(1.0, duration):
        raise InvalidArgument(f"duration ({duration} s) must be a positive multiple of dt ({dt} s)")
    divergence_limit = check_positive("divergence_limit", divergence_limit)
    nq = plant.nq
    time = np.arange(samples + 1) * dt
    if q0 is None and not controller.joint_space:
        raise InvalidArgument(
            f"controller {controller.name!r} tracks a task-space output: give q0, the joint "
            "positions [rad] to start from"
        )
    q = check_vector("q0", trajectory.sample(0.0).position if q0 is None else q0, nq)
    v = check_vector("v0", np.zeros(nq) if v0 is None else v0, nq)
    limit = _torque_limit(plant, torque_limit)
    schedule = _schedule(plant, events, samples, dt, velocity_noise, seed)

    loop = _loop_rk45 if integrator == "rk45" else _loop_rk4
    histories = loop(
        plant,
        controller,
        trajectory,
        time,
        q,
        v,
        evaluation,
        substeps,
        limit,
        schedule,
        (rtol, atol),
        divergence_limit,
    )
    info = {
        "robot": plant.name,
        "robot_source": plant.source,
        "controller": controller.name,
        "dt": dt,
        "duration": duration,
        "evaluation": evaluation,
        "integrator": integrator,
        "substeps": substeps,
        "velocity_noise": velocity_noise,
        "seed": seed,
        "events": [_describe(event) for event in events],
        "joint_space": controller.joint_space,
        "joint_names": plant.joint_names,
        "output_names": plant.joint_names
        if controller.joint_space
        else list(controller.output_labels) or [f"y{i + 1}" for i in range(trajectory.dimension)],
    }
    return Results(time=time.astype(np.float64), **histories, info=info)


def _torque_limit(plant: Robot, torque_limit: ArrayLike | str | None) -> NDArray | None:
    if torque_limit is None:
        return None
    if isinstance(torque_limit, str):
        if torque_limit != "urdf":
            raise InvalidArgument(f"torque_limit must be a vector or 'urdf'; got {torque_limit!r}")
        return check_nonnegative_vector("model.effortLimit", plant.model.effortLimit, plant.nq)
    return check_nonnegative_vector("torque_limit", torque_limit, plant.nq)


def _schedule(
    plant: Robot,
    events: Sequence[Event],
    samples: int,
    dt: float,
    velocity_noise: float,
    seed: int | None,
) -> _Schedule:
    plants: dict[int, Robot] = {}
    current = plant
    disturbance = None
    for event in sorted(
        events, key=lambda e: e.start if isinstance(e, TorqueDisturbance) else e.time
    ):
        if isinstance(event, MassChange | PlantChange):
            index = int(np.ceil(event.time / dt - 1e-9))
            if index <= samples:
                current = event.apply(current)
                plants[index] = current
        elif isinstance(event, TorqueDisturbance):
            if disturbance is None:
                disturbance = np.zeros((samples, plant.nq))
            start = int(np.ceil(event.start / dt - 1e-9))
            stop = int(np.ceil(event.stop / dt - 1e-9))
            disturbance[start:stop] += event.torque_vector(plant.nq)
        else:
            raise InvalidArgument(
                f"events must be MassChange, PlantChange or TorqueDisturbance; got {event!r}"
            )
    noise = None
    velocity_noise = check_positive("velocity_noise", velocity_noise, allow_zero=True)
    if velocity_noise > 0.0:
        if seed is None:
            raise InvalidArgument(
                "velocity_noise needs an explicit seed so that the run can be reproduced"
            )
        noise = np.random.default_rng(seed).normal(0.0, velocity_noise, (samples + 1, plant.nq))
    return _Schedule(plants, disturbance, noise)


def _describe(event: Event) -> dict[str, object]:
    if isinstance(event, MassChange):
        return {"type": "mass_change", "time": event.time, "masses": list(map(float, event.masses))}
    if isinstance(event, PlantChange):
        return {"type": "plant_change", "time": event.time, "masses": event.robot.masses.tolist()}
    return {
        "type": "torque_disturbance",
        "start": event.start,
        "stop": event.stop,
        "torque": np.atleast_1d(np.asarray(event.torque, dtype=float)).tolist(),
    }


def _diverged(t: float, q: NDArray, v: NDArray, what: str) -> SimulationDiverged:
    return SimulationDiverged(
        f"simulation diverged at t = {t:.6g} s ({what}); q = {np.array2string(q, precision=4)}, "
        f"v = {np.array2string(v, precision=4)}. Check the gains, the sample time and the "
        "controller's model, or lower the reference's speed.",
        time=t,
        q=q.copy(),
        v=v.copy(),
    )


def _allocate(samples: int, nq: int, ny: int) -> dict[str, NDArray[np.float64]]:
    shape_q, shape_y = (samples + 1, nq), (samples + 1, ny)
    return {
        "q": np.empty(shape_q),
        "v": np.empty(shape_q),
        "tau": np.empty(shape_q),
        "y": np.empty(shape_y),
    }


def _loop_rk4(
    plant: Robot,
    controller: Controller,
    trajectory: Trajectory,
    time: NDArray,
    q: NDArray,
    v: NDArray,
    evaluation: Evaluation,
    substeps: int,
    limit: NDArray | None,
    schedule: _Schedule,
    tolerances: tuple[float, float],
    divergence_limit: float,
) -> dict[str, NDArray[np.float64]]:
    """Fixed-step RK4 loop.

    The hot path of the library: it does no check or allocation that the bare physics would
    not need (the benchmark holds it to 1.5x a hand-written loop).
    """
    samples = time.shape[0] - 1
    dt = float(time[1] - time[0])
    h = dt / substeps
    continuous = evaluation == "continuous"
    # The reference on the grid of RK4 stage times (spacing h/2) when evaluated
    # continuously, on the sampling instants otherwise.
    grid = np.arange(samples * 2 * substeps + 1) * (h / 2) if continuous else time
    reference = trajectory.sample(grid)
    ref_q, ref_v, ref_a = reference.position, reference.velocity, reference.acceleration
    stride = 2 * substeps if continuous else 1
    record = _allocate(samples, plant.nq, controller.output_dimension)
    out_q, out_v, out_tau, out_y = record["q"], record["v"], record["tau"], record["y"]
    compute, output = controller.compute, controller.output
    model, data = plant.model, plant.data
    aba = pin.aba
    plants, disturbance, noise = schedule.plants, schedule.disturbance, schedule.noise
    bound = divergence_limit**2
    zero = np.zeros(plant.nq)
    controller.reset()

    def law(index: int, k: int, qs: NDArray, vs: NDArray) -> NDArray:
        measured_v = vs if noise is None else vs + noise[k]
        tau = compute(qs, measured_v, ref_q[index], ref_v[index], ref_a[index])
        if limit is not None:
            tau = np.clip(tau, -limit, limit)
        return tau

    for k in range(samples + 1):
        if k in plants:
            model, data = plants[k].model, plants[k].data
        tau = law(k * stride, k, q, v)
        out_q[k], out_v[k], out_tau[k], out_y[k] = q, v, tau, output(q)
        if not float(tau @ tau) < np.inf:
            raise _diverged(float(time[k]), q, v, "the controller returned a non-finite torque")
        if k == samples:
            break
        tau_d = zero if disturbance is None else disturbance[k]
        applied = tau + tau_d
        for step in range(substeps):
            if continuous:
                base = k * stride + 2 * step
                if step > 0:
                    applied = law(base, k, q, v) + tau_d
                a1 = aba(model, data, q, v, applied)
                q2, v2 = q + (0.5 * h) * v, v + (0.5 * h) * a1
                a2 = aba(model, data, q2, v2, law(base + 1, k, q2, v2) + tau_d)
                q3, v3 = q + (0.5 * h) * v2, v + (0.5 * h) * a2
                a3 = aba(model, data, q3, v3, law(base + 1, k, q3, v3) + tau_d)
                q4, v4 = q + h * v3, v + h * a3
                a4 = aba(model, data, q4, v4, law(base + 2, k, q4, v4) + tau_d)
            else:
                a1 = aba(model, data, q, v, applied)
                q2, v2 = q + (0.5 * h) * v, v + (0.5 * h) * a1
                a2 = aba(model, data, q2, v2, applied)
                q3, v3 = q + (0.5 * h) * v2, v + (0.5 * h) * a2
                a3 = aba(model, data, q3, v3, applied)
                q4, v4 = q + h * v3, v + h * a3
                a4 = aba(model, data, q4, v4, applied)
            q = q + (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)
            v = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        if not float(q @ q + v @ v) < bound:
            raise _diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
    return {
        **record,
        "y_desired": ref_q[::stride].copy(),
        "dy_desired": ref_v[::stride].copy(),
        "ddy_desired": ref_a[::stride].copy(),
    }


def _loop_rk45(
    plant: Robot,
    controller: Controller,
    trajectory: Trajectory,
    time: NDArray,
    q: NDArray,
    v: NDArray,
    evaluation: Evaluation,
    substeps: int,
    limit: NDArray | None,
    schedule: _Schedule,
    tolerances: tuple[float, float],
    divergence_limit: float,
) -> dict[str, NDArray[np.float64]]:
    """Adaptive Dormand-Prince (RK45) restarted at each sample, like the thesis's ode45."""
    from scipy.integrate import solve_ivp

    samples = time.shape[0] - 1
    nq = plant.nq
    reference = trajectory.sample(time)
    record = _allocate(samples, nq, controller.output_dimension)
    model, data = plant.model, plant.data
    rtol, atol = tolerances
    controller.reset()

    def law(t: float, qs: NDArray, vs: NDArray, k: int) -> NDArray:
        measured_v = vs if schedule.noise is None else vs + schedule.noise[k]
        if evaluation == "continuous":
            ref = trajectory.sample(t)
            tau = controller.compute(qs, measured_v, ref.position, ref.velocity, ref.acceleration)
        else:
            tau = controller.compute(
                qs,
                measured_v,
                reference.position[k],
                reference.velocity[k],
                reference.acceleration[k],
            )
        return tau if limit is None else np.clip(tau, -limit, limit)

    def dynamics(
        model: pin.Model, data: pin.Data, held: NDArray, tau_d: NDArray, k: int
    ) -> Callable[[float, NDArray], NDArray]:
        def rhs(t: float, x: NDArray) -> NDArray:
            qs, vs = x[:nq], x[nq:]
            applied = law(t, qs, vs, k) + tau_d if evaluation == "continuous" else held
            return np.concatenate([vs, pin.aba(model, data, qs, vs, applied)])

        return rhs

    for k in range(samples + 1):
        if k in schedule.plants:
            model, data = schedule.plants[k].model, schedule.plants[k].data
        tau = law(float(time[k]), q, v, k)
        record["q"][k], record["v"][k], record["tau"][k] = q, v, tau
        record["y"][k] = controller.output(q)
        if not np.all(np.isfinite(tau)):
            raise _diverged(float(time[k]), q, v, "the controller returned a non-finite torque")
        if k == samples:
            break
        tau_d = np.zeros(nq) if schedule.disturbance is None else schedule.disturbance[k]
        solution = solve_ivp(
            dynamics(model, data, tau + tau_d, tau_d, k),
            (float(time[k]), float(time[k + 1])),
            np.concatenate([q, v]),
            method="RK45",
            rtol=rtol,
            atol=atol,
        )
        if not solution.success:
            raise _diverged(float(time[k]), q, v, f"RK45 failed: {solution.message}")
        q, v = solution.y[:nq, -1].copy(), solution.y[nq:, -1].copy()
        if not float(q @ q + v @ v) < divergence_limit**2:
            raise _diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
    return {
        **record,
        "y_desired": reference.position,
        "dy_desired": reference.velocity,
        "ddy_desired": reference.acceleration,
    }
