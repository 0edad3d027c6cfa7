"""Robots: load a URDF arm into Pinocchio, validate it, and edit its inertial parameters.

A :class:`Robot` owns its Pinocchio model, so the true plant and the controller's estimate
of it are separate objects: editing one (a payload, a mass change) never touches the other.

Loading refuses bad physics with :class:`~fbl_pin.InvalidRobot`, naming the file, the link
or joint and what was expected. Pinocchio's URDF parser (urdfdom) would otherwise accept it
or, worse, drop the offending element with a note on stderr only. The rules:

* **Size.** At most ``max_joints`` movable (non-fixed) joints, :data:`MAX_JOINTS` by
  default, counted in the XML before anything is built.
* **Links.** A link without ``<inertial>`` is massless (legal URDF: tips, tool frames). A
  link with ``<inertial>`` needs a finite mass > 0 [kg], or exactly 0 with an all-zero
  ``<inertia>`` (the massless placeholder that UR and Franka files write). Its inertia
  tensor [kg m²] must be finite and positive-semidefinite, and its principal moments
  A <= B <= C must satisfy A + B >= C, as every rigid body's do, both to
  ``urdf_physics.INERTIA_TOLERANCE`` of the moments' sum (``INERTIA_FLOOR`` at least). Its
  ``<origin>`` must be finite.
* **Joints.** ``<origin>`` finite; revolute, continuous and prismatic joints need a
  finite, non-zero ``<axis xyz>``. A non-unit axis is accepted: Pinocchio normalises it.
* **Joint types.** Revolute, prismatic and continuous (unbounded revolute) joints. A
  floating base (free-flyer or planar root) and spherical joints are refused, saying so.
  ``<mimic>`` relations are not enforced: Pinocchio's model (built without mimic support)
  keeps such joints (gripper fingers) independent and actuated, each with its own torque
  and reference; :attr:`Robot.mimic_joints` names them.
* **Joints that move no mass.** A joint whose whole subtree is massless (the bravo7's
  gripper fingers) has no dynamics: the mass matrix is singular and its acceleration
  undefined. The loaders lock such joints at their neutral position
  (``pinocchio.buildReducedModel``; their frames stay) and name them in
  :attr:`Robot.locked_joints`.
* **Cross-check.** What Pinocchio built must match the XML: each Pinocchio joint body's
  mass and spatial inertia must equal the sum of those of the URDF links merged into it,
  to ``urdf_physics.BUILD_TOLERANCE``, so nothing urdfdom dropped goes unnoticed.

:class:`Robot` itself checks every body of its model (finite, non-negative mass; finite
centre of mass; physical rotational inertia) and the joint count before it allocates
Pinocchio's data, and the inertial edits (:meth:`Robot.with_masses`,
:meth:`Robot.with_mass_scale`, :meth:`Robot.with_payload`) refuse results that fail the
same checks with :class:`~fbl_pin.InvalidArgument`.

**Joint angles and Pinocchio's configuration.** Every joint fbl_pin accepts has one degree
of freedom, and everything the library exchanges (states, references, results, controller
ports, generated C) is in *joint coordinates* ``q``: one angle [rad] or length [m] per
joint, ``Robot.nq == model.nv`` of them, with velocities ``v = q̇``. Pinocchio stores a
continuous joint as the unit complex number (cos θ, sin θ), so its configuration vector
has ``model.nq`` entries; :meth:`Robot.configuration` maps the angles to it, and
:meth:`Robot.angles` back. An angle is the configuration lifted to the real line, on which
Pinocchio's ``integrate`` is plain addition: ``configuration(q + v dt)`` equals
``pinocchio.integrate(model, configuration(q), v dt)`` to rounding, so the plants integrate
the angles. Errors are taken on the configuration space, by ``pinocchio.difference``
(:meth:`Robot.joint_error`): a continuous joint's error is wrapped to (−π, π], so a
reference that crosses ±π (or differs from the state by whole turns) causes no 2π jump.
For an arm without continuous joints the configuration *is* the angle vector and the
error is the plain difference, bit for bit what it was before continuous joints existed.
"""

from __future__ import annotations

import copy
import math
import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ._validation import check_nonnegative_vector, check_positive, check_vector
from .exceptions import InvalidArgument, InvalidRobot, RobotNotFound
from .toolchain.cache import cache_root
from .urdf_physics import check_built_inertias, first_body_problem, read_urdf_physics

#: Names of the robots shipped in the package's ``urdf/`` folder.
BUILTIN_ROBOTS: tuple[str, ...] = ("two_link",)
#: Prefix of :attr:`Robot.source` for robots from example-robot-data.
EXAMPLE_ROBOT_DATA_PREFIX = "example-robot-data:"

#: Default most movable joints a robot may have. Pinocchio's ``Data`` grows with about the
#: cube of the joint count (measured on a chain with Pinocchio 4.1: 20 MB at 64 joints,
#: 1.1 GB at 256; 24 GB were seen at 1000), so a larger file is refused before anything
#: is built; pass ``max_joints=`` to :func:`load_urdf` or :func:`load_robot` to load a
#: larger robot.
MAX_JOINTS = 64

