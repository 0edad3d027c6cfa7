"""Task-space feedback linearization (operational-space control) of a frame, redundant or not.

The output y is a frame's world position p (3) [m], its orientation as the rotation vector
r = log3(R) (3) [rad], or the pose [p; r] (6), with m = dim y ≤ nv joints. With the
frame's Jacobian J (m x nv, linear and world angular rows) and the velocity product J̇ v,
the task acceleration is J q̈ + J̇ v. The law (Khatib's operational-space formulation,
written through one RNEA call) is

    τ = RNEA(q, q̇, a₀) + Jᵀ Λ (w − J̇ q̇ − J a₀),     Λ = (J M⁻¹ Jᵀ)⁻¹,

which equals τ = h + Jᵀ Λ (w − J̇ q̇) + Nᵀ M a₀ with the dynamically consistent null-space
projector Nᵀ = I − Jᵀ J̄ᵀ, J̄ = M⁻¹ Jᵀ Λ. With an exact model the task obeys exactly
J q̈ + J̇ q̇ = w, whatever a₀ (the posture cannot disturb the task), and

- the task's outer loop is w = ÿ_d + K_v ė + K_p e with, for the position rows,
  e = p_d − p, ė = ṗ_d − J_p q̇, and for the orientation rows (world frame)
  e = log3(R_d Rᵀ), ė = ω_d − ω, ÿ_d → ω̇_d, where R_d = exp3(r_d) and ω_d, ω̇_d are the
  world angular velocity and acceleration of the reference rotation vector's motion
  (r_d, ṙ_d, r̈_d);
- the secondary *posture* task is the joint-space acceleration
  a₀ = K_P,null (q_post ⊖ q) − K_D,null q̇ (q_post ⊖ q is Pinocchio's ``difference``: it
  wraps continuous joints). It acts only in the null space of the task, through Nᵀ M a₀:
  it steers the self-motion of a redundant arm (the joints the task leaves free) towards
  the posture and damps it; without a posture, a₀ = −K_D,null q̇ only damps the
  self-motion. Its gains default to ω_n = :data:`DEFAULT_POSTURE_FREQUENCY` with
  critical damping (K_P,null = ω_n², K_D,null = 2 ω_n, per joint).

Near a singularity of J, Λ⁻¹ = J M⁻¹ Jᵀ loses rank: by default the law raises
:class:`~fbl_pin.SingularDecoupling` when cond(Λ⁻¹) exceeds ``max_condition`` (the
"decoupling" matrix it checks is Λ⁻¹, m x m). ``damping=λ²`` instead selects damped least
squares, Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹: the torque stays bounded through the singularity at the
price of a task error that grows as λ² becomes comparable with the smallest eigenvalue of
J M⁻¹ Jᵀ (its units are 1/kg on position rows and 1/(kg m²) on orientation rows, so λ² is
in those units); no singularity check is made then.

Two forms of the same law: :class:`TaskSpaceControl` is the CasADi Function (Pinocchio's
RNEA, M⁻¹ and forward kinematics on symbols; generated C by default), which runs in the
compiled loop and in code generation; :class:`NumericTaskSpaceControl` evaluates it with
numeric Pinocchio (``computeFrameJacobian``, ``getFrameClassicalAcceleration``,
``computeMinverse``, ``rnea``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._validation import check_positive, check_vector
from ..exceptions import InvalidArgument
from ..gains import Gains
from ..lie import check_decoupling
from ..robot import Robot
from ..rotations import exp3_sx, log3_sx, vee
from ..symbolic import symbolic_dynamics
from ..task_kinematics import (
    TASK_DIMENSIONS,
    FrameKinematics,
    TaskOutput,
    check_task_output,
    output_labels,
    task_rows,
)
from .base import Controller, check_gains
from .symbolic_law import LAW_INPUTS, SymbolicLaw

#: Largest cond(J M⁻¹ Jᵀ) the exact law accepts. Λ⁻¹ is J's square weighted by M⁻¹, so this
#: is about the square of FL's 1e3 on A (plus the pose's spread of units, 1/kg against
#: 1/(kg m²)). Measured at 50 random postures within 0.8 rad of Panda's ready posture: at
#: most 144 (hand position) and 2.8e3 (pose); within 0.3 rad of the tests' UR5 posture:
#: 623 (pose).
DEFAULT_MAX_CONDITION = 1e7
#: Default natural frequency of the posture task [rad/s] (critically damped).
DEFAULT_POSTURE_FREQUENCY = 5.0


def default_frame(robot: Robot) -> str:
    """The frame a task-space law controls by default: the model's last frame."""
    return robot.frame_names()[-1]


