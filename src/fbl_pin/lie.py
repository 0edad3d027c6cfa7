"""The arm as a control-affine system and the Lie derivatives of an output along it.

With x = [q; q̇] the arm is ẋ = f(x) + g(x) τ (thesis eq. 4.12-4.16) with

    f(x) = [q̇; −M⁻¹(q)(V(q, q̇) + G(q))],   g(x) = [0; M⁻¹(q)],

built from Pinocchio's ABA and M⁻¹ running on CasADi symbols (:mod:`fbl_pin.symbolic`);
nothing here is rigid-body dynamics written by hand. For an output y = h(x) the module
computes L_f^k h, L_g L_f^k h, the vector relative degree and the decoupling matrix
(thesis eq. 4.23-4.37). The inertial parameters stay symbolic inputs, so the same
expressions serve the plant, the controller's estimate and any mass change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidArgument, SingularDecoupling
from .robot import Robot
from .symbolic import symbolic_dynamics

#: Highest relative degree searched for before an output is declared unreachable.
MAX_RELATIVE_DEGREE = 4


@dataclass(frozen=True)
class ControlAffineSystem:
    """ẋ = f(x) + g(x) u for an arm, as CasADi expressions.

    Attributes
    ----------
    q, v : casadi.SX, shape (n,)
        Symbols of joint positions [rad] and velocities [rad/s]; x = [q; v].
    params : casadi.SX, shape (10 nb,)
        Symbols of the inertial parameters (Pinocchio's dynamic parameters, 10 per body).
    f : casadi.SX, shape (2n,)
        Drift [q̇; −M⁻¹(V + G)].
    g : casadi.SX, shape (2n, n)
        Input matrix [0; M⁻¹].
    nominal_params : numpy.ndarray
        The robot model's own inertial parameters.
    robot : Robot
        The arm the expressions were built from (geometry; the inertias are ``params``).
    """

    q: ca.SX
    v: ca.SX
    params: ca.SX
    f: ca.SX
    g: ca.SX
    nominal_params: NDArray[np.float64]
    robot: Robot

    @classmethod
    def from_robot(cls, robot: Robot) -> ControlAffineSystem:
        """Build f and g from Pinocchio's ABA and M⁻¹ on CasADi symbols."""
        dynamics = symbolic_dynamics(robot.model)
        n = robot.nq
        q, v = ca.SX.sym("q", n), ca.SX.sym("v", n)
        params = ca.SX.sym("params", dynamics.params.shape[0])
        drift_acceleration = dynamics.aba(q, v, ca.SX.zeros(n), params)  # −M⁻¹(V + G)
        inverse_mass = dynamics.minv(q, params)
        f = ca.vertcat(v, drift_acceleration)
        g = ca.vertcat(ca.SX.zeros(n, n), inverse_mass)
        return cls(q, v, params, f, g, np.asarray(dynamics.params, dtype=float), robot)

    @property
    def x(self) -> ca.SX:
        """State symbol x = [q; v]."""
        return ca.vertcat(self.q, self.v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[0])

    def joint_output(self) -> ca.SX:
        """Output h(x) = q (thesis eq. 4.21)."""
        return self.q

    def frame_output(self, frame: str, axes: Sequence[int] = (0, 1, 2)) -> ca.SX:
        """Output h(x) = world position of ``frame`` along ``axes`` (0 = x, 1 = y, 2 = z) [m].

        The position comes from Pinocchio's forward kinematics on CasADi symbols.
        """
        axes = list(axes)
        if not axes or any(axis not in (0, 1, 2) for axis in axes) or len(set(axes)) != len(axes):
            raise InvalidArgument(f"axes must be distinct entries of (0, 1, 2); got {axes}")
        position = symbolic_dynamics(self.robot.model).frame_position(frame)(self.q)
        return position[axes]


def lie_derivative(h: ca.SX, field: ca.SX, x: ca.SX) -> ca.SX:
    """L_field h = (∂h/∂x) · field (thesis eq. 4.23, 4.36).

    Parameters
    ----------
    h : casadi.SX, shape (m,)
        Scalar or vector function of ``x``.
    field : casadi.SX, shape (N,) or (N, k)
        Vector field (or k fields side by side, giving an m x k matrix).
    x : casadi.SX, shape (N,)
        State symbol.
    """
    return ca.mtimes(ca.jacobian(h, x), field)


@dataclass(frozen=True)
class OutputLinearization:
    """Lie derivatives of an output and the feedback-linearizing decomposition.

    For each output component i with relative degree r_i,
    y_i^(r_i) = L_f^{r_i} h_i + L_g L_f^{r_i − 1} h_i · u. Stacking the rows,
    y^(r) = b(x) + A(x) u, with A the decoupling matrix; u = A⁻¹ (w − b) gives y^(r) = w
    (thesis eq. 4.27-4.35).

    Attributes
    ----------
    system : ControlAffineSystem
        The arm.
    h : casadi.SX, shape (m,)
        The output.
    relative_degree : tuple of int
        r_i of each output component.
    lie_f : list of casadi.SX
        ``lie_f[k]`` is L_f^k h (all components), for k = 0 .. max(r).
    lie_g_lie_f : list of casadi.SX
        ``lie_g_lie_f[k]`` is L_g L_f^k h (m x n), for k = 0 .. max(r) − 1.
    decoupling : casadi.SX, shape (m, n)
        A(x): row i is L_g L_f^{r_i − 1} h_i.
    drift : casadi.SX, shape (m,)
        b(x): entry i is L_f^{r_i} h_i.
    """

    system: ControlAffineSystem
    h: ca.SX
    relative_degree: tuple[int, ...]
    lie_f: list[ca.SX]
    lie_g_lie_f: list[ca.SX]
    decoupling: ca.SX
    drift: ca.SX

    @classmethod
    def of(cls, system: ControlAffineSystem, h: ca.SX) -> OutputLinearization:
        """Compute Lie derivatives of ``h`` until every component meets the input.

        Raises
        ------
        InvalidArgument
            If ``h`` is not a column of expressions in ``system.x`` (and the parameters),
            or a component does not meet the input within ``MAX_RELATIVE_DEGREE``
            derivatives.
        """
        if not isinstance(h, ca.SX) or h.shape[1] != 1:
            raise InvalidArgument(f"h must be a casadi.SX column; got {type(h).__name__}")
        free = set(ca.symvar(h)) - set(ca.symvar(ca.vertcat(system.x, system.params)))
        if free:
            raise InvalidArgument(f"h depends on symbols other than q, v, params: {free}")
        x, f, g = system.x, system.f, system.g
        m = h.shape[0]
        lie_f, lie_g_lie_f = [h], []
        degree: list[int | None] = [None] * m
        for k in range(MAX_RELATIVE_DEGREE):
            coupling = lie_derivative(lie_f[k], g, x)  # L_g L_f^k h, m x n
            lie_g_lie_f.append(coupling)
            for i in range(m):
                if degree[i] is None and not _vanishes(coupling[i, :], system):
                    degree[i] = k + 1
            lie_f.append(lie_derivative(lie_f[k], f, x))
            if all(d is not None for d in degree):
                break
        if any(d is None for d in degree):
            missing = [i for i, d in enumerate(degree) if d is None]
            raise InvalidArgument(
                f"output components {missing} have no relative degree <= {MAX_RELATIVE_DEGREE}: "
                "the input never reaches them (is the output constant?)"
            )
        degrees = tuple(int(d) for d in degree if d is not None)
        decoupling = ca.vertcat(*[lie_g_lie_f[r - 1][i, :] for i, r in enumerate(degrees)])
        drift = ca.vertcat(*[lie_f[r][i] for i, r in enumerate(degrees)])
        return cls(system, h, degrees, lie_f, lie_g_lie_f, decoupling, drift)

    def function(self, name: str, expressions: dict[str, ca.SX]) -> ca.Function:
        """A CasADi Function of (q, v, params) with named outputs, for inspection or export."""
        system = self.system
        return ca.Function(
            name,
            [system.q, system.v, system.params],
            list(expressions.values()),
            ["q", "v", "params"],
            list(expressions),
        )

    def inspect(self) -> ca.Function:
        """Function (q, v, params) -> (h, Lf_h, Lg_h, Lf2_h, Lg_Lf_h, A, b) for a user to print."""
        names = {"h": self.h, "Lf_h": self.lie_f[1], "Lg_h": self.lie_g_lie_f[0]}
        if len(self.lie_f) > 2:
            names["Lf2_h"] = self.lie_f[2]
        if len(self.lie_g_lie_f) > 1:
            names["Lg_Lf_h"] = self.lie_g_lie_f[1]
        names.update({"decoupling": self.decoupling, "drift": self.drift})
        return self.function("lie_derivatives", names)


def check_decoupling(
    matrix: NDArray[np.float64],
    state: NDArray[np.float64],
    max_condition: float,
    previous_sign: float = 0.0,
) -> float:
    """Raise :class:`SingularDecoupling` if ``matrix`` is singular or too ill-conditioned.

    A sampled trajectory can step over a singularity between two samples (the condition
    number is only large in a thin band around it); the sign of det A flips there, so a
    flip against ``previous_sign`` is reported as a crossing.

    Parameters
    ----------
    matrix : numpy.ndarray, shape (m, m)
        Decoupling matrix A(x) at ``state``.
    state : numpy.ndarray
        The state x = [q; v], carried by the error.
    max_condition : float
        Largest admissible 2-norm condition number.
    previous_sign : float
        Sign of det A at the previous evaluation (0 when there is none).

    Returns
    -------
    float
        The sign of det A here, to pass as ``previous_sign`` next time.
    """
    finite = bool(np.all(np.isfinite(matrix)))
    condition = float(np.linalg.cond(matrix)) if finite else np.inf
    sign = float(np.sign(np.linalg.det(matrix))) if finite else 0.0
    crossed = previous_sign * sign < 0.0
    if crossed or not condition <= max_condition:
        where = np.array2string(state, precision=4)
        why = (
            "det A changed sign since the last sample: the motion crossed a singularity"
            if crossed
            else f"condition number {condition:.3g} > {max_condition:.3g}"
        )
        raise SingularDecoupling(
            f"decoupling matrix is near-singular at x = {where}: {why}. The output cannot "
            "be steered there (a kinematic singularity); keep the reference away from it",
            state=state.copy(),
            condition_number=condition,
        )
    return sign


def _vanishes(expression: ca.SX, system: ControlAffineSystem, samples: int = 5) -> bool:
    """Whether ``expression`` is identically zero: structurally, or at sampled states.

    CasADi keeps structural zeros through the Jacobian products, so L_g L_f^k h of a
    position output is exactly zero before the relative degree; the numeric probe (at fixed
    states, with the nominal parameters) only catches zeros that simplification missed.
    """
    if expression.nnz() == 0 or all(expression[i].is_zero() for i in range(expression.numel())):
        return True
    probe = ca.Function("probe", [system.x, system.params], [expression])
    states = np.random.default_rng(0).uniform(-np.pi, np.pi, (samples, system.x.shape[0]))
    return all(
        float(np.abs(np.asarray(probe(x, system.nominal_params))).max()) <= 1e-12 for x in states
    )