#: example-robot-data arms whose loader adds a free-flyer root although the arm stands on a
#: desk (the SO-100 and SO-101 of The Robot Studio / LeRobot): fbl_pin builds them fixed to
#: the world, as they are mounted.
DESK_MOUNTED_ARMS: tuple[str, ...] = ("so100", "so101")

#: Pinocchio joint models fbl_pin controls, by :meth:`pinocchio.JointModel.shortname`, and
#: the URDF type each corresponds to.
JOINT_TYPES: dict[str, str] = {
    **{f"JointModelR{axis}": "revolute" for axis in "XYZ"},
    "JointModelRevoluteUnaligned": "revolute",
    **{f"JointModelP{axis}": "prismatic" for axis in "XYZ"},
    "JointModelPrismaticUnaligned": "prismatic",
    **{f"JointModelRUB{axis}": "continuous" for axis in "XYZ"},
    "JointModelRevoluteUnboundedUnaligned": "continuous",
}
#: Pinocchio joint models of a floating base, by shortname.
FLOATING_BASE_JOINTS: dict[str, str] = {
    "JointModelFreeFlyer": "free-flyer",
    "JointModelPlanar": "planar",
}


class Robot:
    """A fixed-base arm: Pinocchio model and geometry, with a name and a source.

    Parameters
    ----------
    model : pinocchio.Model
        Kinematic and inertial model; the robot keeps a deep copy.
    name : str
        Name shown in results and plots.
    source : str
        Where the model came from (built-in name, URDF path, example-robot-data name).
    visual_model, collision_model : pinocchio.GeometryModel, optional
        Geometry for visualisation; ``None`` when unavailable.
    urdf : Path, optional
        The URDF file the model was built from (another engine, such as
        :class:`~fbl_pin.MuJoCoPlant`, compiles it again).
    max_joints : int, optional
        Most joints the model may have (:data:`MAX_JOINTS` by default); checked before
        Pinocchio's data, whose size grows with about the cube of the joint count, is
        allocated. Copies and edited robots keep this limit.

    Raises
    ------
    InvalidArgument
        If ``max_joints`` is not a positive integer.
    InvalidRobot
        If the model has more than ``max_joints`` joints, no actuated joint, a floating
        base (free-flyer or planar root joint; fbl_pin controls fixed-base arms), a joint
        other than revolute, continuous or prismatic (spherical, composite), or a
        body whose mass is negative or not finite, whose centre of mass is not finite, or
        whose rotational inertia is not physical (see ``urdf_physics.INERTIA_TOLERANCE``).
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        source: str,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        urdf: Path | None = None,
        *,
        max_joints: int = MAX_JOINTS,
        locked_joints: Sequence[str] = (),
    ):
        max_joints = _check_max_joints(max_joints)
        _check_structure(model, name, source, max_joints)
        problem = first_body_problem(model)
        if problem is not None:
            raise InvalidRobot(f"robot {name!r} ({source}) has a bad model: it gives {problem}")
        self.model: pin.Model = model.copy()
        self.data: pin.Data = self.model.createData()
        self.name = name
        self.source = source
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.urdf = None if urdf is None else Path(urdf)
        self.max_joints = max_joints
        #: Joints of the URDF that move no mass, locked at their neutral position.
        self.locked_joints: tuple[str, ...] = tuple(locked_joints)
        self._set_joint_layout()

    def _set_joint_layout(self) -> None:
        """Index arrays between joint coordinates and Pinocchio's configuration."""
        model = self.model
        joints = [model.joints[i] for i in range(1, model.njoints)]
        continuous = [JOINT_TYPES[joint.shortname()] == "continuous" for joint in joints]
        self._continuous = np.array(continuous, dtype=bool)
        # Joint coordinates (angles) of the continuous joints and where their cos and sin
        # sit in the configuration; then the other joints' coordinates and positions.
        pairs = list(zip(joints, continuous, strict=True))
        self._continuous_v = np.array([j.idx_v for j, c in pairs if c], dtype=np.intp)
        self._continuous_q = np.array([j.idx_q for j, c in pairs if c], dtype=np.intp)
        self._linear_v = np.array([j.idx_v for j, c in pairs if not c], dtype=np.intp)
        self._linear_q = np.array([j.idx_q for j, c in pairs if not c], dtype=np.intp)
        self.has_continuous_joints: bool = bool(self._continuous.any())

    # -- sizes and names -------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Number of joint coordinates ``q`` (one angle or length per joint, = ``nv``).

        Pinocchio's configuration vector has ``model.nq`` entries, more when the arm has
        continuous joints; see :meth:`configuration`.
        """
        return int(self.model.nv)

    @property
    def nv(self) -> int:
        """Number of joint velocities (= :attr:`nq`, one per joint)."""
        return int(self.model.nv)

    @property
    def configuration_size(self) -> int:
        """Size of Pinocchio's configuration vector, ``model.nq`` (2 per continuous joint)."""
        return int(self.model.nq)

    @property
    def joint_types(self) -> list[str]:
        """URDF type of each joint, in the order of ``q``: revolute, continuous or prismatic."""
        return [JOINT_TYPES[self.model.joints[i].shortname()] for i in range(1, self.model.njoints)]

    @property
    def continuous_joints(self) -> NDArray[np.bool_]:
        """Which joints are continuous (unbounded revolute), in the order of ``q``."""
        return self._continuous.copy()

    @property
    def mimic_joints(self) -> list[str]:
        """Joints with a URDF ``<mimic>`` that the model keeps independent and actuated."""
        if self.urdf is None or not self.urdf.is_file():
            return []
        names = set(self.joint_names)
        root = _parse_urdf(self.urdf)
        return [
            str(joint.get("name"))
            for joint in root.iter("joint")
            if joint.find("mimic") is not None and joint.get("name") in names
        ]

    # -- joint coordinates and Pinocchio's configuration ------------------------------
    def configuration(self, q: NDArray) -> NDArray[np.float64]:
        """Pinocchio's configuration vector (size ``model.nq``) of joint coordinates ``q``.

        A continuous joint's angle θ becomes (cos θ, sin θ); other joints are copied. For
        an arm without continuous joints ``q`` itself is returned (no copy, no check).

        Parameters
        ----------
        q : numpy.ndarray, shape (nq,)
            Joint coordinates [rad or m].
        """
        if not self.has_continuous_joints:
            return q
        configuration = np.empty(self.model.nq)
        configuration[self._linear_q] = q[self._linear_v]
        angles = q[self._continuous_v]
        configuration[self._continuous_q] = np.cos(angles)
        configuration[self._continuous_q + 1] = np.sin(angles)
        return configuration

    def angles(self, configuration: NDArray) -> NDArray[np.float64]:
        """Joint coordinates of a Pinocchio configuration; the inverse of :meth:`configuration`.

        A continuous joint's angle is ``atan2(sin, cos)``, in (−π, π].

        Raises
        ------
        InvalidArgument
            If ``configuration`` is not a finite vector of ``model.nq`` entries.
        """
        configuration = check_vector("configuration", configuration, self.model.nq)
        if not self.has_continuous_joints:
            return configuration
        q = np.empty(self.nv)
        q[self._linear_v] = configuration[self._linear_q]
        q[self._continuous_v] = np.arctan2(
            configuration[self._continuous_q + 1], configuration[self._continuous_q]
        )
        return q

    def joint_error(self, q_desired: NDArray, q: NDArray) -> NDArray[np.float64]:
        """Error ``q_desired ⊖ q`` on the configuration space (``pinocchio.difference``).

        For a continuous joint it is the shortest rotation from ``q`` to ``q_desired``, in
        (−π, π]: whole turns between the two do not count. For the other joints (and so
        for every joint of an arm without continuous ones) it is ``q_desired − q``.

        Parameters
        ----------
        q_desired, q : numpy.ndarray, shape (nq,) or (N, nq)
            Joint coordinates [rad or m]; rows are samples.
        """
        if not self.has_continuous_joints:
            return q_desired - q
        q_desired, q = np.asarray(q_desired, dtype=float), np.asarray(q, dtype=float)
        if q.ndim == 2 or q_desired.ndim == 2:
            rows_d, rows = np.broadcast_arrays(np.atleast_2d(q_desired), np.atleast_2d(q))
            return np.array([self.joint_error(d, r) for d, r in zip(rows_d, rows, strict=True)])
        return pin.difference(self.model, self.configuration(q), self.configuration(q_desired))

    def on_same_turn(self, q_desired: NDArray, q: NDArray) -> NDArray[np.float64]:
        """``q_desired`` with each continuous joint's angle moved by whole turns next to ``q``.

        The angle names the same configuration, and ``on_same_turn(q_d, q) − q`` is the
        wrapped error :meth:`joint_error` (to rounding): the simulators record references
        this way, so :attr:`fbl_pin.Results.error` has no 2π jump. Arms without continuous
        joints get ``q_desired`` itself.

        Parameters
        ----------
        q_desired, q : numpy.ndarray, shape (nq,) or (N, nq)
            Joint coordinates [rad or m].
        """
        if not self.has_continuous_joints:
            return q_desired
        shifted = np.array(q_desired, dtype=float)
        columns = self._continuous_v
        offset = shifted[..., columns] - np.asarray(q, dtype=float)[..., columns]
        shifted[..., columns] -= 2.0 * np.pi * np.round(offset / (2.0 * np.pi))
        return shifted

    def wrapped(self, q: NDArray) -> NDArray[np.float64]:
        """``q`` with each continuous joint's angle wrapped to (−π, π]; others unchanged."""
        if not self.has_continuous_joints:
            return q
        wrapped = np.array(q, dtype=float)
        angles = wrapped[..., self._continuous_v]
        wrapped[..., self._continuous_v] = np.arctan2(np.sin(angles), np.cos(angles))
        return wrapped

    @property
    def joint_names(self) -> list[str]:
        """Names of the actuated joints, in the order of ``q``."""
        return [str(self.model.names[i]) for i in range(1, self.model.njoints)]

    @property
    def masses(self) -> NDArray[np.float64]:
        """Mass carried by each joint's body [kg], in the order of ``q``."""
        return np.array([self.model.inertias[i].mass for i in range(1, self.model.njoints)])

    def urdf_path(self) -> Path:
        """The URDF file this robot was loaded from.

        Raises
        ------
        InvalidRobot
            If the robot was built from a Pinocchio model without a URDF file.
        """
        if self.urdf is None or not self.urdf.is_file():
            raise InvalidRobot(
                f"robot {self.name!r} ({self.source}) has no URDF file on disk; load it with "
                "fbl_pin.load_robot or load_urdf to use it with another engine"
            )
        return self.urdf

    def kinematic_signature(self) -> bytes:
        """Everything of the model that inertial edits leave alone, as bytes.

        Two robots with equal signatures differ at most in their inertial parameters
        (masses, centres of mass, inertias): the joint types, the tree, the joint
        placements, the armature and the gravity are the same. Plants and the compiled
        loop accept parameter changes between such robots only.
        """
        model = self.model
        parts = [
            repr([model.joints[i].shortname() for i in range(1, model.njoints)]).encode(),
            np.asarray(model.gravity.linear, dtype=float).tobytes(),
            np.asarray(model.armature, dtype=float).tobytes(),
            np.asarray(list(model.parents), dtype=np.int64).tobytes(),
        ]
        parts += [
            np.asarray(model.jointPlacements[i].homogeneous).tobytes()
            for i in range(1, model.njoints)
        ]
        return b"\0".join(parts)

    def frame_names(self) -> list[str]:
        """Names of all frames of the model (links, joints, fixed frames)."""
        return [str(frame.name) for frame in self.model.frames]

    # -- numeric dynamics (Pinocchio) ----------------------------------------------------
    def inverse_dynamics(self, q: NDArray, v: NDArray, a: NDArray) -> NDArray[np.float64]:
        """Joint torques τ = M(q) a + h(q, v) by RNEA [N m or N]."""
        return pin.rnea(self.model, self.data, *self._vectors(q=q, v=v, a=a))

    def forward_dynamics(self, q: NDArray, v: NDArray, tau: NDArray) -> NDArray[np.float64]:
        """Joint accelerations q̈ = M(q)⁻¹ (τ − h(q, v)) by ABA [rad/s²]."""
        return pin.aba(self.model, self.data, *self._vectors(q=q, v=v, tau=tau))

    def mass_matrix(self, q: NDArray) -> NDArray[np.float64]:
        """Joint-space inertia matrix M(q) by CRBA, symmetric [kg m²]."""
        return pin.crba(self.model, self.data, *self._vectors(q=q))

    def nonlinear_effects(self, q: NDArray, v: NDArray) -> NDArray[np.float64]:
        """Coriolis, centrifugal and gravity torques h(q, v) = V(q, v) + G(q) [N m]."""
        return pin.nonLinearEffects(self.model, self.data, *self._vectors(q=q, v=v))

    def gravity_torque(self, q: NDArray) -> NDArray[np.float64]:
        """Gravity torques G(q) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, *self._vectors(q=q))

    def frame_position(self, q: NDArray, frame: str) -> NDArray[np.float64]:
        """World position of ``frame`` at configuration ``q`` [m]."""
        frame_id = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, *self._vectors(q=q))
        return self.data.oMf[frame_id].translation.copy()

    def _vectors(self, **vectors: NDArray) -> list[NDArray[np.float64]]:
        """The named vectors checked to be finite and of size nq (for the methods above).

        ``q`` (always the first) is returned as Pinocchio's configuration.
        """
        checked = [check_vector(name, value, self.nq) for name, value in vectors.items()]
        if "q" in vectors:
            checked[0] = self.configuration(checked[0])
        return checked

    def frame_id(self, frame: str) -> int:
        """Index of ``frame`` in the model.

        Raises
        ------
        InvalidArgument
            If the model has no frame of that name.
        """
        if not self.model.existFrame(frame):
            raise InvalidArgument(
                f"robot {self.name!r} has no frame {frame!r}; frames: {self.frame_names()}"
            )
        return int(self.model.getFrameId(frame))

    # -- editing inertial parameters ---------------------------------------------------
    def copy(self) -> Robot:
        """Return an independent copy (own model and data, same joint limit)."""
        return Robot(
            self.model,
            self.name,
            self.source,
            copy.deepcopy(self.visual_model),
            copy.deepcopy(self.collision_model),
            self.urdf,
            max_joints=self.max_joints,
            locked_joints=self.locked_joints,
        )

    def with_masses(self, masses: Sequence[float] | NDArray) -> Robot:
        """Return a copy whose bodies have the given masses; this robot is unchanged.

        Each body keeps its centre of mass, and its rotational inertia scales with its mass
        (a change of density). For the thesis's point masses this is exactly a change of
        m1 and m2 (thesis §5.1: m1 2 → 2.5 kg, m2 3 → 1 kg is ``with_masses([2.5, 1.0])``).

        Parameters
        ----------
        masses : sequence of float
            New mass of each joint's body [kg], in the order of ``q``, each finite and ≥ 0.

        Raises
        ------
        InvalidArgument
            If ``masses`` has the wrong size, is not finite or is negative, gives mass to a
            massless body, or gives a body a non-finite inertia (a mass too large to
            represent).
        """
        new_masses = check_nonnegative_vector("masses", masses, self.nq)
        old_masses = self.masses
        factors = np.ones(self.nq)
        for i, (new, old) in enumerate(zip(new_masses, old_masses, strict=True)):
            if old == 0.0 and new != 0.0:
                raise InvalidArgument(
                    f"masses[{i}]: body of joint {self.joint_names[i]!r} is massless, so its "
                    "centre of mass is undefined; use with_payload() to add a mass at a frame"
                )
            with np.errstate(over="ignore"):
                factors[i] = new / old if old > 0.0 else 1.0
        return self._scaled(factors, "with_masses")

    def with_mass_scale(self, factors: Sequence[float] | NDArray) -> Robot:
        """Return a copy whose body inertias are scaled by ``factors`` (one per joint).

        Parameters
        ----------
        factors : sequence of float
            Non-negative, finite scale of each body's mass and rotational inertia; 1
            keeps it.

        Raises
        ------
        InvalidArgument
            If ``factors`` has the wrong size, is not finite or is negative, or a factor
            makes a body's mass or inertia overflow to infinity.
        """
        scale = check_nonnegative_vector("factors", factors, self.nq)
        return self._scaled(scale, "with_mass_scale")

    def _scaled(self, factors: NDArray[np.float64], method: str) -> Robot:
        """A copy with each body's mass and rotational inertia times ``factors``, checked."""
        edited = self.copy()
        for i, factor in enumerate(factors, start=1):
            inertia = edited.model.inertias[i]
            with np.errstate(over="ignore", invalid="ignore"):
                mass = float(factor) * float(inertia.mass)
                tensor = float(factor) * np.asarray(inertia.inertia, dtype=float)
            if not math.isfinite(mass) or not np.all(np.isfinite(tensor)):
                overflow = "a rotational inertia that is not finite"
                if not math.isfinite(mass):
                    overflow = f"a mass of {mass:g} kg"
                raise InvalidArgument(
                    f"{method} on robot {self.name!r} would give the body of joint "
                    f"{self.joint_names[i - 1]!r} {overflow} (scale {float(factor):g}); "
                    "expected finite, non-negative masses and physical inertias"
                )
            edited.model.inertias[i] = pin.Inertia(mass, inertia.lever.copy(), tensor)
        return edited._checked_edit(method)

    def with_payload(
        self, mass: float, frame: str, offset: Sequence[float] | NDArray = (0.0, 0.0, 0.0)
    ) -> Robot:
        """Return a copy carrying a point mass rigidly attached to ``frame``.

        Parameters
        ----------
        mass : float
            Payload mass [kg], finite and ≥ 0.
        frame : str
            Frame the payload is attached to (e.g. ``"tip"`` or a link name).
        offset : array_like, shape (3,)
            Position of the payload in ``frame`` [m], finite.

        Raises
        ------
        InvalidArgument
            If an argument is not finite or the mass is negative, the frame does not exist
            or is fixed to the base, or the loaded body's inertia overflows to infinity
            (a mass or offset too large to represent).
        """
        mass = check_positive("mass", mass, allow_zero=True)
        offset_in_frame = check_vector("offset", offset, 3)
        edited = self.copy()
        frame_data = edited.model.frames[edited.frame_id(frame)]
        if frame_data.parentJoint == 0:
            raise InvalidArgument(f"frame {frame!r} is fixed to the base; a payload there is inert")
        lever = frame_data.placement.act(offset_in_frame)
        payload = pin.Inertia(mass, lever, np.zeros((3, 3)))
        joint = frame_data.parentJoint
        edited.model.inertias[joint] = edited.model.inertias[joint] + payload
        return edited._checked_edit("with_payload")

    def _checked_edit(self, method: str) -> Robot:
        """Give this edited robot fresh data, once its bodies pass the load-time checks.

        Raises
        ------
        InvalidArgument
            If a body's mass is negative or not finite, its centre of mass is not finite or
            its rotational inertia is not physical.
        """
        problem = first_body_problem(self.model)
        if problem is not None:
            raise InvalidArgument(
                f"{method} on robot {self.name!r} would give {problem}; "
                "expected finite, non-negative masses and physical inertias"
            )
        self.data = self.model.createData()
        return self

    def __repr__(self) -> str:
        return f"Robot(name={self.name!r}, nq={self.nq}, source={self.source!r})"