def _check_frame(robot: Robot, frame: str | None) -> str:
    frame = default_frame(robot) if frame is None else frame
    names = robot.frame_names()
    if not isinstance(frame, str) or frame not in names:
        raise InvalidArgument(f"unknown frame {frame!r}; valid frames are: {', '.join(names)}")
    return frame


def posture_configuration(robot: Robot, posture: ArrayLike) -> NDArray[np.float64]:
    """The configuration (size ``model.nq``) of a posture given per joint (size nv) [rad or m].

    A continuous joint's angle θ becomes its (cos θ, sin θ) (:meth:`Robot.configuration`).

    Raises
    ------
    InvalidArgument
        If ``posture`` is not a finite vector with one entry per joint.
    """
    angles = check_vector("posture", posture, robot.model.nv)
    return np.array(robot.configuration(angles), dtype=float)


class _TaskOptions:
    """The options every task-space law checks and keeps (see :class:`TaskSpaceControl`)."""

    frame: str
    task_output: TaskOutput
    posture: NDArray[np.float64] | None
    posture_gains: Gains
    damping: float | None
    max_condition: float | None
    output_labels: tuple[str, ...]

    def _check_task_options(
        self,
        robot: Any,
        frame: str | None,
        output: Any,
        posture: ArrayLike | None,
        posture_gains: Gains | None,
        damping: float | None,
        max_condition: float,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidArgument(f"robot must be a fbl_pin.Robot; got {type(robot).__name__}")
        self.frame = _check_frame(robot, frame)
        self.task_output: TaskOutput = check_task_output(output)
        nv = robot.model.nv
        dimension = TASK_DIMENSIONS[self.task_output]
        if dimension > nv:
            raise InvalidArgument(
                f"output {self.task_output!r} has {dimension} components but {robot.name!r} "
                f"has only {nv} joints: choose an output with at most as many components as "
                "joints"
            )
        self.posture = None if posture is None else check_vector("posture", posture, nv)
        if posture_gains is None:
            posture_gains = Gains.from_natural_frequency(nv, DEFAULT_POSTURE_FREQUENCY)
        elif not isinstance(posture_gains, Gains) or posture_gains.dimension != nv:
            raise InvalidArgument(
                f"posture_gains must be a fbl_pin.Gains of dimension {nv} (one per joint); got "
                f"{posture_gains!r}"
            )
        self.posture_gains = posture_gains
        self.damping = None if damping is None else check_positive("damping", damping)
        self.max_condition = (
            None if damping is not None else check_positive("max_condition", max_condition)
        )
        self.output_labels = output_labels(self.frame, self.task_output)


class TaskSpaceControl(_TaskOptions, SymbolicLaw):
    """Operational-space feedback linearization of a frame as a CasADi law (see the module).

    Parameters
    ----------
    robot : Robot
        The controller's model of the arm.
    gains : Gains, optional
        Task outer-loop gains, one per output component; ω_n = 10 rad/s, ρ = 1 by default.
    frame : str, optional
        The controlled frame; the model's last frame by default.
    output : {"position", "orientation", "pose"}
        The frame's world position p [m], its rotation vector r = log3(R) [rad], or both
        as [p; r]. The reference's velocity and acceleration are the time derivatives of
        these (ṙ_d, r̈_d for the orientation, not ω_d); build orientation references from
        rotation matrices with :class:`fbl_pin.task_trajectory.OrientationTrajectory`.
    posture : array_like, shape (nv,), optional
        Joint posture of the null-space task [rad or m]; ``None``: the null space is
        only damped.
    posture_gains : Gains, optional
        K_P,null [1/s²] and K_D,null [1/s] of the posture task, one per joint;
        ω_n = 5 rad/s, critically damped by default.
    damping : float, optional
        λ² of damped least squares (units of J M⁻¹ Jᵀ); ``None`` (default) for the exact
        inverse and the singularity check.
    max_condition : float
        Without ``damping``, raise :class:`~fbl_pin.SingularDecoupling` when
        cond(J M⁻¹ Jᵀ) exceeds this.
    compiled : bool
        Evaluate through generated, compiled C (default) or CasADi's virtual machine.

    Raises
    ------
    InvalidArgument
        For an unknown frame or output, an output larger than the number of joints, a
        posture or posture gains of the wrong size, a damping that is not positive.
    """

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        frame: str | None = None,
        output: TaskOutput = "position",
        posture: ArrayLike | None = None,
        posture_gains: Gains | None = None,
        damping: float | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
        compiled: bool = True,
    ):
        self._check_task_options(
            robot, frame, output, posture, posture_gains, damping, max_condition
        )
        frame, output = self.frame, self.task_output
        self.joint_space = False
        m = TASK_DIMENSIONS[output]
        law, output_function, params = self._functions(robot, frame, output)
        super().__init__(
            law,
            output_function,
            robot,
            check_gains(gains, m),
            params,
            "fl-task",
            self.max_condition,
            compiled,
        )

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque [N m]; see :meth:`Controller.compute`.

        The singularity check is :meth:`SymbolicLaw.compute`'s, with a cheap screen first:
        Λ⁻¹ = J M⁻¹ Jᵀ is symmetric positive semi-definite, so cond₂ Λ⁻¹ ≤ (tr Λ⁻¹)^m / det Λ⁻¹
        (λ_max ≤ tr, λ_min ≥ det / λ_max^(m−1)), and det > 0 keeps its sign; for the pose
        (m = 6) cond₂ = λ_max / λ_min from ``eigvalsh``. When that is below half
        ``max_condition`` the state is certainly accepted; otherwise
        ``check_decoupling`` (numpy's SVD) decides, as everywhere else.

        Raises
        ------
        SingularDecoupling
            Without ``damping``, when cond(J M⁻¹ Jᵀ) exceeds ``max_condition``.
        """
        if not self._check:
            return super().compute(q, v, y_desired, dy_desired, ddy_desired)
        law = self._law
        inputs = law.inputs
        inputs[0][:], inputs[1][:] = q, v
        inputs[2][:], inputs[3][:], inputs[4][:] = y_desired, dy_desired, ddy_desired
        law.trigger()
        m = self.output_dimension
        matrix = law.outputs[1].reshape(m, m, order="F")
        if m == 3:  # closed forms on Python floats: a few times cheaper than numpy's calls
            a, b, c, d, e, f, g, h, i = matrix.ravel().tolist()
            determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
            trace = a + e + i
            certain = determinant > 0.0 and trace**m <= 0.5 * self._max_condition * determinant
        else:  # the pose mixes units, the trace bound is loose: symmetric eigenvalues
            eigenvalues = np.linalg.eigvalsh(matrix)
            certain = bool(
                eigenvalues[0] > 0.0
                and eigenvalues[-1] <= 0.5 * self._max_condition * eigenvalues[0]
            )
        if certain:
            self._det_sign = 1.0
        else:
            n = q.shape[0]
            self._state[:n], self._state[n:] = q, v
            self._det_sign = check_decoupling(
                matrix, self._state, self._max_condition, self._det_sign
            )
        return law.outputs[0].copy()

    def _functions(
        self, robot: Robot, frame: str, output: TaskOutput
    ) -> tuple[ca.Function, ca.Function, NDArray[np.float64]]:
        model = robot.model
        dynamics = symbolic_dynamics(model)
        m = TASK_DIMENSIONS[output]
        q, v = ca.SX.sym("q", model.nv), ca.SX.sym("v", model.nv)  # joint angles
        y_d, dy_d, ddy_d = (ca.SX.sym(port, m) for port in ("y_d", "dy_d", "ddy_d"))
        kp, kv = ca.SX.sym("kp", m), ca.SX.sym("kv", m)
        params = ca.SX.sym("params", dynamics.params.shape[0])
        kinematics = FrameKinematics.of(robot, frame, q, v)
        rows = kinematics.rows(output)
        jacobian = kinematics.jacobian[rows, :]
        velocity_product = kinematics.velocity_product[rows]
        twist = ca.mtimes(jacobian, v)
        parts = []
        if output in ("position", "pose"):
            error = y_d[:3] - kinematics.position
            rate_error = dy_d[:3] - twist[:3]
            parts.append(ddy_d[:3] + kv[:3] * rate_error + kp[:3] * error)
        if output in ("orientation", "pose"):
            k = 0 if output == "orientation" else 3
            r, dr, ddr = y_d[k : k + 3], dy_d[k : k + 3], ddy_d[k : k + 3]
            omega_d, domega_d = _angular_reference(r, dr, ddr)
            error = log3_sx(ca.mtimes(exp3_sx(r), kinematics.rotation.T))
            rate_error = omega_d - twist[k : k + 3]
            parts.append(domega_d + kv[k : k + 3] * rate_error + kp[k : k + 3] * error)
        w = ca.vertcat(*parts)
        pg = self.posture_gains
        a0 = -ca.SX(ca.DM(pg.kv)) * v
        if self.posture is not None:
            a0 = a0 + ca.SX(ca.DM(pg.kp)) * dynamics.joint_error(ca.SX(ca.DM(self.posture)), q)
        inverse_mass = dynamics.minv(q, params)
        mobility = ca.mtimes([jacobian, inverse_mass, jacobian.T])  # Λ⁻¹ = J M⁻¹ Jᵀ
        damped = mobility if self.damping is None else mobility + self.damping * ca.SX.eye(m)
        force = ca.solve(damped, w - velocity_product - ca.mtimes(jacobian, a0))
        tau = dynamics.rnea(q, v, a0, params) + ca.mtimes(jacobian.T, force)
        law = ca.Function(
            "fl_task",
            [q, v, y_d, dy_d, ddy_d, kp, kv, params],
            [tau, ca.densify(mobility)],
            list(LAW_INPUTS),
            ["tau", "decoupling"],
        )
        output_function = ca.Function("output", [q], [kinematics.output(output)], ["q"], ["y"])
        return law, output_function, np.asarray(dynamics.params, dtype=float)


def _angular_reference(r: ca.SX, dr: ca.SX, ddr: ca.SX) -> tuple[ca.SX, ca.SX]:
    """World ω_d and ω̇_d of the rotation R_d = exp3(r) moving as (r, ṙ, r̈).

    [ω_d]× = Ṙ_d R_dᵀ with Ṙ_d = (∂R_d/∂r) ṙ; ω̇_d = (∂ω_d/∂r) ṙ + (∂ω_d/∂ṙ) r̈.
    """
    rotation = exp3_sx(r)
    rate = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(rotation), r), dr), 3, 3)
    omega = vee(ca.mtimes(rate, rotation.T))
    domega = ca.mtimes(ca.jacobian(omega, r), dr) + ca.mtimes(ca.jacobian(omega, dr), ddr)
    return omega, domega


class NumericTaskSpaceControl(_TaskOptions, Controller):
    """The law of :class:`TaskSpaceControl`, evaluated with numeric Pinocchio.

    Per sample: ``computeFrameJacobian`` (``LOCAL_WORLD_ALIGNED``: linear and world
    angular rows), ``forwardKinematics`` at zero acceleration and
    ``getFrameClassicalAcceleration`` for J̇ v, ``computeMinverse``, ``difference`` for the
    posture error, and one ``rnea`` for h + M a₀; the orientation error is ``log3``, the
    reference's ω_d, ω̇_d come from SO(3)'s left Jacobian (``exp3``, ``Jexp3``). Same parameters as
    :class:`TaskSpaceControl` (without ``compiled``); :meth:`symbolic` returns that law.
    """

    name = "fl-task"
    joint_space = False

    def __init__(
        self,
        robot: Robot,
        gains: Gains | None = None,
        *,
        frame: str | None = None,
        output: TaskOutput = "position",
        posture: ArrayLike | None = None,
        posture_gains: Gains | None = None,
        damping: float | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
    ):
        self._check_task_options(
            robot, frame, output, posture, posture_gains, damping, max_condition
        )
        output, angles = self.task_output, self.posture
        self.robot = robot
        model = robot.model
        self.nq = model.nv
        self.output_dimension = TASK_DIMENSIONS[output]
        self.gains = check_gains(gains, self.output_dimension)
        self._model, self._data = model, model.createData()
        self._frame_id = model.getFrameId(self.frame)
        self._rows = task_rows(output)
        self._posture_q = None if angles is None else posture_configuration(robot, angles)
        self._zero = np.zeros(model.nv)
        self._state = np.zeros(2 * model.nv)
        self._det_sign = 0.0

    def reset(self) -> None:
        """Forget the sign of det Λ⁻¹ used by the singularity check."""
        self._det_sign = 0.0

    def _placement(self, q: NDArray[np.float64]) -> pin.SE3:
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._frame_id]

    def output(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """y(q): the frame's position [m], rotation vector [rad], or both."""
        placement = self._placement(self.robot.configuration(np.asarray(q, dtype=float)))
        parts = {"position": [placement.translation], "orientation": [pin.log3(placement.rotation)]}
        parts["pose"] = parts["position"] + parts["orientation"]
        return np.concatenate(parts[self.task_output])

    def compute(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        y_desired: NDArray[np.float64],
        dy_desired: NDArray[np.float64],
        ddy_desired: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque [N m]; see :meth:`Controller.compute`.

        Raises
        ------
        SingularDecoupling
            Without ``damping``, when cond(J M⁻¹ Jᵀ) exceeds ``max_condition``.
        """
        model, data, fid = self._model, self._data, self._frame_id
        q = self.robot.configuration(q)  # joint angles -> Pinocchio's configuration
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jacobian = pin.computeFrameJacobian(model, data, q, fid, frame)[self._rows]
        pin.forwardKinematics(model, data, q, v, self._zero)
        placement = pin.updateFramePlacement(model, data, fid)
        acceleration = pin.getFrameClassicalAcceleration(model, data, fid, frame)
        velocity_product = np.concatenate([acceleration.linear, acceleration.angular])[self._rows]
        twist = jacobian @ v
        kp, kv = self.gains.kp, self.gains.kv
        parts = []
        output = self.task_output
        if output in ("position", "pose"):
            error = y_desired[:3] - placement.translation
            rate = dy_desired[:3] - twist[:3]
            parts.append(ddy_desired[:3] + kv[:3] * rate + kp[:3] * error)
        if output in ("orientation", "pose"):
            k = 0 if output == "orientation" else 3
            r, dr, ddr = y_desired[k : k + 3], dy_desired[k : k + 3], ddy_desired[k : k + 3]
            rotation_d = pin.exp3(r)
            omega_d, domega_d = _angular_reference_numeric(r, dr, ddr)
            error = pin.log3(rotation_d @ placement.rotation.T)
            rate = omega_d - twist[k : k + 3]
            parts.append(domega_d + kv[k : k + 3] * rate + kp[k : k + 3] * error)
        w = np.concatenate(parts)
        pg = self.posture_gains
        a0 = -pg.kv * v
        if self._posture_q is not None:
            a0 = a0 + pg.kp * pin.difference(model, q, self._posture_q)
        inverse_mass = pin.computeMinverse(model, data, q)
        mobility = jacobian @ inverse_mass @ jacobian.T
        if self.damping is not None:
            mobility = mobility + self.damping * np.eye(self.output_dimension)
        elif self.max_condition is not None:
            self._state[: model.nv], self._state[model.nv :] = self.robot.angles(q), v
            self._det_sign = check_decoupling(
                mobility, self._state, self.max_condition, self._det_sign
            )
        force = np.linalg.solve(mobility, w - velocity_product - jacobian @ a0)
        return pin.rnea(model, data, q, v, a0) + jacobian.T @ force

    def symbolic(self) -> TaskSpaceControl:
        """The same law as a CasADi Function (Pinocchio on symbols, generated C)."""
        return TaskSpaceControl(
            self.robot,
            self.gains,
            frame=self.frame,
            output=self.task_output,
            posture=self.posture,
            posture_gains=self.posture_gains,
            damping=self.damping,
            max_condition=self.max_condition or DEFAULT_MAX_CONDITION,
        )


def _angular_reference_numeric(
    r: NDArray[np.float64], dr: NDArray[np.float64], ddr: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """ω_d = J_l(r) ṙ and ω̇_d = J_l(r) r̈ + (d/dt J_l(r)) ṙ, world frame.

    J_l is SO(3)'s left Jacobian, Rᵀ-rotated from Pinocchio's right one (``Jexp3``):
    J_l(r) = R J_r(r), R = exp3(r). Its time derivative is taken by a central difference
    along ṙ with step 1e-6 s, accurate to ~1e-12 relative (J_l is smooth), which is all
    the numeric form needs: it is the reference path, not the arm's dynamics.
    """

    def left(vector: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(pin.exp3(vector) @ pin.Jexp3(vector))

    jacobian = left(r)
    step = 1e-6
    rate = (left(r + step * dr) - left(r - step * dr)) / (2.0 * step)
    return jacobian @ dr, jacobian @ ddr + rate @ dr
