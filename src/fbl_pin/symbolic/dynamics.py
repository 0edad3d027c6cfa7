"""Symbolic rigid-body dynamics of a Pinocchio model, as named ``casadi.Function`` objects.

Every Function comes from Pinocchio's own algorithms instantiated on ``casadi::SX`` by the
compiled kernel (:mod:`fbl_pin.symbolic.kernel_run`); nothing here computes dynamics. The
inertial parameters are an input of every dynamics Function, so one set of Functions
serves the true plant, the controller's estimate and any payload or mass change: feed it
:func:`dynamic_parameters` of the model in question.
"""

from __future__ import annotations

import hashlib
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import casadi
import numpy as np
import pinocchio
from numpy.typing import NDArray

from ..exceptions import InvalidArgument, InvalidRobot
from ..toolchain.identifiers import c_identifier
from .kernel_run import run_kernel

#: Number of dynamic parameters of one body (Pinocchio's ``Inertia.toDynamicParameters``).
PARAMETERS_PER_BODY = 10


def _check_model(model: object) -> pinocchio.Model:
    if not isinstance(model, pinocchio.Model):
        raise InvalidArgument(f"model must be a pinocchio.Model; got {type(model).__name__}")
    if model.nq != model.nv:
        raise InvalidRobot(
            f"model {model.name!r} has nq = {model.nq} != nv = {model.nv} (free-flyer, "
            "spherical or continuous joints); the symbolic dynamics support fixed-base arms "
            "with revolute and prismatic joints only"
        )
    return model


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
        Sizes of ``q`` and ``v`` (equal).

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
        q = casadi.SX.sym("q", self.nq)
        position = self.frame_positions(q)[:, index]
        # casadi Function names: letters, digits and single underscores only.
        function = casadi.Function(
            f"frame_position_{c_identifier(frame)}", [q], [position], ["q"], ["p"]
        )
        self._per_frame[frame] = function
        return function


_cache: dict[str, SymbolicDynamics] = {}
_cache_lock = threading.Lock()


def _model_digest(model: pinocchio.Model) -> str:
    with tempfile.TemporaryDirectory(prefix="fbl_pin_model_") as tmp:
        path = Path(tmp) / "model.bin"
        model.saveToBinary(str(path))
        return hashlib.sha256(path.read_bytes()).hexdigest()


def symbolic_dynamics(model: pinocchio.Model) -> SymbolicDynamics:
    """Return the symbolic dynamics of ``model``, generating them on first use.

    The kernel executable is compiled on the very first call of an installation (minutes,
    see :func:`fbl_pin.symbolic.build_kernel`); generating the Functions of one model then
    takes tens of milliseconds, and repeated calls with an identical model in the same
    process return the cached object.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model with revolute and prismatic joints (``nq == nv``).

    Returns
    -------
    SymbolicDynamics
        The Functions and the model's nominal dynamic parameters.

    Raises
    ------
    InvalidArgument
        If ``model`` is not a ``pinocchio.Model``.
    InvalidRobot
        If ``model.nq != model.nv``.
    KernelError
        If the kernel cannot be built or run.
    """
    model = _check_model(model)
    digest = _model_digest(model)
    with _cache_lock:
        cached = _cache.get(digest)
        if cached is not None:
            return cached
        functions = run_kernel(model)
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
        )
        dynamics.params.setflags(write=False)
        _cache[digest] = dynamics
        return dynamics
