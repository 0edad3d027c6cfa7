"""Spong's robust computed torque on the Slotine-Li regressor, with a boundary layer.

With e = q_d − q, q̇_r = q̇_d + Λ e, q̈_r = q̈_d + Λ ė, s = q̇ − q̇_r and the regressor
Y = Y_SL(q, q̇, q̇_r, q̈_r) of :mod:`fbl_pin.controllers.slotine_li` (Spong 1992, "On the
robust control of robot manipulators"):

    τ = Y (θ₀ + u) − K_D s,    w = Yᵀ s,    u = −ρ w / max(‖w‖, ε).

θ₀ are the nominal parameters (the ``params`` port), and the **stated uncertainty bound**
is ‖θ − θ₀‖ ≤ ρ = δ ‖θ₀‖: every plant whose bodies are the nominal ones with their
densities scaled by factors in [1 − δ, 1 + δ] (mass changes of ±δ on each link, the
thesis's 2 → 2.5 kg, 3 → 1 kg being δ = 2/3) satisfies it. δ = 0.7 by default.

**Error bound.** V = ½ sᵀ M s obeys V̇ = −sᵀ K_D s + wᵀ (u − (θ − θ₀)) ≤ −k ‖s‖² + ρ ε / 4
(k = min K_D; outside the layer ‖w‖ > ε the robust term cancels the worst case exactly, and
inside it the quadratic −ρ‖w‖²/ε + ρ‖w‖ peaks at ρε/4). From s(0) = 0 (a run starting on
the reference at rest), V never exceeds ½ λ̄ ρε/(4k), hence

    ‖s(t)‖ ≤ s̄ = sqrt(κ ρ ε / (4 k)),    |e_i(t)| ≤ s̄ / Λ_i    for all t,

with κ = λ̄/λ̲ the ratio of the largest to the smallest eigenvalue of the true M over the
motion; for density scalings in [1 − δ, 1 + δ], κ ≤ (1 + δ)/(1 − δ) · λ̄₀/λ̲₀ of the nominal
M (:meth:`RobustComputedTorque.error_bound`).

**Chattering.** Outside the layer the robust term is a unit vector times ρ (a discontinuous
switch on the direction of w in continuous time); inside, it is linear with gain ρ/ε,
so the torque is continuous and there is no chattering in continuous time. Sampled at dt,
the layer behaves as a damping ρ YYᵀ/ε held over dt: it stays smooth as long as
dt ρ ‖Y‖²/ε is below about λ̲(M); a smaller ε tightens the bound above (∝ √ε) until that
limit, beyond which the torque alternates from sample to sample, and the loop diverges
further on. The default ε is that limit for the arm and dt, ε = dt ρ ȳ² / (2 λ̲), with ȳ² the
largest ‖Y‖₂² and λ̲ the smallest eigenvalue of M̂ at 100 seeded states (positions over a
turn, velocities within 1 rad/s): 3.4 N m rad/s on the thesis's arm at 1 ms, far larger
on UR5 and Panda, whose light wrists make λ̲ small.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._validation import check_positive
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..robot import Robot
from ..symbolic import dynamic_parameters, symbolic_dynamics
from .base import Controller, check_gains
from .slotine_li import (
    check_regressor_robot,
    inertia_scale,
    sliding_gains,
    sliding_reference,
    slotine_li_regressor,
    symbolic_slotine_li_torque,
)
from .symbolic_law import LAW_INPUTS, SymbolicLaw

#: Default relative uncertainty δ of each body's density (ρ = δ ‖θ₀‖).
DEFAULT_UNCERTAINTY = 0.7
#: States at which the default boundary layer is sized (see :func:`default_boundary_layer`).
_LAYER_PROBES = 100


class RobustComputedTorque(Controller):
    """Spong's robust Slotine-Li law with a boundary layer; no state, no adaptation.

    Parameters
    ----------
    robot : Robot
        The nominal model θ₀ (and the exact kinematics).
    gains : Gains, optional
        Λ = K_p / K_v, K_D = K_v diag M̂(q_neutral) (ω_n = 10 rad/s, ρ = 1 by default).
    uncertainty : float
        δ in (0, 1): the bodies' densities may be off by a factor in [1 − δ, 1 + δ].
    boundary_layer : float, optional
        ε > 0 [N m rad/s]; by default the sampled stability limit (module notes).
    dt : float
        Sample time [s] the default ε is sized for.

    Raises
    ------
    InvalidRobot
        If the regressor cannot represent the robot.
    InvalidArgument
        If δ is not in (0, 1), ε is not positive or a K_v is not positive.
    """

    name = "robust"

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        uncertainty: float = DEFAULT_UNCERTAINTY,
        boundary_layer: float | None = None,
        dt: float = 1e-3,
    ):
        check_regressor_robot(robot, self.name)
        self.robot = robot
        self.nq = self.output_dimension = robot.nq
        self.gains = check_gains(gains, robot.nq)
        delta = check_positive("uncertainty", uncertainty)
        if delta >= 1.0:
            raise InvalidArgument(
                f"uncertainty must be below 1 (a density factor 1 - δ must stay positive); "
                f"got {delta}"
            )
        self.uncertainty = delta
        self.nominal = dynamic_parameters(robot.model)
        self.rho = delta * float(np.linalg.norm(self.nominal))
        if boundary_layer is None:
            boundary_layer = default_boundary_layer(robot, self.rho, check_positive("dt", dt))
        self.boundary_layer = check_positive("boundary_layer", boundary_layer)
        self._lambda, self._damping = sliding_gains(robot, self.gains.kp, self.gains.kv)

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Robust torque [N m]; see :meth:`Controller.compute`."""
        e, de = y_desired - q, dy_desired - v
        v_r, a_r, s = sliding_reference(e, de, dy_desired, ddy_desired, v, self._lambda)
        regressor = slotine_li_regressor(self.robot, q, v, v_r, a_r)
        w = regressor.T @ s
        u = -self.rho * w / max(float(np.sqrt(w @ w)), self.boundary_layer)
        return regressor @ (self.nominal + u) - self._damping * s

    def error_bound(self, configurations: ArrayLike) -> NDArray[np.float64]:
        """The stated bound on ``|e_i|`` [rad] for every plant within the uncertainty.

        Parameters
        ----------
        configurations : array_like, shape (k, nq)
            Joint positions covering the motion, where the nominal M's eigenvalues are
            taken (for the two-link arm, M depends on q2 only: a grid of q2 over a turn
            covers every motion).

        Returns
        -------
        numpy.ndarray, shape (nq,)
            s̄ / Λ_i (module notes), valid from a start on the reference at rest, in
            continuous time; the sampled loop adds an O(dt) deviation.
        """
        points = np.atleast_2d(np.asarray(configurations, dtype=float))
        if points.ndim != 2 or points.shape[1] != self.nq or not np.all(np.isfinite(points)):
            raise InvalidArgument(
                f"configurations must be a finite (k, {self.nq}) array; got shape {points.shape}"
            )
        largest, smallest = 0.0, np.inf
        for q in points:
            values = np.linalg.eigvalsh(np.array(pin.crba(self.robot.model, self.robot.data, q)))
            largest, smallest = max(largest, values[-1]), min(smallest, values[0])
        delta = self.uncertainty
        kappa = (1 + delta) / (1 - delta) * largest / smallest
        s_bar = np.sqrt(kappa * self.rho * self.boundary_layer / (4 * self._damping.min()))
        return s_bar / self._lambda

    def symbolic(self) -> SymbolicLaw:
        """The same law on CasADi symbols (Pinocchio's RNEA on SX); θ₀ is ``params``."""
        n = self.nq
        q, v, y_d, dy_d, ddy_d, kp, kv = (ca.SX.sym(port, n) for port in LAW_INPUTS[:7])
        params = ca.SX.sym("params", self.nominal.size)
        dynamics = symbolic_dynamics(self.robot.model)
        lam = kp / kv
        damping = kv * ca.DM(inertia_scale(self.robot))
        e, de = y_d - q, dy_d - v
        v_r, a_r, s = sliding_reference(e, de, dy_d, ddy_d, v, lam)
        model_torque = symbolic_slotine_li_torque(dynamics, q, v, v_r, a_r, params)
        regressor = ca.jacobian(model_torque, params)
        w = regressor.T @ s
        u = -self.rho * w / ca.fmax(ca.norm_2(w), self.boundary_layer)
        law = ca.Function(
            "robust",
            [q, v, y_d, dy_d, ddy_d, kp, kv, params],
            [model_torque + regressor @ u - damping * s],
            list(LAW_INPUTS),
            ["tau"],
        )
        output = ca.Function("output", [q], [q], ["q"], ["y"])
        return SymbolicLaw(law, output, self.robot, self.gains, self.nominal, self.name)


def default_boundary_layer(robot: Robot, rho: float, dt: float) -> float:
    """ε = dt ρ ȳ² / (2 λ̲): the boundary layer at the sampled stability limit [N m rad/s].

    Inside the layer the robust term is a damping ρ Y Yᵀ / ε, and a damping D held over
    dt stays stable while dt λ_max(M⁻¹ D) < 2; λ_max(M⁻¹ Y Yᵀ) ≤ ‖Y‖² / λ_min(M).
    """
    rng = np.random.default_rng(0)
    largest, smallest = 0.0, np.inf
    for _ in range(_LAYER_PROBES):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        v, v_r, a_r = rng.uniform(-1.0, 1.0, (3, robot.nq))
        regressor = slotine_li_regressor(robot, q, v, v_r, a_r)
        largest = max(largest, float(np.linalg.norm(regressor, 2)) ** 2)
        mass = np.array(pin.crba(robot.model, robot.data, q))
        smallest = min(smallest, float(np.linalg.eigvalsh(mass)[0]))
    return dt * rho * largest / (2.0 * smallest)
