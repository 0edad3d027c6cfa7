"""Mid-sample prediction: a sampling option that cancels the zero-order hold's first-order error.

A digital controller computes a torque at each sampling instant t_k = k·dt and the hold
keeps it until t_{k+1}. The plain law (``sampling="zoh"``) evaluates the continuous law
κ(x, r) at the measured state x_k = (q_k, q̇_k) and the reference r(t_k).
:class:`MidSamplePrediction` evaluates the same law at the state and reference *predicted
half a sample ahead*, at t_k + dt/2, so that the held torque is the continuous law's
torque at the middle of the interval it is held over (``sampling="mid-sample"``).

Why the hold's first-order error cancels
----------------------------------------
Let τ_c(t) = κ(x(t), r(t)) be the continuous law along the actual motion. Over one sample
the plant integrates M(q) q̈ + h(q, q̇) = τ with the held τ_k instead of τ_c(t). To first
order in the state, what the hold changes in x_{k+1} is the integral of the torque error
over the interval (its first moment changes q only at O(dt³)):

    Δq̇_k = M⁻¹ ∫_{t_k}^{t_k+dt} (τ_k − τ_c(t)) dt + O(dt³).

Expand τ_c about the middle t_m = t_k + dt/2: τ_c(t) = τ_c(t_m) + τ̇_c·(t − t_m) + O(dt²);
the linear term integrates to zero (the midpoint rule), so the integral is
dt·(τ_k − τ_c(t_m)) + O(dt³).

- Plain hold: τ_k = τ_c(t_k) = τ_c(t_m) − τ̇_c·dt/2 + O(dt²), so every sample leaves an
  error Δq̇_k ≈ −M⁻¹ τ̇_c dt²/2 in the velocity. Summed over the 1/dt samples of a motion
  (and filtered by the closed loop) the tracking error is *first order* in dt: it halves
  when dt halves. The hold acts as a delay of dt/2.
- Mid-sample: τ_k = κ(x̂_m, r(t_m)) with the predicted state x̂_m = x(t_m) + O(dt²), so
  τ_k − τ_c(t_m) = O(dt²), Δq̇_k = O(dt³) per sample and the tracking error is *second
  order*: it falls by 4 when dt halves. In words: the average of the held torque over its
  interval equals the average of the continuous law over the same interval to second
  order.

The prediction
--------------
The state is predicted with the controller's *own* model (never the plant's state):

    a_k = FD_model(q_k, q̇_k, τ_{k−1}),        h = dt/2,
    q̂_m = q_k + q̇_k h + a_k h²/2,    q̂̇_m = q̇_k + a_k h,

with FD_model the model's forward dynamics (Pinocchio's ABA on the :class:`~fbl_pin.Robot`
given) under the torque the law returned at the previous sample. That torque differs
from the one about to be held by O(dt), so a_k is the interval's acceleration to O(dt) and
q̂̇_m is right to O(dt²), as the analysis needs. At the first sample no torque has been
held yet: a_0 = 0 (a one-sample O(dt) torque error, an O(dt²) contribution). A torque
saturation or disturbance applied after the law is not seen by the prediction.

The reference at t_m is extrapolated from the samples the law receives (the simulator
and an embedded loop hand it r(t_k), ṙ(t_k), r̈(t_k)), with the jerk j_k estimated by the
backward difference of the accelerations, (r̈_k − r̈_{k−1})/dt (0 at the first sample):

    r_m = r + ṙ h + r̈ h²/2 + j_k h³/6,   ṙ_m = ṙ + r̈ h + j_k h²/2,   r̈_m = r̈ + j_k h.

r̈_m is then right to O(dt²). Positions are never differenced, so a continuous joint's
reference given wrapped to (−π, π] (a 2π jump) is extrapolated correctly.

Cost: one ABA of the model per sample besides the law. The option needs the sample time
(the controller carries it as :attr:`~fbl_pin.Controller.sample_time`, so the simulator
refuses a run at another dt, and any evaluation but ``"sampled"``). Its CasADi form
(:meth:`MidSamplePrediction.symbolic`) is a stateful law whose state is the previous
torque and reference acceleration, so it also runs in the compiled loop and as generated
C (``fbl_pin.codegen.generate_law(..., sampling="mid-sample")``).

Measured (``tests/test_catalogue.py -s``: CTC and FL on the 24 arms of example-robot-data,
a 1-s quintic of +0.3 rad per joint, ω_n = 20 rad/s, dt = 1 ms): 4.1e-7 … 1.1e-5 rad with
the option, against 1.1e-5 … 4.1e-4 rad under the plain hold. On the SO-100, 1.111e-5,
2.777e-6 and 6.94e-7 rad at 1, 0.5 and 0.25 ms (ratio 4.00 per halving; the plain hold's
4.09e-4, 2.05e-4, 1.03e-4: ratio 2).
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._validation import check_choice, check_positive
from ..exceptions import InvalidArgument
from ..robot import Robot
from .base import Controller

if TYPE_CHECKING:  # CasADi is imported when a CasADi form is built, not with this module
    import casadi as ca

#: The sampled-data options of :func:`~fbl_pin.make_controller`: the plain zero-order hold
#: of the law's torque at the sampling instant, or :class:`MidSamplePrediction`.
Sampling = Literal["zoh", "mid-sample"]
SAMPLINGS: tuple[str, ...] = ("zoh", "mid-sample")


def check_sampling(sampling: object) -> str:
    """Return ``sampling`` if it is one of :data:`SAMPLINGS`.

    Raises
    ------
    InvalidArgument
        Otherwise, naming the choices.
    """
    return check_choice(
        "sampling",
        sampling,
        SAMPLINGS,
        "'zoh': the law at the sampling instant, held; 'mid-sample': the law at the state "
        "and reference predicted half a sample ahead",
    )


class MidSamplePrediction(Controller):
    """A law evaluated at the state and reference predicted half a sample ahead.

    Wraps any :class:`~fbl_pin.Controller` (joint or task space). Each :meth:`compute` at
    t_k predicts the state and the reference at t_k + dt/2 (see the module notes) and
    returns the wrapped law's torque there; held for the sample, it matches the
    continuous law to second order in dt instead of first.

    Parameters
    ----------
    law : Controller
        The law to evaluate (``make_controller(..., sampling="zoh")`` builds it).
    robot : Robot
        The controller's model of the arm, whose forward dynamics predict the state (the
        model handed to :func:`~fbl_pin.make_controller`, never the plant).
    dt : float
        Sample time of the loop [s].

    Attributes
    ----------
    law : Controller
        The wrapped law.
    robot : Robot
        The prediction's model.
    dt : float
        Sample time [s]; also :attr:`sample_time`, so the simulator refuses another dt.

    Raises
    ------
    InvalidArgument
        If ``law`` is not a controller (or already mid-sample, or learns from the states
        it is given, as ``nctc-online`` does), ``robot`` is not a robot with as many joints
        as the law, ``dt`` is not positive, or the law was built for another sample time.
    """

    def __init__(self, law: Controller, robot: Robot, dt: float):
        from .online_retraining import OnlineNeuralComputedTorque  # scipy: not at start-up

        if not isinstance(law, Controller):
            raise InvalidArgument(f"law must be a fbl_pin.Controller; got {type(law).__name__}")
        if isinstance(law, MidSamplePrediction):
            raise InvalidArgument(f"controller {law.name!r} is already evaluated mid-sample")
        if isinstance(law, OnlineNeuralComputedTorque):
            raise InvalidArgument(
                f"controller {law.name!r} learns from the states it is given; evaluated "
                "mid-sample it would learn from predicted ones: use sampling='zoh'"
            )
        if not isinstance(robot, Robot):
            raise InvalidArgument(f"robot must be a fbl_pin.Robot; got {type(robot).__name__}")
        if robot.nq != law.nq:
            raise InvalidArgument(
                f"robot {robot.name!r} has {robot.nq} joints but controller {law.name!r} "
                f"drives {law.nq}; pass the controller's own model"
            )
        self.dt = check_positive("dt", dt)  # [s]
        if law.sample_time is not None and abs(law.sample_time - self.dt) > 1e-12 * self.dt:
            raise InvalidArgument(
                f"controller {law.name!r} was built for dt = {law.sample_time} s; the "
                f"mid-sample prediction was asked for dt = {self.dt} s: use the same dt"
            )
        self.law, self.robot = law, robot
        self.name = f"{law.name}-mid-sample"
        self.nq, self.output_dimension = law.nq, law.output_dimension
        self.joint_space, self.output_labels = law.joint_space, law.output_labels
        self.sample_time = self.dt
        self._model, self._data = robot.model, robot.model.createData()
        self._continuous = robot.has_continuous_joints
        self._previous_tau: NDArray[np.float64] | None = None
        self._previous_ddy: NDArray[np.float64] | None = None

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque [N m] of the law at the state and reference predicted for t_k + dt/2.

        Parameters
        ----------
        q, v : numpy.ndarray, shape (nq,)
            Measured joint positions [rad] and velocities [rad/s] at t_k.
        y_desired, dy_desired, ddy_desired : numpy.ndarray, shape (output_dimension,)
            Reference of the output at t_k, its velocity and acceleration.

        Returns
        -------
        numpy.ndarray, shape (nq,)
            The torque to hold over [t_k, t_k + dt).
        """
        h = 0.5 * self.dt
        if self._previous_tau is None:
            acceleration = np.zeros(self.nq)
        else:
            configuration = self.robot.configuration(q) if self._continuous else q
            acceleration = pin.aba(self._model, self._data, configuration, v, self._previous_tau)
        q_mid = q + h * v + (0.5 * h * h) * acceleration
        v_mid = v + h * acceleration
        if self._previous_ddy is None:
            jerk = np.zeros_like(ddy_desired)
        else:
            jerk = (ddy_desired - self._previous_ddy) / self.dt
        y_mid = y_desired + h * dy_desired + (h * h / 2) * ddy_desired + (h**3 / 6) * jerk
        dy_mid = dy_desired + h * ddy_desired + (h * h / 2) * jerk
        ddy_mid = ddy_desired + h * jerk
        tau = self.law.compute(q_mid, v_mid, y_mid, dy_mid, ddy_mid)
        self._previous_tau = np.array(tau, dtype=float)
        self._previous_ddy = np.array(ddy_desired, dtype=float)
        return tau

    def output(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The wrapped law's output y = h(q) (the measured, not the predicted, one)."""
        return self.law.output(q)

    def symbolic(self) -> Controller:
        """The same prediction and law as a stateful CasADi Function (a :class:`StatefulLaw`).

        The state the Python form keeps between samples becomes the law's explicit
        ``state`` port: the previous torque (nq entries [N m]), the previous reference
        acceleration (output_dimension entries) and a flag that is 0 before the first
        sample and 1 after. The model's forward dynamics are the symbolic kernel's ABA at
        the inertial parameters of ``robot`` (constants of the Function). So the option
        runs in the compiled loop too; the wrapped law must have a CasADi form without a
        state of its own, and its singularity check (``decoupling``) is not carried over.

        Raises
        ------
        InvalidArgument
            If the wrapped law has no CasADi form, or a stateful one.
        """
        # CasADi is loaded only when the form is asked for, as the registry loads each
        # law's module only when it is built.
        from .stateful_law import StatefulLaw
        from .symbolic_law import LAW_INPUTS, symbolic_form

        inner = symbolic_form(self.law)
        if tuple(inner.law.name_in()) != LAW_INPUTS:
            raise InvalidArgument(
                f"controller {self.name!r}: the wrapped law {self.law.name!r} keeps a state "
                "of its own; its mid-sample prediction has no CasADi form (use the Python "
                "loop, or sampling='zoh')"
            )
        nq, ny = self.nq, self.output_dimension
        function = mid_sample_function(inner.law, self.robot, self.dt)
        return StatefulLaw(
            function,
            inner.output_function,
            self.robot,
            inner.gains,
            inner.params,
            np.zeros(nq + ny + 1),
            self.name,
            self.dt,
            mid_sample_state_labels(nq, ny),
            inner.compiled,
        )

    def run_report(self) -> dict[str, Any]:
        """The wrapped law's report, plus ``{"sampling": "mid-sample"}``."""
        return {**self.law.run_report(), "sampling": "mid-sample"}

    def symbolic_version(self) -> Hashable:
        """The wrapped law's version: a retrained network rebuilds the compiled form."""
        return self.law.symbolic_version()

    def reset(self) -> None:
        """Forget the previous sample (and reset the wrapped law)."""
        self.law.reset()
        self._previous_tau = None
        self._previous_ddy = None

    def __repr__(self) -> str:
        return f"MidSamplePrediction({self.law!r}, dt={self.dt})"


def with_sampling(controller: Controller, robot: Robot, dt: float, sampling: str) -> Controller:
    """``controller`` itself (``"zoh"``), or wrapped in :class:`MidSamplePrediction`.

    Raises
    ------
    InvalidArgument
        If ``sampling`` is not one of :data:`SAMPLINGS`, or as :class:`MidSamplePrediction`.
    """
    if check_sampling(sampling) == "zoh":
        return controller
    return MidSamplePrediction(controller, robot, dt)


def mid_sample_state_labels(nq: int, ny: int) -> tuple[str, ...]:
    """Labels of the state of :func:`mid_sample_function`, entry by entry."""
    return (
        *(f"tau_previous[{i}]" for i in range(nq)),
        *(f"ddy_d_previous[{i}]" for i in range(ny)),
        "started",
    )


def mid_sample_function(law: ca.Function, robot: Robot, dt: float) -> ca.Function:
    """A law's CasADi Function evaluated at the predicted mid-sample state and reference.

    Parameters
    ----------
    law : casadi.Function
        (q, v, y_d, dy_d, ddy_d, kp, kv, params) -> (tau, ...), a stateless law.
    robot : Robot
        The model whose forward dynamics (the symbolic kernel's ABA at its inertial
        parameters, baked in as constants) predict the state.
    dt : float
        Sample time [s].

    Returns
    -------
    casadi.Function
        ``<law>_mid_sample(q, v, y_d, dy_d, ddy_d, kp, kv, params, state) -> (tau,
        state_next)``: the prediction of the module notes, with ``state`` = (previous
        torque [N m], previous reference acceleration, started flag: 0 at the first
        sample, 1 after; :func:`mid_sample_state_labels`), all zeros to start.

    Raises
    ------
    InvalidArgument
        If ``law`` lacks the ports of a stateless law, or ``dt`` is not positive.
    """
    import casadi as ca

    from ..symbolic import dynamic_parameters, symbolic_dynamics
    from .stateful_law import STATEFUL_LAW_INPUTS, STATEFUL_LAW_OUTPUTS
    from .symbolic_law import LAW_INPUTS

    dt = check_positive("dt", dt)
    if tuple(law.name_in()) != LAW_INPUTS or law.name_out()[0] != "tau":
        raise InvalidArgument(
            f"law {law.name()!r} has ports {tuple(law.name_in())} -> {tuple(law.name_out())}; "
            f"the mid-sample prediction needs {LAW_INPUTS} -> ('tau', ...)"
        )
    nq, ny, h = int(law.nnz_in(0)), int(law.nnz_in(2)), 0.5 * dt
    q, v, y, dy, ddy, kp, kv, params = law.sx_in()
    state = ca.SX.sym("state", nq + ny + 1)
    tau_previous, ddy_previous, started = state[:nq], state[nq : nq + ny], state[nq + ny]
    dynamics = symbolic_dynamics(robot.model)
    # The prediction uses the law's own model: its parameter port when the law has one of
    # the robot's size (CTC, FL with parameters left as a port), else the robot's values.
    nominal = dynamic_parameters(robot.model)
    model = params if int(params.numel()) == nominal.size else ca.DM(nominal)
    acceleration = started * dynamics.aba(q, v, tau_previous, model)
    jerk = started * (ddy - ddy_previous) / dt
    predicted = [
        q + h * v + (0.5 * h * h) * acceleration,
        v + h * acceleration,
        y + h * dy + (h * h / 2) * ddy + (h**3 / 6) * jerk,
        dy + h * ddy + (h * h / 2) * jerk,
        ddy + h * jerk,
    ]
    tau = law.call([*predicted, kp, kv, params])[0]
    return ca.Function(
        f"{law.name()}_mid_sample",
        [q, v, y, dy, ddy, kp, kv, params, state],
        [tau, ca.vertcat(tau, ddy, ca.SX(1.0))],
        list(STATEFUL_LAW_INPUTS),
        list(STATEFUL_LAW_OUTPUTS),
    )
