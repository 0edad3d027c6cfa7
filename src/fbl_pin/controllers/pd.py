"""Joint-space PD control, with or without gravity compensation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..gains import Gains
from ..robot import Robot
from ..symbolic import symbolic_dynamics
from ..symbolic.dynamics import symbolic_joint_error
from .base import Controller, check_gains
from .symbolic_law import LAW_INPUTS, SymbolicLaw, parameter_free_law


class PD(Controller):
    """τ = K_p e + K_v ė (+ Ĝ(q) with gravity compensation), e = q_d − q.

    Parameters
    ----------
    robot : Robot
        The controller's model of the arm (only its size is used without gravity
        compensation; its gravity torque otherwise).
    gains : Gains, optional
        PD gains; ω_n = 10 rad/s, ρ = 1 by default (K_p = 100, K_v = 20).
    gravity_compensation : bool
        Add the estimated gravity torque Ĝ(q) from ``robot``.
    """

    def __init__(
        self, robot: Robot, gains: Gains | None = None, gravity_compensation: bool = False
    ):
        self.robot = robot
        self.nq = self.output_dimension = robot.nq
        self.gains = check_gains(gains, robot.nq)
        self.gravity_compensation = gravity_compensation
        self.name = "pd-gravity" if gravity_compensation else "pd"
        self._model, self._data = robot.model, robot.data

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """PD torque [N m]; see :meth:`Controller.compute`."""
        error = self.robot.joint_error(y_desired, q)  # wraps a continuous joint's angle
        tau = self.gains.kp * error + self.gains.kv * (dy_desired - v)
        if self.gravity_compensation:
            configuration = self.robot.configuration(q)
            tau += pin.computeGeneralizedGravity(self._model, self._data, configuration)
        return tau

    def symbolic(self) -> SymbolicLaw:
        """The same law on CasADi symbols (the gravity torque from Pinocchio on SX)."""
        n = self.nq
        q, v, y_d, dy_d, ddy_d, kp, kv = (ca.SX.sym(port, n) for port in LAW_INPUTS[:7])
        tau = kp * symbolic_joint_error(self.robot.continuous_joints, y_d, q) + kv * (dy_d - v)
        ports = [q, v, y_d, dy_d, ddy_d, kp, kv]
        if not self.gravity_compensation:
            return parameter_free_law(self.name, ports, tau, self.gains)

        dynamics = symbolic_dynamics(self.robot.model)
        params = ca.SX.sym("params", dynamics.params.shape[0])
        law = ca.Function(
            "pd_gravity",
            [*ports, params],
            [tau + dynamics.gravity(q, params)],
            list(LAW_INPUTS),
            ["tau"],
        )
        output = ca.Function("output", [q], [q], ["q"], ["y"])
        return SymbolicLaw(law, output, self.robot, self.gains, dynamics.params, self.name)
