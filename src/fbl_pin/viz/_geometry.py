"""Pinocchio-side helpers of the scene: the ghost's geometry, frame paths, animation poses."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..robot import Robot
from ._meshcat import MeshcatVisualizer

try:
    from coal import BVHModelBase
except ImportError:  # Pinocchio without coal: meshes keep their files and materials
    _TRIANGLE_MESHES: tuple[type, ...] = ()
else:
    _TRIANGLE_MESHES = (BVHModelBase,)

_VISUAL = pin.GeometryType.VISUAL


def ghost_model(visual_model: pin.GeometryModel) -> pin.GeometryModel:
    """Copy of ``visual_model`` whose meshes take the ghost's colour and opacity.

    meshcat's viewer draws a Collada (``.dae``) file with the file's own materials, so the
    ghost would look like the actual arm. Pinocchio also holds each mesh as a triangle mesh
    (coal BVH); without its file path the mesh is sent as triangles, which take the given
    material.
    """
    ghost = visual_model.copy()
    for geometry in ghost.geometryObjects:
        if isinstance(geometry.geometry, _TRIANGLE_MESHES):
            geometry.meshPath = ""
    return ghost


def add_placements(frame: Any, arm: MeshcatVisualizer, q: NDArray[np.float64]) -> None:
    """Key the pose of each visual geometry of ``arm`` at ``q`` into an animation frame.

    Parameters
    ----------
    frame : meshcat.animation.AnimationFrameVisualizer
        The frame being keyed.
    arm : pinocchio.visualize.MeshcatVisualizer
        The arm whose visual geometries move.
    q : numpy.ndarray, shape (model.nq,)
        Pinocchio configuration of the arm at this frame (see :func:`configurations`).
    """
    pin.forwardKinematics(arm.model, arm.data, q)
    pin.updateGeometryPlacements(arm.model, arm.data, arm.visual_model, arm.visual_data)
    for index, geometry in enumerate(arm.visual_model.geometryObjects):
        # Rigid pose only: meshcat keys position and quaternion; the mesh scale set by
        # display() stays on the node.
        pose = arm.visual_data.oMg[index].homogeneous
        frame[arm.getViewerNodeName(geometry, _VISUAL)].set_transform(pose)


def configurations(robot: Robot, trajectory: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pinocchio's configuration (``model.nq`` columns) of each row of joint coordinates.

    A continuous joint's angle becomes its (cos, sin); without continuous joints the
    trajectory itself is returned.
    """
    if not robot.has_continuous_joints:
        return trajectory
    return np.array([robot.configuration(q) for q in trajectory])


def frame_origins(robot: Robot, trajectory: NDArray[np.float64]) -> NDArray[np.float64]:
    """World positions of every frame of the model along ``trajectory`` [m].

    Parameters
    ----------
    robot : Robot
        The arm.
    trajectory : numpy.ndarray, shape (N, model.nq)
        Pinocchio configurations (:func:`configurations` of the joint coordinates).

    Returns
    -------
    numpy.ndarray, shape (N, nframes, 3)
        Origin of frame ``i`` at sample ``k`` in row ``[k, i]`` [m].
    """
    model = robot.model
    data = model.createData()
    origins = np.empty((trajectory.shape[0], model.nframes, 3))
    for k, q in enumerate(trajectory):
        pin.framesForwardKinematics(model, data, q)
        for i in range(model.nframes):
            origins[k, i] = data.oMf[i].translation
    return origins
