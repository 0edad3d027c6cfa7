"""The scene of a run in a meshcat viewer: the arm, its ghost, the traces, the animation."""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from ._camera import place_camera
from ._geometry import add_placements, configurations, frame_origins, ghost_model
from ._meshcat import MeshcatVisualizer, meshcat
from ._run import Run

#: Viewer node under which every object of a run is placed.
ROOT_NODE = "fbl_pin"
#: RGBA colour of the desired-motion ghost arm: light blue, 35 % opaque.
GHOST_RGBA: tuple[float, float, float, float] = (0.25, 0.55, 1.0, 0.35)
#: Colour of the actual and desired frame traces (0xRRGGBB).
ACTUAL_TRACE_COLOR = 0xD9591A
DESIRED_TRACE_COLOR = 0x3F8CFF


def build_scene(robot: Robot, run: Run, viewer: meshcat.Visualizer) -> MeshcatVisualizer:
    """Draw the arm(s), the traces and the animation of ``run`` in ``viewer``.

    Whatever an earlier run left under :data:`ROOT_NODE` is deleted first.

    Parameters
    ----------
    robot : Robot
        The arm; its visual model is drawn.
    run : Run
        The checked run, resampled to its frame rate.
    viewer : meshcat.Visualizer
        Viewer to draw in, live or recording (see :mod:`fbl_pin.viz._recorder`).

    Returns
    -------
    pinocchio.visualize.MeshcatVisualizer
        Visualizer of the actual arm.
    """
    viewer[ROOT_NODE].delete()
    actual = MeshcatVisualizer(robot.model, None, robot.visual_model)
    actual.initViewer(viewer=viewer)
    actual.loadViewerModel(rootNodeName=f"{ROOT_NODE}/actual")
    # Joint angles -> Pinocchio's configurations (a continuous joint as its cos and sin).
    arms = [(actual, configurations(robot, run.q))]
    if run.q_desired is not None:
        ghost = MeshcatVisualizer(robot.model, None, ghost_model(robot.visual_model))
        ghost.initViewer(viewer=viewer)
        ghost.loadViewerModel(rootNodeName=f"{ROOT_NODE}/desired", visual_color=list(GHOST_RGBA))
        arms.append((ghost, configurations(robot, run.q_desired)))
    for arm, trajectory in arms:
        arm.display(trajectory[0])  # also sets each mesh's scale, which the animation keeps

    frame_paths = [frame_origins(robot, trajectory) for _, trajectory in arms]
    if run.trace_frame is not None:
        frame_id = robot.frame_id(run.trace_frame)
        traces = [("actual", ACTUAL_TRACE_COLOR), ("desired", DESIRED_TRACE_COLOR)]
        for (name, color), points in zip(traces[: len(arms)], frame_paths, strict=True):
            viewer[f"{ROOT_NODE}/traces/{name}"].set_object(
                meshcat.geometry.Line(
                    meshcat.geometry.PointsGeometry(points[:, frame_id, :].T.astype(np.float32)),
                    meshcat.geometry.LineBasicMaterial(color=color, linewidth=2),
                )
            )
    place_camera(viewer, np.concatenate([p.reshape(-1, 3) for p in frame_paths]))

    animation = meshcat.animation.Animation(default_framerate=run.fps)
    for k in range(run.q.shape[0]):
        with animation.at_frame(viewer, k) as frame:
            for arm, trajectory in arms:
                add_placements(frame, arm, trajectory[k])
    viewer.set_animation(animation, play=True, repetitions=1)
    return actual