def builtin_urdf(name: str) -> Path:
    """Path of a URDF shipped with fbl_pin (see :data:`BUILTIN_ROBOTS`)."""
    if name not in BUILTIN_ROBOTS:
        raise RobotNotFound(f"no built-in robot {name!r}; built-in robots: {BUILTIN_ROBOTS}")
    # Beside this module, as the kernel's sources are (importlib.resources would cost every
    # process ~4 ms of imports for the same folder).
    return Path(__file__).parent / "urdf" / f"{name}.urdf"


def load_robot(source: str | Path, *, max_joints: int = MAX_JOINTS, geometry: bool = True) -> Robot:
    """Load a robot by built-in name, URDF path or example-robot-data name.

    Parameters
    ----------
    source : str or Path
        ``"two_link"`` (the thesis's arm), a path to a ``.urdf`` file, or an
        example-robot-data name such as ``"ur5"``, ``"panda"``, ``"double_pendulum"``
        (optionally prefixed ``"example-robot-data:"``, as in ``Robot.source``).
    max_joints : int, optional
        Most movable joints the robot may have (:data:`MAX_JOINTS` by default).
    geometry : bool
        Also load the visual and collision meshes (for meshcat). ``False`` builds the
        kinematic and inertial model only, with the same checks: the same dynamics, in a
        fraction of the time (example-robot-data's loaders spend seconds, up to some 20 s
        for the SO-101, reading meshes and building collision trees).

    Raises
    ------
    InvalidArgument
        If ``max_joints`` is not a positive integer.
    RobotNotFound
        If the file does not exist or the name is unknown.
    InvalidRobot
        If the URDF is malformed, has more than ``max_joints`` movable joints, describes
        bad physics (see the module's rules) or no controllable arm.

    Examples
    --------
    The thesis's arm has two revolute joints, so two angles and two velocities:

    >>> from fbl_pin import load_robot
    >>> arm = load_robot("two_link")
    >>> arm.nq, arm.nv
    (2, 2)
    """
    max_joints = _check_max_joints(max_joints)
    text = str(source)
    if text.startswith(EXAMPLE_ROBOT_DATA_PREFIX):
        name = text.removeprefix(EXAMPLE_ROBOT_DATA_PREFIX)
        return _load_example_robot(name, max_joints, geometry=geometry)
    if text in BUILTIN_ROBOTS:
        robot = load_urdf(builtin_urdf(text), name=text, max_joints=max_joints, geometry=geometry)
        robot.source = text  # portable: results name the built-in, not this install's path
        return robot
    if text.endswith(".urdf") or "/" in text or isinstance(source, Path):
        return load_urdf(Path(text), max_joints=max_joints, geometry=geometry)
    return _load_example_robot(text, max_joints, geometry=geometry)


