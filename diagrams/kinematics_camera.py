"""A robot seen by a rendered camera: RenderEngineVtk image → MarkerCamera → marker poses.

`RenderedRobot` holds a Diagram of a robot with tags (welded base, no dynamics needed)
with a SceneGraph and an RgbdSensor, whose colour image goes through the tag detector;
`marker_poses(q)` renders each configuration and returns what the camera saw.
`RenderedUR10` is the UR10 at `ur10_camera_pose()`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from robogp.models.kinematics.markers import camera_matrix, detect_markers
from robogp.models.robots import UR10_MARKER_IDS, UR10_Q_REF, ur10_camera_pose, ur10_urdf

FOV_Y = np.deg2rad(45)             # vertical field of view [rad]
# Centre of the UR10's way-point region [rad]: the wrist turned so that the camera sees all
# seven tags in most frames (near UR10_Q_REF the wrist hides marker 5 from it).
UR10_WORKSPACE_CENTER = UR10_Q_REF + np.array([-0.02, -0.16, -0.2, 1.21, 1.1, 0.88])


def add_rgbd_sensor(builder: DiagramBuilder, scene_graph: SceneGraph, X_WC: ArrayLike, width: int, height: int,
                    fov_y: float = FOV_Y) -> RgbdSensor:
    """A VTK-rendered RgbdSensor at X_WC (4, 4) [m] of width × height px on `scene_graph`."""
    if not scene_graph.HasRenderer("vtk"):
        scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    core = RenderCameraCore("vtk", CameraInfo(width, height, fov_y), ClippingRange(0.1, 10.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), RigidTransform(np.asarray(X_WC)),
                                          ColorRenderCamera(core, False),
                                          DepthRenderCamera(core, DepthRange(0.1, 9.9))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


@dataclass
class RenderedFrames:
    """Marker poses (T, 7, 4, 4) in the camera frame [m], NaN where unseen; the true ones;
    seconds spent rendering and detecting (all frames)."""

    poses: np.ndarray
    truth: np.ndarray
    render_s: float
    detect_s: float


class RenderedRobot:
    """A robot with AprilTags (frames ``marker_<id>``) in front of a rendered camera of
    width × height px at X_WC (4, 4) [m]; add_model(plant) parses it and welds its base."""

    def __init__(self, add_model: Callable[[MultibodyPlant], None], marker_ids: Iterable[int], X_WC: ArrayLike,
                 width: int, height: int, fov_y: float = FOV_Y):
        builder = DiagramBuilder()
        self.plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        add_model(self.plant)
        self.plant.Finalize()
        self.ids = tuple(int(i) for i in marker_ids)
        self.X_WC = np.asarray(X_WC, dtype=np.float64)
        self.sensor = add_rgbd_sensor(builder, scene_graph, self.X_WC, width, height, fov_y)
        self.diagram = builder.Build()
        self.K = camera_matrix(width, height, fov_y)
        self._context = self.diagram.CreateDefaultContext()
        self._frames = [self.plant.GetFrameByName(f"marker_{tag}") for tag in self.ids]

    def marker_poses(self, q: ArrayLike) -> RenderedFrames:
        """Renders the arm at each q (T, n) [rad or m] and detects the tags."""
        q = np.asarray(q, dtype=np.float64)
        plant_context = self.plant.GetMyContextFromRoot(self._context)
        sensor_context = self.sensor.GetMyContextFromRoot(self._context)
        X_CW = np.linalg.inv(self.X_WC)
        m = len(self.ids)
        poses, truth = np.full((len(q), m, 4, 4), np.nan), np.empty((len(q), m, 4, 4))
        render_s = detect_s = 0.0
        for t, q_t in enumerate(q):
            self.plant.SetPositions(plant_context, q_t)
            start = time.perf_counter()
            image = self.sensor.color_image_output_port().Eval(sensor_context).data
            middle = time.perf_counter()
            observations = detect_markers(image, self.K, ids=self.ids)
            detect_s += time.perf_counter() - middle
            render_s += middle - start
            poses[t] = observations.as_array(self.ids)
            truth[t] = [X_CW @ frame.CalcPoseInWorld(plant_context).GetAsMatrix4() for frame in self._frames]
        return RenderedFrames(poses, truth, render_s, detect_s)


class RenderedUR10(RenderedRobot):
    """The UR10 with its seven AprilTags in front of a rendered camera of width × height px
    at X_WC (4, 4) [m] (default `ur10_camera_pose()`)."""

    def __init__(self, width: int = 1280, height: int = 960, fov_y: float = FOV_Y, X_WC: ArrayLike | None = None):
        super().__init__(_add_ur10, UR10_MARKER_IDS, ur10_camera_pose() if X_WC is None else X_WC,
                         width, height, fov_y)


def _add_ur10(plant: MultibodyPlant) -> None:
    Parser(plant).AddModels(str(ur10_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))


def pose_errors(poses: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position errors [m] and rotation angles [deg] of the seen poses (…, 4, 4) against the truth."""
    seen = np.isfinite(poses[..., 0, 0])
    measured, true = poses[seen], truth[seen]
    position = np.linalg.norm(measured[:, :3, 3] - true[:, :3, 3], axis=1)
    relative = np.swapaxes(measured[:, :3, :3], 1, 2) @ true[:, :3, :3]
    cosine = np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    return position, np.rad2deg(np.arccos(cosine))
