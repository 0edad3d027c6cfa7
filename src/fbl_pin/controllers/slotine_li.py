"""The Slotine-Li regressor Y(q, q̇, q̇_r, q̈_r): M(q) q̈_r + C(q, q̇) q̇_r + g(q) = Y θ.

Both forms come from Pinocchio, numerically from its joint-torque regressor
(``pinocchio.computeJointTorqueRegressor``, Y_P(q, v, a) θ = M a + c(q, v) + g) and
symbolically from its RNEA on CasADi symbols (linear in the inertial parameters θ, 10 per
body in the order of :func:`~fbl_pin.symbolic.dynamic_parameters`).

With the Christoffel-consistent Coriolis matrix (the one for which Ṁ − 2C is skew, as
``pinocchio.computeCoriolisMatrix``), C(q, x) y is symmetric and bilinear in (x, y), so
the quadratic c(x) = C(q, x) x gives C(q, q̇) q̇_r = ½ [c(q̇ + q̇_r) − c(q̇) − c(q̇_r)] and

    Y_SL = Y_P(q, 0, q̈_r) + ½ [Y_P(q, q̇ + q̇_r, 0) − Y_P(q, q̇, 0) − Y_P(q, q̇_r, 0)
           + Y_P(q, 0, 0)]

(the last term restores the gravity counted thrice with a minus and once with a plus).
``tests/test_adaptive.py`` checks this against ``pinocchio.computeCoriolisMatrix``.
"""

from __future__ import annotations

from typing import TypeVar

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InvalidArgument, InvalidRobot
from ..robot import Robot
from ..symbolic import SymbolicDynamics, dynamic_parameters
from ..symbolic.dynamics import PARAMETERS_PER_BODY

#: Names of a body's ten dynamic parameters (Pinocchio's ``toDynamicParameters`` order).
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")

#: States at which :func:`check_regressor_robot` and :func:`identifiability` probe the model.
_PROBES = 60


def parameter_labels(robot: Robot) -> tuple[str, ...]:
    """``"<joint>.<parameter>"`` for every dynamic parameter, in the order of θ."""
    model = robot.model
    return tuple(
        f"{model.names[joint]}.{name}"
        for joint in range(1, model.njoints)
        for name in PARAMETER_NAMES
    )


