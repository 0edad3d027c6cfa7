"""Slotine-Li adaptive computed torque on Pinocchio's inertial-parameter regressor.

With e = q_d − q, the reference velocity q̇_r = q̇_d + Λ e, q̈_r = q̈_d + Λ ė and the
sliding variable s = q̇ − q̇_r = −(ė + Λ e), the law is (Slotine and Li 1987)

    τ = Y_SL(q, q̇, q̇_r, q̈_r) θ̂ − K_D s,        θ̂̇ = −Γ Y_SLᵀ s,

with θ̂ the estimate of the 10 inertial parameters per body. V = ½ sᵀ M s + ½ θ̃ᵀ Γ⁻¹ θ̃
gives V̇ = −sᵀ K_D s ≤ 0: s → 0, hence e → 0, whatever the true parameters (inside the
bounds). The estimate converges to the truth only along the combinations the motion
excites; the others are reported (:meth:`AdaptiveComputedTorque.run_report`).

Sampled at dt, the update is explicit Euler followed by the projection of
:class:`~fbl_pin.controllers.parameter_bounds.ParameterBounds`:
θ̂_{k+1} = P(θ̂_k − dt Γ Y_kᵀ s_k), and the torque at sample k uses the updated estimate,
τ_k = Y_k θ̂_{k+1} − K_D s_k (the a-posteriori form). Its phase lead over using θ̂_k keeps
the sampled adaptation loop stable at rates several times higher: on the thesis arm at
1 ms, the a-priori form drifts onto its bounds from γ = 500, the a-posteriori one from
γ = 3000.

The adaptation gain Γ (symmetric positive definite, shape (10 nb, 10 nb)) is, by default,
diagonal: Γ = γ diag(w²), with w the half-width of each parameter's box and γ
(``adaptation_rate``, 1000 by default: on the thesis mass change, 100 leaves 10x larger
errors and 3000 drives the estimate onto its bounds) one rate for the normalised
parameters θ / w. A diagonal Γ keeps the box projection exact (see the bounds' notes).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._buffered import BufferedFunction
from .._validation import check_positive, check_vector
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from ..symbolic import dynamic_parameters, symbolic_dynamics
from ..symbolic.dynamics import PARAMETERS_PER_BODY
from .base import Controller, check_gains
from .parameter_bounds import ParameterBounds
from .slotine_li import (
    check_regressor_robot,
    identifiability,
    inertia_scale,
    parameter_labels,
    sliding_gains,
    sliding_reference,
    slotine_li_regressor,
    symbolic_slotine_li_torque,
)
from .stateful_law import STATEFUL_LAW_INPUTS, STATEFUL_LAW_OUTPUTS, StatefulLaw, StateHistory

#: Samples between two rows of the estimate trajectory in :meth:`run_report`.
REPORT_STRIDE = 100
#: Default γ of Γ = γ diag(w²) (see the module notes).
DEFAULT_ADAPTATION_RATE = 1000.0


def check_spd(name: str, matrix: ArrayLike, size: int) -> NDArray[np.float64]:
    """``matrix`` as a (size, size) symmetric positive definite array.

    Raises
    ------
    InvalidArgument
        If it has the wrong shape, is not finite, not symmetric (relative 1e-12) or not
        positive definite (its Cholesky factorisation fails).
    """
    try:
        array = np.array(matrix, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"{name} must be a numeric matrix; got {matrix!r}") from error
    if array.shape != (size, size):
        raise InvalidArgument(f"{name} must have shape ({size}, {size}); got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidArgument(f"{name} must be finite")
    scale = np.abs(array).max()
    if np.abs(array - array.T).max() > 1e-12 * scale:
        raise InvalidArgument(
            f"{name} must be symmetric; the largest |Γ - Γᵀ| is {np.abs(array - array.T).max()}"
        )
    try:
        np.linalg.cholesky(array)
    except np.linalg.LinAlgError:
        smallest = float(np.linalg.eigvalsh(array).min())
        raise InvalidArgument(
            f"{name} must be positive definite; its smallest eigenvalue is {smallest}"
        ) from None
    return array


class AdaptiveComputedTorque(Controller, StateHistory):
    """Slotine-Li adaptive computed torque; the parameter estimate is the law's state.

    Parameters
    ----------
    robot : Robot
        The controller's nominal model: its inertial parameters are the initial estimate,
        its kinematics (exact) the regressor's.
    gains : Gains, optional
        Λ = K_p / K_v and K_D = K_v diag M̂(q_neutral) (ω_n = 10 rad/s, ρ = 1 by default:
        Λ = 5 1/s).
    dt : float
        Sample time [s] the update is discretised for.
    adaptation_gain : array_like, shape (10 nb, 10 nb), optional
        Γ, symmetric positive definite; γ diag(w²) by default (module notes).
    adaptation_rate : float
        γ of the default Γ.
    bounds : ParameterBounds, optional
        Box of the estimate; ``ParameterBounds.around(nominal)`` (±100 % of each body's
        scale, mass at least 5 % of the nominal) by default. Must contain the nominal.

    Raises
    ------
    InvalidRobot
        If the regressor cannot represent the robot (see
        ``check_regressor_robot``).
    InvalidArgument
        If Γ is not symmetric positive definite, the bounds exclude the nominal parameters
        or allow a non-positive mass, or a K_v is not positive.
    """

    name = "adaptive"

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        dt: float = 1e-3,
        adaptation_gain: ArrayLike | None = None,
        adaptation_rate: float = DEFAULT_ADAPTATION_RATE,
        bounds: ParameterBounds | None = None,
    ):
        check_regressor_robot(robot, self.name)
        self.robot = robot
        self.nq = self.output_dimension = robot.nq
        self.gains = check_gains(gains, robot.nq)
        self.dt = check_positive("dt", dt)  # [s]
        self.sample_time = self.dt
        self.nominal = dynamic_parameters(robot.model)
        size = self.nominal.size
        if bounds is None:
            bounds = ParameterBounds.around(self.nominal)
        elif not isinstance(bounds, ParameterBounds):
            raise InvalidArgument(f"bounds must be a ParameterBounds; got {type(bounds).__name__}")
        self.bounds = bounds.check(self.nominal)
        if adaptation_gain is None:
            rate = check_positive("adaptation_rate", adaptation_rate)
            half_width = 0.5 * (self.bounds.upper - self.bounds.lower)
            adaptation_gain = np.diag(rate * half_width**2)
        self.adaptation_gain = check_spd("adaptation_gain", adaptation_gain, size)
        self.labels = parameter_labels(robot)
        self._lambda, self._damping = sliding_gains(robot, self.gains.kp, self.gains.kv)
        self._project = BufferedFunction(self.bounds.projection_function())
        self._estimate = self.nominal.copy()
        self.history: list[NDArray[np.float64]] = []
        self._identifiability: dict[str, object] | None = None

    @property
    def estimate(self) -> NDArray[np.float64]:
        """The current estimate θ̂ (a copy), laid out as ``dynamic_parameters``."""
        return self._estimate.copy()

    @property
    def estimated_masses(self) -> NDArray[np.float64]:
        """The bodies' estimated masses [kg]."""
        return self._estimate[::PARAMETERS_PER_BODY].copy()

    def reset(self, estimate: ArrayLike | None = None) -> None:
        """Restart from the nominal parameters, or from ``estimate``; clear the history.

        Raises
        ------
        InvalidArgument
            If ``estimate`` has the wrong size, is not finite or lies outside the bounds.
        """
        if estimate is None:
            value = self.nominal.copy()
        else:
            value = check_vector("estimate", estimate, self.nominal.size)
            if np.any(value < self.bounds.lower) or np.any(value > self.bounds.upper):
                raise InvalidArgument("estimate lies outside the controller's bounds")
        self._estimate = value
        self.history = []

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Adaptive torque [N m]; the estimate advances one sample."""
        e, de = y_desired - q, dy_desired - v
        v_r, a_r, s = sliding_reference(e, de, dy_desired, ddy_desired, v, self._lambda)
        regressor = slotine_li_regressor(self.robot, q, v, v_r, a_r)
        theta = self._estimate
        self.history.append(theta)
        self._project.inputs[0][:] = theta - self.dt * (self.adaptation_gain @ (regressor.T @ s))
        self._project.trigger()
        self._estimate = self._project.outputs[0].copy()
        return regressor @ self._estimate - self._damping * s

    def restore_state_history(self, history: NDArray[np.float64]) -> None:
        """Adopt the estimates of a compiled run (θ̂ at each sample, before its update)."""
        self.history = [np.array(row) for row in history]
        self._estimate = np.array(history[-1])

    def estimate_history(self) -> NDArray[np.float64]:
        """θ̂ at every sample of the last run, shape (samples, 10 nb)."""
        return np.array(self.history) if self.history else np.zeros((0, self.nominal.size))

    def run_report(self) -> dict[str, Any]:
        """Estimates of the last run and which parameters are not identifiable.

        ``estimated_masses`` (at the end), ``estimated_masses_trajectory`` (every
        ``REPORT_STRIDE``-th sample: the trajectory of the mass estimates), ``estimate``
        (every parameter by label) and ``identifiability``
        (``identifiability``: how many combinations of
        θ the regressor can identify, and which parameters have no effect at all, so that
        no motion moves their estimate toward the truth).
        """
        if self._identifiability is None:
            self._identifiability = identifiability(self.robot)
        history = self.estimate_history()[::REPORT_STRIDE, ::PARAMETERS_PER_BODY]
        return {
            "estimated_masses": self.estimated_masses.tolist(),
            "estimated_masses_trajectory": history.tolist(),
            "estimate": dict(zip(self.labels, self._estimate.tolist(), strict=True)),
            "identifiability": self._identifiability,
        }

    def symbolic(self) -> StatefulLaw:
        """The same law as a CasADi Function; its state is θ̂ (module notes)."""
        n = self.nq
        q, v, y_d, dy_d, ddy_d, kp, kv = (ca.SX.sym(port, n) for port in STATEFUL_LAW_INPUTS[:7])
        params = ca.SX.sym("params", 0)
        theta = ca.SX.sym("state", self.nominal.size)
        dynamics = symbolic_dynamics(self.robot.model)
        lam = kp / kv
        damping = kv * ca.DM(inertia_scale(self.robot))
        e, de = y_d - q, dy_d - v
        v_r, a_r, s = sliding_reference(e, de, dy_d, ddy_d, v, lam)
        model_torque = symbolic_slotine_li_torque(dynamics, q, v, v_r, a_r, theta)
        regressor = ca.jacobian(model_torque, theta)
        step = theta - self.dt * (ca.DM(self.adaptation_gain) @ (regressor.T @ s))
        updated = self.bounds.projection(step)
        law = ca.Function(
            "adaptive",
            [q, v, y_d, dy_d, ddy_d, kp, kv, params, theta],
            [regressor @ updated - damping * s, updated],
            list(STATEFUL_LAW_INPUTS),
            list(STATEFUL_LAW_OUTPUTS),
        )
        output = ca.Function("output", [q], [q], ["q"], ["y"])
        return StatefulLaw(
            law,
            output,
            self.robot,
            self.gains,
            np.zeros(0),
            self.nominal,
            self.name,
            self.dt,
            self.labels,
        )