def load_urdf(
    path: str | Path,
    name: str | None = None,
    *,
    max_joints: int = MAX_JOINTS,
    geometry: bool = True,
) -> Robot:
    """Load and validate a URDF file.

    The XML is checked before Pinocchio builds anything (joint count, masses, inertias,
    origins, axes: see the module's rules), and what Pinocchio built is compared with it.

    Parameters
    ----------
    path : str or Path
        URDF file. Mesh references are resolved relative to the file's folder.
    name : str, optional
        Robot name; the URDF's ``<robot name>`` by default.
    max_joints : int, optional
        Most movable (non-fixed) joints the file may have (:data:`MAX_JOINTS` by
        default). Pinocchio's data grows with about the cube of the joint count, so a
        larger file is refused before anything is built.
    geometry : bool
        Also load the visual and collision meshes (see :func:`load_robot`).

    Raises
    ------
    InvalidArgument
        If ``path`` is not a str or Path, or ``max_joints`` is not a positive integer.
    RobotNotFound
        If the file does not exist or is a folder.
    InvalidRobot
        If the file is not a well-formed, valid URDF, has more than ``max_joints`` movable
        joints, describes bad physics (the message names the link or joint), or describes
        no controllable arm.
    """
    if not isinstance(path, str | Path):
        raise InvalidArgument(f"path must be a str or Path; got {type(path).__name__}")
    max_joints = _check_max_joints(max_joints)
    path = Path(path)
    if path.is_dir():
        raise RobotNotFound(f"{str(path)!r} is a folder; give the path of a .urdf file")
    if not path.is_file():
        raise RobotNotFound(f"URDF file {str(path)!r} does not exist")
    root = _parse_urdf(path)
    _check_joint_count(root, path, max_joints)
    inertials = read_urdf_physics(root, path)
    _validate_with_yourdfpy(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as error:
        raise InvalidRobot(f"Pinocchio cannot build a model from {str(path)!r}: {error}") from error
    robot_name = name or root.get("name") or path.stem
    _check_structure(model, robot_name, str(path), max_joints)
    check_built_inertias(model, inertials, path, every_link=True)
    visual_model = _geometry(model, path, pin.GeometryType.VISUAL) if geometry else None
    collision_model = _geometry(model, path, pin.GeometryType.COLLISION) if geometry else None
    return _built_robot(
        model, robot_name, str(path), visual_model, collision_model, path, max_joints
    )


def _parse_urdf(path: Path) -> ElementTree.Element:
    """The root ``<robot>`` element of the URDF file ``path``."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise InvalidRobot(f"URDF file {str(path)!r} is not well-formed XML: {error}") from error
    if root.tag != "robot":
        raise InvalidRobot(f"URDF file {str(path)!r} has root <{root.tag}>, expected <robot>")
    return root


def _validate_with_yourdfpy(path: Path) -> None:
    """Refuse a URDF that yourdfpy rejects; a text it accepted before is not parsed again.

    yourdfpy imports trimesh and SciPy (most of a second), and its verdict depends only on
    the file's text (no mesh is read), so a file whose bytes were validated once by this
    installation of yourdfpy (its files' path, size and time) is remembered by their
    SHA-256 in the cache (``urdf-valid/``).
    """
    import hashlib
    import importlib.util

    try:
        text = path.read_bytes()
        spec = importlib.util.find_spec("yourdfpy")  # finds it without importing it
        origin = Path(spec.origin if spec is not None and spec.origin else "").with_name("urdf.py")
        stat = origin.stat()
        installed = f"{origin}\0{stat.st_size}\0{stat.st_mtime_ns}".encode()
    except (OSError, ImportError):
        text, installed = b"", b""
    digest = hashlib.sha256(installed + b"\0" + text).hexdigest()
    marker = cache_root() / "urdf-valid" / digest[:32]
    if text and marker.is_file():
        return
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as error:  # yourdfpy raises bare ValueError/KeyError/AttributeError
        raise InvalidRobot(f"URDF file {str(path)!r} is not a valid URDF: {error}") from error
    if not urdf.validate():
        raise InvalidRobot(f"URDF file {str(path)!r} failed URDF validation (yourdfpy)")
    if text:
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
        except OSError:
            pass  # a read-only cache: validated again next time


def _geometry(model: pin.Model, path: Path, kind: pin.GeometryType) -> pin.GeometryModel | None:
    try:
        return pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=[str(path.parent)])
    except (RuntimeError, ValueError):
        return None  # meshes missing: dynamics still work, only visualisation is lost


def _load_example_robot(name: str, max_joints: int = MAX_JOINTS, *, geometry: bool = True) -> Robot:
    import example_robot_data
    from example_robot_data.robots_loader import ROBOTS

    if name not in ROBOTS:
        known = ", ".join(sorted(ROBOTS))
        raise RobotNotFound(
            f"unknown robot {name!r}: not built-in {BUILTIN_ROBOTS}, not a .urdf path, and not "
            f"an example-robot-data name ({known})"
        )
    # The loader allocates Pinocchio's data itself, so the joint count of its URDF is
    # checked before it runs; the URDF's physics are checked (as by load_urdf) once the
    # model is known to be a controllable arm, so that a floating base is reported as such.
    urdf = _example_robot_urdf(ROBOTS[name])
    source = f"{EXAMPLE_ROBOT_DATA_PREFIX}{name}"
    if not geometry and urdf is not None:
        model = example_robot_model(name, urdf)
        _check_example_robot(model, name, urdf, max_joints)
        return _built_robot(model, name, source, None, None, urdf, max_joints)
    root = None if urdf is None else _parse_urdf(urdf)
    if urdf is not None and root is not None:
        _check_joint_count(root, urdf, max_joints)
    try:
        if name in DESK_MOUNTED_ARMS:
            fixed = type(ROBOTS[name].__name__, (ROBOTS[name],), {"free_flyer": False})
            wrapper = fixed().robot
        else:
            wrapper = example_robot_data.load(name)
    except (ImportError, OSError, RuntimeError, ValueError) as error:
        raise InvalidRobot(f"example-robot-data cannot load {name!r}: {error}") from error
    _check_structure(wrapper.model, name, source, max_joints)
    if urdf is not None and root is not None:
        # Some loaders build their model from a part of the URDF (talos_legs): links
        # without a body in the model are not compared.
        inertials = read_urdf_physics(root, urdf)
        check_built_inertias(wrapper.model, inertials, urdf, every_link=False)
    return _built_robot(
        wrapper.model,
        name,
        source,
        wrapper.visual_model,
        wrapper.collision_model,
        Path(wrapper.urdf),
        max_joints,
    )


def _built_robot(
    model: pin.Model,
    name: str,
    source: str,
    visual_model: pin.GeometryModel | None,
    collision_model: pin.GeometryModel | None,
    urdf: Path,
    max_joints: int,
) -> Robot:
    """The loaded robot, its joints that move no mass locked (see the module's rules)."""
    massless = massless_joints(model)
    locked = [str(model.names[joint]) for joint in massless]
    if massless and len(massless) < model.njoints - 1:
        neutral = pin.neutral(model)
        geometries = [g for g in (visual_model, collision_model) if g is not None]
        if geometries:
            model, reduced = pin.buildReducedModel(model, geometries, massless, neutral)
            reduced = list(reduced)
            visual_model = reduced.pop(0) if visual_model is not None else None
            collision_model = reduced.pop(0) if collision_model is not None else None
        else:
            model = pin.buildReducedModel(model, massless, neutral)
    else:
        locked = []
    return Robot(
        model,
        name,
        source,
        visual_model,
        collision_model,
        urdf,
        max_joints=max_joints,
        locked_joints=locked,
    )


def massless_joints(model: pin.Model) -> list[int]:
    """Indices of the joints of ``model`` whose whole subtree has no mass.

    Such a joint moves nothing: its row of the mass matrix is zero. (A massless body has
    a zero inertia too: the loaders refuse any other.)
    """
    data = model.createData()
    pin.computeSubtreeMasses(model, data)
    return [joint for joint in range(1, model.njoints) if data.mass[joint] == 0.0]


def example_robot_model(name: str, urdf: Path) -> pin.Model:
    """The Pinocchio model example-robot-data's loader of ``name`` builds, without meshes.

    The loader's root joint (a free-flyer if it adds one; none for
    :data:`DESK_MOUNTED_ARMS`) and, when its SRDF states them, its rotor parameters (the
    armature, rotor inertia times gear ratio squared) are those of the loader.

    Raises
    ------
    InvalidRobot
        If Pinocchio cannot build the model.
    """
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    loader = ROBOTS[name]
    floating = bool(getattr(loader, "free_flyer", False)) and name not in DESK_MOUNTED_ARMS
    try:
        if floating:
            model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromUrdf(str(urdf))
        srdf_name = getattr(loader, "srdf_filename", "")
        if srdf_name and getattr(loader, "has_rotor_parameters", False):
            srdf_subpath = os.path.join(loader.path, loader.srdf_subpath, srdf_name)
            srdf = os.path.join(loader.model_path or getModelPath(srdf_subpath), srdf_subpath)
            pin.loadRotorParameters(model, srdf, False)
            model.armature = np.multiply(
                np.ravel(model.rotorInertia), np.square(np.ravel(model.rotorGearRatio))
            )
    except (OSError, RuntimeError, ValueError) as error:
        raise InvalidRobot(
            f"Pinocchio cannot build {name!r} from {str(urdf)!r}: {error}"
        ) from error
    return model


def _check_example_robot(model: pin.Model, name: str, urdf: Path, max_joints: int) -> None:
    """The checks of :func:`load_robot` on a model built from an example-robot-data URDF.

    For :mod:`fbl_pin.catalogue`, which builds the model without meshes.

    Raises
    ------
    InvalidRobot
        With the message loading would give.
    """
    root = _parse_urdf(urdf)
    _check_joint_count(root, urdf, max_joints)
    _check_structure(model, name, f"{EXAMPLE_ROBOT_DATA_PREFIX}{name}", max_joints)
    check_built_inertias(model, read_urdf_physics(root, urdf), urdf, every_link=False)
    problem = first_body_problem(model)
    if problem is not None:
        raise InvalidRobot(f"robot {name!r} has a bad model: it gives {problem}")


def _example_robot_urdf(loader: Any) -> Path | None:
    """The URDF file an example-robot-data loader class reads, or ``None`` (SDF, missing).

    Mirrors ``example_robot_data.utils.RobotLoader.__init__`` without building anything.
    """
    from example_robot_data.robots_loader import getModelPath

    filename = getattr(loader, "urdf_filename", "")
    if not filename:
        return None
    subpath = os.path.join(loader.path, loader.urdf_subpath, filename)
    try:
        model_path = loader.model_path or getModelPath(subpath)
    except OSError:
        return None  # the loader itself will fail and say so
    path = (Path(model_path) / subpath).resolve()
    return path if path.is_file() else None


# -- validation of the URDF's physics ---------------------------------------------------
_RAISE_LIMIT_HINT = (
    "fbl_pin refuses it because Pinocchio's data grows with about the cube of the joint "
    "count (20 MB at 64 joints, 1.1 GB at 256); if the robot really has that many joints, "
    "pass max_joints={count} (or more) to fbl_pin.load_urdf, fbl_pin.load_robot or Robot"
)


def _check_structure(model: pin.Model, name: str, source: str, max_joints: int) -> None:
    """Refuse a model fbl_pin cannot control, before anything is allocated for it.

    Raises
    ------
    InvalidRobot
        If the model has more than ``max_joints`` joints, no actuated joint, or joints
        whose configuration space differs from their tangent space.
    """
    joints = int(model.njoints) - 1
    if joints > max_joints:
        raise InvalidRobot(
            f"robot {name!r} ({source}) has {joints} joints, more than max_joints = "
            f"{max_joints}; {_RAISE_LIMIT_HINT.format(count=joints)}"
        )
    if model.nv == 0:
        raise InvalidRobot(
            f"robot {name!r} ({source}) has no actuated joint; "
            "give a URDF with at least one revolute or prismatic joint"
        )
    for index in range(1, model.njoints):
        problem = _joint_problem(model, index)
        if problem is not None:
            raise InvalidRobot(f"robot {name!r} ({source}) {problem}")


def _joint_problem(model: pin.Model, index: int) -> str | None:
    """Why joint ``index`` of ``model`` is out of fbl_pin's scope, or ``None``."""
    joint = model.joints[index]
    kind = joint.shortname()
    label = f"joint {str(model.names[index])!r}"
    if kind in FLOATING_BASE_JOINTS:
        where = "its root joint" if model.parents[index] == 0 else label
        return (
            f"has a floating base ({where} is a {FLOATING_BASE_JOINTS[kind]} joint, "
            f"{kind}, nq = {joint.nq}, nv = {joint.nv}): fbl_pin controls fixed-base arms "
            "only; build the model without a root joint (pinocchio.buildModelFromUrdf(path) "
            "with no root_joint) if the arm is bolted to the world"
        )
    if kind not in JOINT_TYPES:
        return (
            f"has {label} of type {kind} (nq = {joint.nq}, nv = {joint.nv}); fbl_pin "
            "supports revolute, continuous and prismatic joints only"
        )
    return None


def _check_max_joints(max_joints: Any) -> int:
    """``max_joints`` as an int ≥ 1, or :class:`InvalidArgument`."""
    if isinstance(max_joints, bool) or not isinstance(max_joints, int | np.integer):
        raise InvalidArgument(
            f"max_joints must be a positive integer; got {type(max_joints).__name__} {max_joints!r}"
        )
    if max_joints < 1:
        raise InvalidArgument(f"max_joints must be a positive integer; got {max_joints}")
    return int(max_joints)


def _check_joint_count(root: ElementTree.Element, path: Path, max_joints: int) -> None:
    """Refuse a URDF with more than ``max_joints`` movable joints, before building it.

    Only the ``<joint>`` children of ``<robot>`` count (``<transmission>`` elements name
    joints too), and fixed joints do not: Pinocchio merges them into their parent body.
    """
    count = sum(1 for joint in root.findall("joint") if joint.get("type") != "fixed")
    if count > max_joints:
        raise InvalidRobot(
            f"URDF file {str(path)!r} has {count} movable joints, more than max_joints = "
            f"{max_joints}; {_RAISE_LIMIT_HINT.format(count=count)}"
        )