def slotine_li_regressor(
    robot: Robot,
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    v_r: NDArray[np.float64],
    a_r: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Y_SL(q, q̇, q̇_r, q̈_r), shape (nq, 10 nbodies), from Pinocchio's torque regressor.

    Parameters
    ----------
    robot : Robot
        The model (its kinematics; the inertias are what Y multiplies).
    q, v : numpy.ndarray, shape (nq,)
        Joint positions [rad] and velocities [rad/s].
    v_r, a_r : numpy.ndarray, shape (nq,)
        Reference velocity [rad/s] and acceleration [rad/s²].
    """
    model, data = robot.model, robot.data
    zero = np.zeros(robot.nq)
    regressor = pin.computeJointTorqueRegressor

    def y(qs: NDArray, vs: NDArray, a: NDArray) -> NDArray:
        return np.array(regressor(model, data, qs, vs, a))

    inertial = y(q, zero, a_r)
    coriolis = y(q, v + v_r, zero) - y(q, v, zero) - y(q, v_r, zero) + y(q, zero, zero)
    return inertial + 0.5 * coriolis


def symbolic_slotine_li_torque(
    dynamics: SymbolicDynamics, q: ca.SX, v: ca.SX, v_r: ca.SX, a_r: ca.SX, theta: ca.SX
) -> ca.SX:
    """Y_SL(q, q̇, q̇_r, q̈_r) θ on CasADi symbols, from Pinocchio's RNEA on SX.

    ``ca.jacobian`` of the result with respect to ``theta`` is Y_SL itself (the RNEA is
    linear in the inertial parameters).
    """
    zero = ca.SX.zeros(dynamics.nv)
    rnea = dynamics.rnea
    coriolis = (
        rnea(q, v + v_r, zero, theta)
        - rnea(q, v, zero, theta)
        - rnea(q, v_r, zero, theta)
        + rnea(q, zero, zero, theta)
    )
    return rnea(q, zero, a_r, theta) + 0.5 * coriolis


def check_regressor_robot(robot: Robot, law: str) -> None:
    """Refuse a model whose dynamics the regressor Y θ does not represent.

    The regressor covers the rigid-body inertias only: a fixed-base arm without continuous
    joints (whose Pinocchio configuration is (cos, sin), not an angle) and without
    rotor inertia (``model.armature``), which RNEA adds but Y θ does not.

    Raises
    ------
    InvalidRobot
        If the model is not such an arm, or Y θ differs from Pinocchio's RNEA.
    """
    model = robot.model
    if robot.has_continuous_joints:
        raise InvalidRobot(
            f"controller {law!r} needs a regressor in joint angles: robot {robot.name!r} has "
            "continuous (unbounded revolute) joints, whose Pinocchio configuration is "
            "(cos, sin) rather than an angle; use an arm with bounded revolute and "
            "prismatic joints"
        )
    if np.any(np.asarray(model.armature) != 0.0):
        raise InvalidRobot(
            f"controller {law!r}: robot {robot.name!r} has rotor inertia (armature "
            f"{np.asarray(model.armature).tolist()}), which the inertial-parameter regressor "
            "does not contain; set the armature to zero in the controller's model"
        )
    theta = dynamic_parameters(model)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, v, a = (rng.uniform(-1.0, 1.0, robot.nq) for _ in range(3))
        tau = pin.rnea(model, robot.data, q, v, a)
        predicted = np.array(pin.computeJointTorqueRegressor(model, robot.data, q, v, a)) @ theta
        if not np.allclose(predicted, tau, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(tau).max())):
            raise InvalidRobot(
                f"controller {law!r}: the torque regressor of robot {robot.name!r} does not "
                f"reproduce its inverse dynamics (Y θ = {predicted}, RNEA = {tau}); the model "
                "has effects outside the rigid-body inertias"
            )


def identifiability(robot: Robot, *, seed: int = 0) -> dict[str, object]:
    """Which inertial parameters the regressor can identify, probed at random states.

    Y_P is stacked at ``60`` states drawn uniformly in [−π, π] (positions) and [−2, 2]
    (velocities, accelerations); the rank of the stack is the number of identifiable
    (base) combinations of θ.

    Returns
    -------
    dict
        ``parameters`` (count), ``identifiable_combinations`` (rank),
        ``unidentifiable_combinations`` (count minus rank) and ``no_effect`` (labels of the
        parameters whose column is zero at every probe: nothing in the torque depends on
        them, so no excitation can move their estimate toward the truth).

    Raises
    ------
    InvalidRobot
        If the robot is not one the regressor represents (see
        :func:`check_regressor_robot`).
    """
    check_regressor_robot(robot, "identifiability")
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(_PROBES):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        v, a = rng.uniform(-2.0, 2.0, (2, robot.nq))
        rows.append(np.array(pin.computeJointTorqueRegressor(robot.model, robot.data, q, v, a)))
    stack = np.vstack(rows)
    scale = np.abs(stack).max() or 1.0
    singular = np.linalg.svd(stack / scale, compute_uv=False)
    rank = int(np.count_nonzero(singular > 1e-10 * singular[0])) if singular.size else 0
    labels = parameter_labels(robot)
    no_effect = [labels[i] for i in range(stack.shape[1]) if not np.any(stack[:, i])]
    return {
        "parameters": int(stack.shape[1]),
        "identifiable_combinations": rank,
        "unidentifiable_combinations": int(stack.shape[1]) - rank,
        "no_effect": no_effect,
    }


def body_count(robot: Robot) -> int:
    """Number of bodies whose ten parameters θ holds."""
    return int(dynamic_parameters(robot.model).size // PARAMETERS_PER_BODY)


def sliding_gains(robot: Robot, kp: NDArray[np.float64], kv: NDArray[np.float64]) -> tuple:
    """Λ [1/s] and the torque damping K_D [N m s/rad] of the Slotine-Li laws from gains.

    Λ = K_p / K_v (so that s = ė + Λ e has the outer loop's corner frequency: Λ = ω_n/2 at
    ρ = 1), and K_D = K_v ⊙ diag M̂(q_neutral), the outer loop's K_v scaled by each joint's
    inertia at the neutral configuration, so the same gains suit a 5 kg and a 50 kg arm.

    Raises
    ------
    InvalidArgument
        If a K_v is not positive (Λ would be infinite).
    """
    if np.any(kv <= 0):
        raise InvalidArgument(f"the Slotine-Li laws need positive K_v (Λ = K_p / K_v); got {kv}")
    return kp / kv, kv * inertia_scale(robot)


#: A numpy array (the numeric laws) or CasADi symbols (their symbolic forms).
Signal = TypeVar("Signal", NDArray[np.float64], ca.SX)


def sliding_reference(
    e: Signal, de: Signal, dy_desired: Signal, ddy_desired: Signal, v: Signal, lam: Signal
) -> tuple[Signal, Signal, Signal]:
    """The Slotine-Li reference velocity, acceleration and sliding variable.

    v_r = ẏ_d + Λ e [rad/s], a_r = ÿ_d + Λ ė [rad/s²] and s = q̇ − v_r [rad/s], with e the
    (wrapped) joint error [rad], ė = ẏ_d − q̇ and Λ [1/s] (:func:`sliding_gains`). The same
    expressions for numpy arrays and for CasADi symbols, so both forms of a law agree.
    """
    v_r = dy_desired + lam * e
    a_r = ddy_desired + lam * de
    return v_r, a_r, v - v_r


def inertia_scale(robot: Robot) -> NDArray[np.float64]:
    """The diagonal of M̂(q_neutral) of the model [kg m²]: the scale of the damping."""
    q = pin.neutral(robot.model)
    return np.diag(np.array(pin.crba(robot.model, robot.data, q))).copy()
