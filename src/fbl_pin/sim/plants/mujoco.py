"""MuJoCo as a second, independent plant, compiled from the arm's own URDF.

Why it exists: MuJoCo is the simulator most users check a controller against, and a
second engine shows that a result is not an artefact of Pinocchio. The plant is built so
that, with the URDF's own parameters, it is the same physics as
:class:`~fbl_pin.PinocchioPlant`:

- the URDF's ``<visual>`` and ``<collision>`` elements are stripped (no mesh is resolved),
  and so are ``<mimic>`` elements: Pinocchio's model (built without mimic support) keeps
  such joints independent, where MuJoCo would add an equality constraint;
- compiler options: ``fusestatic="true"``, so every link fixed to a moving link merges into
  it and MuJoCo has exactly one body per joint, like Pinocchio's model (the joint frame is
  the body frame in both); ``discardvisual``;
- **tiny or zero inertias**: MuJoCo's compiler refuses a moving body whose mass or
  inertia is below ``mjMINVAL`` (the thesis arm's point masses). The plant compiles with
  ``boundinertia`` = ``boundmass`` = 1e-12 and then writes Pinocchio's inertial parameters
  of every body (mass, centre of mass, principal inertias and axes) into the ``MjModel``
  and calls ``mj_setConst``: the bound only lets the model compile, it does not change
  the physics (MuJoCo accepts zero inertias at run time);
- contacts and joint limits are disabled; gravity is the model's; MuJoCo's RK4 with
  ``timestep = dt / substeps``; the held torque goes into ``qfrc_applied``;
- damping, armature and Coulomb friction (``dof_damping``, ``dof_armature``,
  ``dof_frictionloss``) are what the URDF states (``<dynamics damping friction>``; zero
  when it states nothing), or the values given to the constructor. Pinocchio's ABA models
  none of them, so they are the "unmodelled dynamics" of a more realistic plant.

A URDF ``continuous`` joint is a MuJoCo hinge without limits, whose ``qpos`` is the angle
itself: exactly fbl_pin's joint coordinate (see :mod:`fbl_pin.robot`), so the plant's state
needs no mapping; Pinocchio's (cos, sin) configuration is formed only where Pinocchio is
called (:meth:`fbl_pin.Robot.configuration`).

Parameter changes (masses, a payload, any inertial edit of the same arm) are written into
the ``MjModel`` the same way, followed by ``mj_setConst``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator
from contextlib import contextmanager
from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validation import check_nonnegative_vector, check_vector
from ...exceptions import InvalidRobot
from ...robot import Robot
from ..divergence import diverged
from ..plant import Plant, StageTorque

#: Lower bound of masses and inertias while MuJoCo compiles the URDF [kg, kg m²]; the
#: real values are written afterwards (see the module notes).
COMPILE_BOUND = 1e-12


class MuJoCoPlant(Plant):
    """The arm simulated by MuJoCo (``mj_step`` with RK4), built from its URDF.

    Parameters
    ----------
    robot : Robot
        The arm; its URDF (``Robot.source``) is compiled by MuJoCo, its Pinocchio
        inertias are written into the MuJoCo model.
    dt : float
        Sample period [s].
    substeps : int
        MuJoCo steps per sample period (``timestep = dt / substeps``).
    damping, armature, frictionloss : array_like, shape (nq,), optional
        Viscous damping [N m s/rad], rotor inertia [kg m²] and Coulomb friction [N m] of
        each joint; the URDF's values (zero where it states none) by default.

    Raises
    ------
    InvalidRobot
        If MuJoCo cannot compile the URDF (the message names the file and gives MuJoCo's
        own), or its joints do not match the robot's.
    """

    engine: ClassVar[str] = "mujoco"

    def __init__(
        self,
        robot: Robot,
        *,
        dt: float = 1e-3,
        substeps: int = 1,
        damping: ArrayLike | None = None,
        armature: ArrayLike | None = None,
        frictionloss: ArrayLike | None = None,
    ):
        super().__init__(robot, dt=dt, substeps=substeps)
        self.model = _compile(robot)
        self.data = mujoco.MjData(self.model)
        # Work space of mj_setConst and of the model queries, so that neither touches the
        # state of a run (mj_setConst writes qpos0 into the data it is given).
        self._scratch = mujoco.MjData(self.model)
        self._dofs = _dof_order(self.model, robot)
        self._bodies = [int(self.model.jnt_bodyid[self.model.dof_jntid[d]]) for d in self._dofs]
        model = self.model
        for name, field, value in (
            ("damping", model.dof_damping, damping),
            ("armature", model.dof_armature, armature),
            ("frictionloss", model.dof_frictionloss, frictionloss),
        ):
            if value is not None:
                field[self._dofs] = check_nonnegative_vector(name, value, robot.nq)
        model.opt.timestep = self.dt / self.substeps
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        model.opt.gravity[:] = np.asarray(robot.model.gravity.linear, dtype=float)
        model.opt.disableflags |= (
            mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
        )
        self._identity = self._dofs == list(range(robot.nq))
        self.set_inertias(robot)

    @property
    def damping(self) -> NDArray[np.float64]:
        """Viscous damping of each joint [N m s/rad]."""
        return self.model.dof_damping[self._dofs].copy()

    @property
    def q(self) -> NDArray[np.float64]:
        """Joint positions now [rad or m], in the robot's joint order."""
        return self.data.qpos[self._dofs] if not self._identity else self.data.qpos.copy()

    @property
    def v(self) -> NDArray[np.float64]:
        """Joint velocities now [rad/s or m/s], in the robot's joint order."""
        return self.data.qvel[self._dofs] if not self._identity else self.data.qvel.copy()

    def _set_state(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._dofs] = q
        self.data.qvel[self._dofs] = v

    def set_inertias(self, robot: Robot) -> None:
        """Write the inertias of ``robot``'s bodies into the MuJoCo model (``mj_setConst``)."""
        model = self.model
        for joint, body in enumerate(self._bodies, start=1):
            inertia = robot.model.inertias[joint]
            principal, axes = np.linalg.eigh(np.asarray(inertia.inertia, dtype=float))
            if np.linalg.det(axes) < 0.0:
                axes[:, 0] = -axes[:, 0]
            quaternion = np.empty(4)
            mujoco.mju_mat2Quat(quaternion, axes.flatten())
            model.body_mass[body] = inertia.mass
            model.body_ipos[body] = np.asarray(inertia.lever, dtype=float)
            model.body_inertia[body] = np.maximum(principal, 0.0)
            model.body_iquat[body] = quaternion
        with _captured_warnings() as warnings:
            mujoco.mj_setConst(model, self._scratch)
        if warnings:
            raise InvalidRobot(
                f"MuJoCo cannot simulate the inertias of {robot.name!r}: {warnings[0].strip()}"
            )

    def advance(
        self, torque: NDArray[np.float64], stage_torque: StageTorque | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``substeps`` calls of ``mj_step`` under the held torque; see :meth:`Plant.advance`.

        MuJoCo reports a bad state (a singular inertia, a non-finite acceleration) through
        its warning handler and then *resets* the simulation; the plant takes the warning
        (instead of MuJoCo writing ``MUJOCO_LOG.TXT`` into the working folder) and stops
        the run with the time and state.
        """
        model, data = self.model, self.data
        if self._identity:
            data.qfrc_applied[:] = torque
        else:
            data.qfrc_applied[self._dofs] = torque
        q, v = self.q, self.v
        with _captured_warnings() as warnings:
            for _ in range(self.substeps):
                mujoco.mj_step(model, data)
        if warnings:
            raise diverged(self.time, q, v, f"MuJoCo: {warnings[0].strip()}")
        self._samples += 1
        return self.q, self.v

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """MuJoCo's joint-space inertia matrix at ``q`` [kg m²], in the robot's joint order.

        Evaluated on a scratch copy of the data: the plant's own state is untouched.
        """
        scratch = self._at(q, np.zeros(self.nq))
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, full)
        return full[np.ix_(self._dofs, self._dofs)]

    def bias_forces(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """MuJoCo's Coriolis, centrifugal and gravity torques ``qfrc_bias`` [N m]."""
        return self._at(q, v).qfrc_bias[self._dofs].copy()

    def _at(self, q: ArrayLike, v: ArrayLike) -> mujoco.MjData:
        """The scratch data after ``mj_forward`` at the checked state ``(q, v)``."""
        scratch = self._scratch
        mujoco.mj_resetData(self.model, scratch)
        scratch.qpos[self._dofs] = check_vector("q", q, self.nq)
        scratch.qvel[self._dofs] = check_vector("v", v, self.nq)
        mujoco.mj_forward(self.model, scratch)
        return scratch


@contextmanager
def _captured_warnings() -> Iterator[list[str]]:
    """MuJoCo's warnings of the block, collected instead of written to ``MUJOCO_LOG.TXT``."""
    warnings: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(warnings.append)
    try:
        yield warnings
    finally:
        mujoco.set_mju_user_warning(previous)


def _compile(robot: Robot) -> mujoco.MjModel:
    """MuJoCo's model of ``robot``'s URDF, without geometry, with fbl_pin's compiler options."""
    path = robot.urdf_path()
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise InvalidRobot(f"cannot read the URDF {str(path)!r} for MuJoCo: {error}") from error
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in root.iter("joint"):  # Pinocchio's model keeps mimic joints independent
        for element in joint.findall("mimic"):
            joint.remove(element)
    for old in root.findall("mujoco"):
        root.remove(old)
    options = ElementTree.Element("mujoco")
    ElementTree.SubElement(
        options,
        "compiler",
        discardvisual="true",
        fusestatic="true",
        boundmass=repr(COMPILE_BOUND),
        boundinertia=repr(COMPILE_BOUND),
    )
    root.insert(0, options)
    try:
        with _captured_warnings():
            return mujoco.MjModel.from_xml_string(ElementTree.tostring(root, encoding="unicode"))
    except ValueError as error:
        raise InvalidRobot(f"MuJoCo cannot compile the URDF {str(path)!r}: {error}") from error


def _dof_order(model: mujoco.MjModel, robot: Robot) -> list[int]:
    """MuJoCo's velocity index of each of the robot's joints, matched by name."""
    dofs = []
    for name in robot.joint_names:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise InvalidRobot(
                f"MuJoCo's model of {robot.name!r} has no joint {name!r}; its joints: "
                + ", ".join(
                    str(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i))
                    for i in range(model.njnt)
                )
            )
        dofs.append(int(model.jnt_dofadr[joint]))
    if model.nv != robot.nq or model.nq != robot.nq:
        raise InvalidRobot(
            f"MuJoCo's model of {robot.name!r} has nq = {model.nq}, nv = {model.nv}; the robot "
            f"has {robot.nq} joints"
        )
    return dofs
