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
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._validation import check_positive
from .controllers.base import Controller
from .events import Event
from .exceptions import InvalidArgument
from .results import Results
from .robot import Robot
from .run_setup import DEFAULT_DIVERGENCE_LIMIT, RunSetup, diverged, prepare_run, run_info
from .trajectory import Trajectory

Evaluation = Literal["sampled", "continuous"]
Integrator = Literal["rk4", "rk45"]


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
    if evaluation not in ("sampled", "continuous"):
        raise InvalidArgument(f"evaluation must be 'sampled' or 'continuous'; got {evaluation!r}")
    if integrator not in ("rk4", "rk45"):
        raise InvalidArgument(f"integrator must be 'rk4' or 'rk45'; got {integrator!r}")
    rtol, atol = check_positive("rtol", rtol), check_positive("atol", atol)
    setup = prepare_run(
        plant,
        controller,
        trajectory,
        duration,
        dt=dt,
        substeps=substeps,
        q0=q0,
        v0=v0,
        events=events,
        velocity_noise=velocity_noise,
        torque_limit=torque_limit,
        seed=seed,
        divergence_limit=divergence_limit,
    )
    if controller.sample_time is not None and evaluation != "sampled":
        raise InvalidArgument(
            f"controller {controller.name!r} learns from its samples: it needs "
            "evaluation='sampled' (one call per sample)"
        )
    if integrator == "rk45":
        histories = _loop_rk45(plant, controller, trajectory, setup, evaluation, (rtol, atol))
    else:
        histories = _loop_rk4(plant, controller, trajectory, setup, evaluation)
    info = run_info(
        setup,
        plant,
        controller,
        trajectory,
        events,
        evaluation=evaluation,
        integrator=integrator,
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


def _loop_rk4(
    plant: Robot,
    controller: Controller,
    trajectory: Trajectory,
    setup: RunSetup,
    evaluation: Evaluation,
) -> dict[str, NDArray[np.float64]]:
    """Fixed-step RK4 loop.

    The hot path of the library: it does no check or allocation that the bare physics would
    not need (the benchmark holds it to 1.5x a hand-written loop).
    """
    time, samples, q, v, limit = setup.time, setup.samples, setup.q0, setup.v0, setup.torque_limit
    substeps = setup.substeps
    h = setup.dt / substeps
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
    plants, disturbance, noise = setup.plants, setup.disturbance, setup.noise
    bound = setup.divergence_limit**2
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
            raise diverged(float(time[k]), q, v, "the controller returned a non-finite torque")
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
            raise diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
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
    setup: RunSetup,
    evaluation: Evaluation,
    tolerances: tuple[float, float],
) -> dict[str, NDArray[np.float64]]:
    """Adaptive Dormand-Prince (RK45) restarted at each sample, like the thesis's ode45."""
    from scipy.integrate import solve_ivp

    time, samples, q, v, limit = setup.time, setup.samples, setup.q0, setup.v0, setup.torque_limit
    nq = plant.nq
    reference = trajectory.sample(time)
    record = _allocate(samples, nq, controller.output_dimension)
    model, data = plant.model, plant.data
    rtol, atol = tolerances
    controller.reset()

    def law(t: float, qs: NDArray, vs: NDArray, k: int) -> NDArray:
        measured_v = vs if setup.noise is None else vs + setup.noise[k]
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
        if k in setup.plants:
            model, data = setup.plants[k].model, setup.plants[k].data
        tau = law(float(time[k]), q, v, k)
        record["q"][k], record["v"][k], record["tau"][k] = q, v, tau
        record["y"][k] = controller.output(q)
        if not np.all(np.isfinite(tau)):
            raise diverged(float(time[k]), q, v, "the controller returned a non-finite torque")
        if k == samples:
            break
        tau_d = np.zeros(nq) if setup.disturbance is None else setup.disturbance[k]
        solution = solve_ivp(
            dynamics(model, data, tau + tau_d, tau_d, k),
            (float(time[k]), float(time[k + 1])),
            np.concatenate([q, v]),
            method="RK45",
            rtol=rtol,
            atol=atol,
        )
        if not solution.success:
            raise diverged(float(time[k]), q, v, f"RK45 failed: {solution.message}")
        q, v = solution.y[:nq, -1].copy(), solution.y[nq:, -1].copy()
        if not float(q @ q + v @ v) < setup.divergence_limit**2:
            raise diverged(float(time[k + 1]), q, v, "the state is non-finite or out of range")
    return {
        **record,
        "y_desired": reference.position,
        "dy_desired": reference.velocity,
        "ddy_desired": reference.acceleration,
    }
