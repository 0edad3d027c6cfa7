"""A frame's task-space kinematics on CasADi symbols: output, Jacobian and J̇·v.

The frame's world rotation R(q) and translation p(q) come from Pinocchio's forward
kinematics on ``casadi::SX`` (the kernel's ``frame_placement``, evaluated at q ⊕ δ with
Pinocchio's ``integrate``). CasADi's differentiation by the tangent displacement δ at
δ = 0 then gives the Jacobians by the joint velocities v (also where a configuration is
not a vector, e.g. a continuous joint's (cos, sin)):

- linear: ṗ = J_p v with J_p = ∂p(q ⊕ δ)/∂δ;
- angular (world frame): [ω]× = Ṙ Rᵀ with Ṙ = Σᵢ ∂R(q ⊕ δ)/∂δᵢ vᵢ, so ω = J_ω v;
- the velocity product J̇ v = ∂(J(q ⊕ δ) v)/∂δ · v, since q(t + s) = q(t) ⊕ (s v + s² a / 2
  + ...) for revolute, prismatic and continuous joints (their groups commute).

These are the same quantities as Pinocchio's ``getFrameJacobian`` and
``getFrameClassicalAcceleration`` (with a = 0) in ``LOCAL_WORLD_ALIGNED``; the tests
compare both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import casadi as ca

from .exceptions import InvalidArgument
from .robot import Robot
from .rotations import log3_sx, vee
from .symbolic import symbolic_dynamics

#: The task-space outputs of a frame: its position (3), orientation (3) or pose (6).
TaskOutput = Literal["position", "orientation", "pose"]
TASK_OUTPUTS: tuple[str, ...] = get_args(TaskOutput)
#: Size of each output.
TASK_DIMENSIONS: dict[str, int] = {"position": 3, "orientation": 3, "pose": 6}


def check_task_output(output: object) -> TaskOutput:
    """Return ``output`` if it is one of :data:`TASK_OUTPUTS`.

    Raises
    ------
    InvalidArgument
        Otherwise; the message lists the outputs.
    """
    if not isinstance(output, str) or output not in TASK_OUTPUTS:
        raise InvalidArgument(
            f"output must be one of {', '.join(TASK_OUTPUTS)} (a frame's position [m], "
            f"orientation as a rotation vector [rad], or both); got {output!r}"
        )
    return output  # type: ignore[return-value]


def output_labels(frame: str, output: TaskOutput) -> tuple[str, ...]:
    """Names of the output components, with units, for results and plots."""
    position = tuple(f"{frame} {axis} [m]" for axis in "xyz")
    orientation = tuple(f"{frame} r{axis} [rad]" for axis in "xyz")
    return {"position": position, "orientation": orientation, "pose": position + orientation}[
        output
    ]


@dataclass(frozen=True)
class FrameKinematics:
    """One frame's placement, Jacobian and J̇·v as expressions in (q, v).

    Attributes
    ----------
    q, v : casadi.SX
        Symbols of the joint angles (size nv) and the joint velocities (size nv).
    rotation : casadi.SX, shape (3, 3)
        World rotation R(q).
    position : casadi.SX, shape (3,)
        World position p(q) [m].
    jacobian : casadi.SX, shape (6, nv)
        [J_p; J_ω]: linear [m/rad or 1] and world angular [1 or rad/m] velocity Jacobian.
    velocity_product : casadi.SX, shape (6,)
        J̇ v = [p̈; ω̇] at zero joint acceleration [m/s², rad/s²].
    """

    q: ca.SX
    v: ca.SX
    rotation: ca.SX
    position: ca.SX
    jacobian: ca.SX
    velocity_product: ca.SX

    @classmethod
    def of(cls, robot: Robot, frame: str, q: ca.SX, v: ca.SX) -> FrameKinematics:
        """Build the expressions of ``frame`` of ``robot`` in the symbols ``q``, ``v``.

        Raises
        ------
        InvalidArgument
            If the model has no frame of that name (the message lists them).
        """
        dynamics = symbolic_dynamics(robot.model)
        if not isinstance(frame, str) or frame not in dynamics.frame_names:
            raise InvalidArgument(
                f"unknown frame {frame!r}; valid frames are: {', '.join(dynamics.frame_names)}"
            )
        placements = dynamics.frame_placements
        if placements is None:  # pragma: no cover - the kernel always writes it
            raise InvalidArgument("the symbolic kernel has no frame_placement Function")
        index = dynamics.frame_names.index(frame)  # the first, as Model.getFrameId
        displacement = ca.SX.sym("dq", dynamics.nv)
        rotations, positions = placements(q, displacement)
        rotation = rotations[:, 3 * index : 3 * index + 3]
        position = positions[:, index]
        rotation_rate = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(rotation), displacement), v), 3, 3)
        twist = ca.vertcat(
            ca.mtimes(ca.jacobian(position, displacement), v),
            vee(ca.mtimes(rotation_rate, rotation.T)),
        )
        velocity_product = ca.mtimes(ca.jacobian(twist, displacement), v)
        jacobian = ca.jacobian(twist, v)
        at_zero = [displacement], [ca.SX.zeros(dynamics.nv)]
        rotation, position, jacobian, velocity_product = (
            ca.substitute([expression], *at_zero)[0]
            for expression in (rotation, position, jacobian, velocity_product)
        )
        return cls(q, v, rotation, position, jacobian, velocity_product)

    def output(self, output: TaskOutput) -> ca.SX:
        """y(q): position [m], rotation vector log3(R) [rad], or both stacked."""
        parts = {"position": [self.position], "orientation": [log3_sx(self.rotation)]}
        parts["pose"] = parts["position"] + parts["orientation"]
        return ca.vertcat(*parts[output])

    def rows(self, output: TaskOutput) -> slice:
        """Rows of :attr:`jacobian` and :attr:`velocity_product` that ``output`` uses."""
        return task_rows(output)


def task_rows(output: TaskOutput) -> slice:
    """Rows of a frame's 6-row Jacobian ([linear; angular]) that ``output`` uses."""
    return {"position": slice(0, 3), "orientation": slice(3, 6), "pose": slice(0, 6)}[output]
