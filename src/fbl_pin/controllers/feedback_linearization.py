"""Feedback linearization from Lie derivatives (thesis §4.2-4.4, eq. 4.27-4.43)."""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from ..exceptions import InvalidArgument
from ..gains import Gains
from ..lie import ControlAffineSystem, OutputLinearization
from ..robot import Robot
from ..symbolic.dynamics import symbolic_joint_error
from .base import check_gains
from .symbolic_law import LAW_INPUTS, SymbolicLaw

#: Condition number of the decoupling matrix above which the law refuses to act. (For the
#: thesis arm's tip, cond A grows like 0.45 / |q2| near the stretched arm: 1e3 is 0.5 mrad.)
DEFAULT_MAX_CONDITION = 1e3


class FeedbackLinearization(SymbolicLaw):
    """u = A(x)⁻¹ (w − b(x)): the arm's output y = h(x) then obeys ÿ = w.

    A = L_g L_f h is the decoupling matrix and b = L_f² h (thesis eq. 4.29-4.34), both
    from Pinocchio's dynamics on CasADi symbols. The outer linear loop is

    - ``feedforward=True``: w = ÿ_d + K_D ė + K_p e: exact tracking with an exact model
      (for the joint output the law then equals computed torque);
    - ``feedforward=False``: w = K_D ė + K_p e, the thesis's eq. (4.42).

    Parameters
    ----------
    robot : Robot
        The controller's model of the arm (its inertias are the law's parameters).
    gains : Gains, optional
        Outer-loop gains, ω_n = 10 rad/s and ρ = 1 by default.
    feedforward : bool
        Include ÿ_d in the outer loop.
    frame : str, optional
        Control the world position of this frame (task space) instead of the joints.
    axes : sequence of int, optional
        Components of the frame position that form the output (0 = x, 1 = y, 2 = z), as
        many as joints. Default: the first ``nq`` of (x, z, y), since the thesis arm moves
        in the x-z plane.
    max_condition : float
        In task space, raise :class:`~fbl_pin.SingularDecoupling` when cond(A) exceeds
        this or det A changes sign between samples (a singularity crossed). For the joint
        output A = M⁻¹ is always invertible and is not checked.
    compiled : bool
        Evaluate the law through generated, compiled C (the default: on UR5 and Panda it
        costs about what numeric computed torque does, against 10x more in CasADi's
        virtual machine); ``False`` needs no C compiler.

    Raises
    ------
    CompilationError
        With ``compiled=True``, if no C compiler is found or it fails.
    """

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        feedforward: bool = True,
        frame: str | None = None,
        axes: Sequence[int] | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
        compiled: bool = True,
    ):
        system = ControlAffineSystem.from_robot(robot)
        if frame is None:
            output = system.joint_output()
        else:
            output = system.frame_output(frame, [0, 2, 1][: robot.nq] if axes is None else axes)
        if output.shape[0] != robot.nq:
            raise InvalidArgument(
                f"feedback linearization needs as many outputs as joints: the output has "
                f"{output.shape[0]} components, {robot.name!r} has {robot.nq} joints; for "
                "fewer outputs than joints (a redundant arm) use the operational-space law, "
                "make_controller('fl-task', robot, output='position') or TaskSpaceControl"
            )
        self.linearization = OutputLinearization.of(system, output)
        if max(self.linearization.relative_degree) > 2:
            raise InvalidArgument(
                f"relative degree {self.linearization.relative_degree} > 2 is not supported"
            )
        self.feedforward, self.frame = feedforward, frame
        self.joint_space = frame is None
        if frame is not None:
            self.output_labels = tuple(
                f"{frame} {'xyz'[axis]} [m]"
                for axis in ([0, 2, 1][: robot.nq] if axes is None else axes)
            )
        name = ("fl" if feedforward else "fl-thesis") if frame is None else "fl-task"
        gains = check_gains(gains, robot.nq)
        super().__init__(
            self._law_function(name.replace("-", "_")),
            ca.Function("output", [system.q], [output], ["q"], ["y"]),
            robot,
            gains,
            system.nominal_params,
            name,
            max_condition if frame is not None else None,
            compiled,
        )

    def _law_function(self, name: str) -> ca.Function:
        lin = self.linearization
        system = lin.system
        m = lin.h.shape[0]
        y_d, dy_d, ddy_d = (ca.SX.sym(port, m) for port in ("y_d", "dy_d", "ddy_d"))
        kp, kv = ca.SX.sym("kp", m), ca.SX.sym("kv", m)
        if self.joint_space:  # on the configuration space: a continuous joint's angle wraps
            error = symbolic_joint_error(system.robot.continuous_joints, y_d, lin.h)
        else:
            error = y_d - lin.h
        rows = []
        for i, degree in enumerate(lin.relative_degree):
            if degree == 1:  # ẏ = w: a first-order outer loop
                rows.append(dy_d[i] + kp[i] * error[i])
            else:  # ÿ = w, with ẏ = L_f h
                derivative_error = dy_d[i] - lin.lie_f[1][i]
                feedforward = ddy_d[i] if self.feedforward else 0.0
                rows.append(feedforward + kv[i] * derivative_error + kp[i] * error[i])
        w = ca.vertcat(*rows)
        tau = ca.solve(lin.decoupling, w - lin.drift)
        return ca.Function(
            name,
            [system.q, system.v, y_d, dy_d, ddy_d, kp, kv, system.params],
            [tau, lin.decoupling],
            list(LAW_INPUTS),
            ["tau", "decoupling"],
        )
