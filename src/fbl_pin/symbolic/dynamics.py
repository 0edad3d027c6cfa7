"""Symbolic rigid-body dynamics of a Pinocchio model, as named ``casadi.Function`` objects.

Every Function comes from Pinocchio's own algorithms instantiated on ``casadi::SX`` by the
compiled kernel (:mod:`fbl_pin.symbolic.kernel_run`); nothing here computes dynamics. The
inertial parameters are an input of every dynamics Function, so one set of Functions
serves the true plant, the controller's estimate and any payload or mass change: feed it
:func:`dynamic_parameters` of the model in question.

**Joint coordinates.** The kernel's Functions take Pinocchio's configuration (``model.nq``
entries, a continuous joint as its (cos θ, sin θ)). The Functions here take *joint
coordinates* ``q`` instead: one angle or length per joint, ``model.nv`` of them, as every
other part of fbl_pin does (see :mod:`fbl_pin.robot`). Each is the kernel's Function
composed with :meth:`SymbolicDynamics.configuration` (θ ↦ (cos θ, sin θ) for a continuous
joint); for a model without continuous joints it *is* the kernel's Function, unchanged.
Derivatives with respect to an angle are then derivatives along the joint's motion, as
Lie derivatives need.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi
import numpy as np
import pinocchio
from numpy.typing import NDArray

from ..exceptions import InvalidArgument, InvalidRobot
from ..toolchain.identifiers import c_identifier
from .kernel_run import model_binary, run_kernel
from .tree_solve import solve_tree_inertia

#: Number of dynamic parameters of one body (Pinocchio's ``Inertia.toDynamicParameters``).
PARAMETERS_PER_BODY = 10


#: Pinocchio joint models of a continuous (unbounded revolute) joint, by shortname.
CONTINUOUS_JOINTS = frozenset(
    [f"JointModelRUB{axis}" for axis in "XYZ"] + ["JointModelRevoluteUnboundedUnaligned"]
)


def _check_model(model: object) -> pinocchio.Model:
    if not isinstance(model, pinocchio.Model):
        raise InvalidArgument(f"model must be a pinocchio.Model; got {type(model).__name__}")
    for index in range(1, model.njoints):
        joint = model.joints[index]
        if joint.nv != 1 or (joint.nq != 1 and joint.shortname() not in CONTINUOUS_JOINTS):
            raise InvalidRobot(
                f"model {model.name!r} has joint {str(model.names[index])!r} of type "
                f"{joint.shortname()} (nq = {joint.nq}, nv = {joint.nv}); the symbolic "
                "dynamics support fixed-base arms with revolute, continuous and prismatic "
                "joints only (a free-flyer or planar root is a floating base)"
            )
    return model


def _continuous_mask(model: pinocchio.Model) -> tuple[bool, ...]:
    """Which joint coordinates of ``model`` (one per joint) belong to continuous joints."""
    return tuple(
        model.joints[index].shortname() in CONTINUOUS_JOINTS for index in range(1, model.njoints)
    )


def _coordinate_parents(model: pinocchio.Model) -> tuple[int, ...]:
    """Parent coordinate of each joint coordinate of ``model``, ``-1`` on the root.

    Coordinate ``model.idx_vs[j]`` is joint ``j``'s (one per joint: :func:`_check_model`);
    Pinocchio numbers a parent joint, and so its coordinate, before its children.
    """
    parents = [-1] * model.nv
    for joint in range(1, model.njoints):
        parent = model.parents[joint]
        parents[model.idx_vs[joint]] = model.idx_vs[parent] if parent > 0 else -1
    return tuple(parents)


def _configuration_sx(q: casadi.SX, continuous: tuple[bool, ...]) -> casadi.SX:
    """Pinocchio's configuration of joint coordinates ``q``.

    (cos θ, sin θ) per continuous joint, the coordinate itself for the others (joints in
    model order).
    """
    entries = []
    for index, is_continuous in enumerate(continuous):
        if is_continuous:
            entries += [casadi.cos(q[index]), casadi.sin(q[index])]
        else:
            entries.append(q[index])
    return casadi.vertcat(*entries)


def _in_joint_coordinates(
    function: casadi.Function, continuous: tuple[bool, ...]
) -> casadi.Function:
    """``function`` with its ``q`` input (a configuration) replaced by joint coordinates."""
    if not any(continuous) or "q" not in function.name_in():
        return function
    inputs = [casadi.SX.sym(name, function.sparsity_in(name)) for name in function.name_in()]
    position = function.name_in().index("q")
    q = casadi.SX.sym("q", len(continuous))
    inputs[position] = q
    arguments = list(inputs)
    arguments[position] = _configuration_sx(q, continuous)
    return casadi.Function(
        function.name(), inputs, function.call(arguments), function.name_in(), function.name_out()
    )


def dynamic_parameters(model: pinocchio.Model) -> NDArray[np.float64]:
    """Stack the dynamic parameters of every body of ``model``.

    Parameters
    ----------
    model : pinocchio.Model
        Any Pinocchio model.

    Returns
    -------
    numpy.ndarray, shape (10 * (model.njoints - 1),)
        For bodies 1 .. njoints-1, Pinocchio's ``Inertia.toDynamicParameters`` order
        ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]``: mass [kg], first
        moment [kg m] and rotational inertia about the joint frame's origin [kg m^2],
        all in the joint frame.

    Raises
    ------
    InvalidArgument
        If ``model`` is not a ``pinocchio.Model``.
    """
    if not isinstance(model, pinocchio.Model):
        raise InvalidArgument(f"model must be a pinocchio.Model; got {type(model).__name__}")
    blocks = [np.asarray(model.inertias[i].toDynamicParameters()) for i in range(1, model.njoints)]
    if not blocks:
        return np.zeros(0)
    return np.concatenate(blocks).astype(float)


@dataclass(frozen=True)
class SymbolicDynamics:
    """Pinocchio's dynamics of one model as CasADi Functions with named ports.

    Joint quantities are in Pinocchio's units: positions ``q`` [rad or m], velocities
    ``v`` [rad/s or m/s], accelerations ``a`` [rad/s^2 or m/s^2], efforts ``tau``
    [N m or N]. ``params`` is a vector laid out as :func:`dynamic_parameters`.

    Attributes
    ----------
    rnea : casadi.Function
        ``rnea(q, v, a, params) -> tau``, inverse dynamics (gravity included).
    nle : casadi.Function
        ``nle(q, v, params) -> h``, Coriolis, centrifugal and gravity effort.
    gravity : casadi.Function
        ``gravity(q, params) -> g``, gravity effort.
    crba : casadi.Function
        ``crba(q, params) -> M``, joint-space inertia matrix, full and symmetric.
    aba : casadi.Function
        ``aba(q, v, tau, params) -> a``, forward dynamics.
    minv : casadi.Function
        ``minv(q, params) -> Minv``, inverse of the joint-space inertia matrix, symmetric.
    frame_positions : casadi.Function
        ``frame_position(q) -> p``, world positions of all frames [m], shape
        ``(3, nframes)``, columns in the order of ``frame_names``.
    params : numpy.ndarray
        The model's own dynamic parameters (the nominal value of the ``params`` input).
    frame_names : tuple of str
        Names of the model's frames, in model order.
    nq, nv : int
        Sizes of Pinocchio's configuration (``model.nq``) and of the velocity
        (``model.nv``). Every Function's ``q`` input is in joint coordinates, of size
        ``nv``: one angle or length per joint (see the module's notes).
    continuous : tuple of bool
        Which joint coordinates belong to continuous joints.
    parents : tuple of int
        Parent coordinate of each joint coordinate, ``-1`` for a joint on the root: the
        kinematic tree, in Pinocchio's numbering (a parent before its children).

    Notes
    -----
    Only the inertias are inputs; kinematics, joint types, armature and gravity are fixed
    at the values of the model the Functions were generated from.
    """

    rnea: casadi.Function
    nle: casadi.Function
    gravity: casadi.Function
    crba: casadi.Function
    aba: casadi.Function
    minv: casadi.Function
    frame_positions: casadi.Function
    params: NDArray[np.float64]
    frame_names: tuple[str, ...]
    nq: int
    nv: int
    #: ``frame_placement(q, dq) -> (R, p)``: world rotations (3 x 3 nframes, frame f in
    #: columns 3 f .. 3 f + 2) and translations (3 x nframes) [m] of all frames at the
    #: configuration ``q`` moved by the tangent displacement ``dq`` (Pinocchio's
    #: ``integrate``); differentiating by ``dq`` at 0 gives Jacobians by the velocities.
    frame_placements: casadi.Function | None = None
    continuous: tuple[bool, ...] = ()
    parents: tuple[int, ...] = ()
    _per_frame: dict[str, casadi.Function] = field(default_factory=dict, repr=False, compare=False)

    def frame_position(self, frame: str) -> casadi.Function:
        """World position of one frame as a Function of the joint positions.

        Parameters
        ----------
        frame : str
            Name of a frame of the model (link, joint or fixed frame).

        Returns
        -------
        casadi.Function
            ``frame_position_<frame>(q) -> p``, ``p`` of shape (3,) [m], in the world frame.

        Raises
        ------
        InvalidArgument
            If the model has no frame of that name; the message lists the valid names.
        """
        cached = self._per_frame.get(frame)
        if cached is not None:
            return cached
        if frame not in self.frame_names:
            raise InvalidArgument(
                f"unknown frame {frame!r}; valid frames are: {', '.join(self.frame_names)}"
            )
        # Pinocchio allows duplicate names (e.g. a joint and a link); take the first, as
        # pinocchio.Model.getFrameId does.
        index = self.frame_names.index(frame)
        q = casadi.SX.sym("q", self.nv)
        position = self.frame_positions(q)[:, index]
        # casadi Function names: letters, digits and single underscores only.
        function = casadi.Function(
            f"frame_position_{c_identifier(frame)}", [q], [position], ["q"], ["p"]
        )
        self._per_frame[frame] = function
        return function

    def factorised_forward_dynamics(
        self, q: casadi.SX, v: casadi.SX, tau: casadi.SX, params: casadi.SX
    ) -> casadi.SX:
        """Forward dynamics as ``M(q)⁻¹ (τ − h(q, v))``, the accelerations :attr:`aba` gives.

        M from Pinocchio's CRBA and h from its nonlinear effects, the system solved by the
        tree's LTDL factorisation (``fbl_pin.symbolic.tree_solve.solve_tree_inertia``).
        Another algorithm than ABA for the same quantity, equal to rounding; on symbols
        with the inertias as constants it can take fewer operations (UR5: 984 SX
        instructions against ABA's 1344) and a shorter chain of dependent ones.

        Parameters
        ----------
        q : casadi.SX
            Joint coordinates [rad or m], ``nv`` of them.
        v : casadi.SX
            Joint velocities [rad/s or m/s].
        tau : casadi.SX
            Joint efforts [N m or N].
        params : casadi.SX
            Dynamic parameters, laid out as :func:`dynamic_parameters`.

        Returns
        -------
        casadi.SX
            Joint accelerations [rad/s² or m/s²].
        """
        effort = tau - self.nle(q, v, params)
        return solve_tree_inertia(self.crba(q, params), effort, self.parents)

    def configuration(self, q: casadi.SX) -> casadi.SX:
        """Pinocchio's configuration (``nq`` entries) of joint coordinates ``q`` (``nv``)."""
        if not any(self.continuous):
            return q
        return _configuration_sx(q, self.continuous)

    def joint_error(self, q_desired: casadi.SX, q: casadi.SX) -> casadi.SX:
        """``q_desired ⊖ q`` on the configuration space, as ``pinocchio.difference`` takes it.

        A continuous joint's error is the shortest rotation, ``atan2(sin d, cos d)`` with
        d its angle difference, in (−π, π]; the others' is ``q_desired − q`` (and for a
        model without continuous joints the whole error is that, unchanged).
        """
        return symbolic_joint_error(self.continuous, q_desired, q)


def symbolic_joint_error(
    continuous: Sequence[bool] | NDArray[np.bool_], q_desired: casadi.SX, q: casadi.SX
) -> casadi.SX:
    """``q_desired ⊖ q`` on CasADi symbols, as ``pinocchio.difference`` takes it.

    Parameters
    ----------
    continuous : sequence of bool
        Which joint coordinates belong to continuous joints
        (:attr:`fbl_pin.Robot.continuous_joints`).
    q_desired, q : casadi.SX
        Joint coordinates [rad or m].

    Returns
    -------
    casadi.SX
        ``atan2(sin d, cos d)`` (d the angle difference, in (−π, π]) for a continuous
        joint, ``q_desired − q`` for the others; with no continuous joint, exactly
        ``q_desired − q``.
    """
    difference = q_desired - q
    if not any(continuous):
        return difference
    rows = [
        casadi.atan2(casadi.sin(difference[i]), casadi.cos(difference[i]))
        if is_continuous
        else difference[i]
        for i, is_continuous in enumerate(continuous)
    ]
    return casadi.vertcat(*rows)


_cache: dict[str, SymbolicDynamics] = {}
_cache_lock = threading.Lock()


def _model_digest(model: pinocchio.Model) -> str:
    return hashlib.sha256(model_binary(model)).hexdigest()


def symbolic_dynamics(model: pinocchio.Model) -> SymbolicDynamics:
    """Return the symbolic dynamics of ``model``, generating them on first use.

    The kernel executable is compiled on the very first call of an installation (minutes,
    see :func:`fbl_pin.symbolic.build_kernel`); generating the Functions of one model then
    takes tens of milliseconds, once: later processes load them from the kernel's cache
    (:func:`fbl_pin.symbolic.run_kernel`), models that differ only in their inertias share
    them, and repeated calls with an identical model in the same process return the cached
    object.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model with revolute, continuous and prismatic joints.

    Returns
    -------
    SymbolicDynamics
        The Functions and the model's nominal dynamic parameters.

    Raises
    ------
    InvalidArgument
        If ``model`` is not a ``pinocchio.Model``.
    InvalidRobot
        If a joint is not revolute, continuous or prismatic (a floating base, say).
    KernelError
        If the kernel cannot be built or run.
    """
    model = _check_model(model)
    digest = _model_digest(model)
    with _cache_lock:
        cached = _cache.get(digest)
        if cached is not None:
            return cached
        continuous = _continuous_mask(model)
        functions = {
            name: _in_joint_coordinates(function, continuous)
            for name, function in run_kernel(model).items()
        }
        dynamics = SymbolicDynamics(
            rnea=functions["rnea"],
            nle=functions["nle"],
            gravity=functions["gravity"],
            crba=functions["crba"],
            aba=functions["aba"],
            minv=functions["minv"],
            frame_positions=functions["frame_position"],
            params=dynamic_parameters(model),
            frame_names=tuple(frame.name for frame in model.frames),
            nq=model.nq,
            nv=model.nv,
            frame_placements=functions["frame_placement"],
            continuous=continuous,
            parents=_coordinate_parents(model),
        )
        dynamics.params.setflags(write=False)
        _cache[digest] = dynamics
        return dynamics
