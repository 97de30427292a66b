"""What the one-diagram demo needs to know of a robot, derived from its RobotSpec and file.

- **Markers.** An AprilTag 36h11 on the base and on every link an actuated joint moves,
  id k on link k of the chain (the base 0), unless the file carries its own tags (frames
  ``marker_0`` … ``marker_n``, as the UR10's does). An added tag stands off its link on the
  side that faces the camera at the robot's home position (its normal tilted off the
  camera ray, `TAG_TILT`), its plate just beyond the link's own visual geometry there, and
  is moved sideways along the image plane where it would overlap a tag placed before it.
- **Camera.** It looks along a fixed view direction (azimuth, elevation) at the middle of
  the tags' positions over random configurations of the way-point region, from the
  nearest distance at which every one of them lies inside 90 % of the image; the image
  is enlarged where the farthest tag would come out smaller than min_tag_pixels.
- **Region.** The way-points and targets are drawn in home ± span (at most a quarter of a
  finite range a joint), at most the joints' speed limits.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from functools import partial
from typing import Callable, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    GeometryId,
    GeometryInstance,
    IllustrationProperties,
    Mesh,
    PerceptionProperties,
    Rgba,
    SceneGraph,
    SceneGraphInspector,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame
from pydrake.systems.framework import Context, DiagramBuilder

from robogp.diagrams.robot_diagram import RobotDiagramConfig, RobotSpec
from robogp.models.kinematics.markers import camera_matrix
from robogp.models.kinematics.waypoints import random_waypoints
from robogp.models.robots.camera import look_at
from robogp.models.robots.tags import NUM_TAG_IMAGES, TAG_PLATE_SIZE, TAG_PLATE_THICKNESS, TAG_SIZE, tag_png

FOV_Y = np.deg2rad(45)              # vertical field of view [rad]
# A tag facing the camera squarely has an ambiguous pose (IPPE's two solutions fit alike):
# each added tag's normal is tilted TAG_TILT off the camera ray, tag k towards azimuth
# k·GOLDEN_ANGLE about it, and spun by k·GOLDEN_ANGLE + 0.35 rad about its normal.
TAG_TILT = 0.45
GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True)
class DemoRobot:
    """A robot as the demo sees it.

    spec: the RobotSpec whose add_model also adds the tags; links: the chain's links, base
    first (n + 1); marker_ids: the tag id on each; X_WC (4, 4) [m]: the camera pose;
    camera_width, camera_height [px]; home (n,) and span (n,) [rad or m] of the way-point
    region; max_joint_speed (n,) [rad/s or m/s] of its segments; regressor_urdf: the
    file's URDF text (the rigid-body regressor's); file_hash: sha256 of the file's bytes.
    """

    spec: RobotSpec
    links: tuple[str, ...]
    marker_ids: tuple[int, ...]
    X_WC: np.ndarray
    camera_width: int
    camera_height: int
    home: np.ndarray
    span: np.ndarray
    max_joint_speed: np.ndarray
    regressor_urdf: str
    file_hash: str

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def num_joints(self) -> int:
        return len(self.spec.actuated_joints)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return self.spec.joint_types

    @property
    def K(self) -> np.ndarray:
        return camera_matrix(self.camera_width, self.camera_height, FOV_Y)

    def region(self, count: int, seed: int) -> np.ndarray:
        """`count` random configurations (count, n) of the way-point region."""
        return random_waypoints(self.home, self.span, count, seed)


def demo_robot(spec: RobotSpec, *, waypoint_span: float = 0.5, max_joint_speed: float = 1.5,
               view_azimuth: float = -0.6, view_elevation: float = 0.3, camera_width: int = 640,
               camera_height: int = 480, min_tag_pixels: float = 32.0, seed: int = 0) -> DemoRobot:
    """The DemoRobot of `spec`, a robot read from a URDF (`robot_from_file`); the module
    docstring says how the markers, the camera and the region are placed. waypoint_span
    [rad] and max_joint_speed [rad/s] are capped per joint by its range and speed limit."""
    if spec.path is None or spec.home is None:
        raise ValueError(f"spec: expected a robot read from a file (robot_from_file), got {spec.name!r} without one")
    if spec.path.suffix.lower() != ".urdf":
        raise ValueError(f"spec.path: expected a URDF (the rigid-body regressor reads URDF), got {spec.path.name}")
    plant, scene_graph, links = _plant_with_geometry(spec)
    if len(links) > NUM_TAG_IMAGES:
        raise ValueError(f"{spec.name}: {len(links)} links need as many tags; {NUM_TAG_IMAGES} are shipped")
    lower, upper, velocity = _joint_limits(plant, spec)
    span = np.where(np.isfinite(upper - lower), np.minimum(waypoint_span, 0.25 * (upper - lower)), waypoint_span)
    speed = np.minimum(max_joint_speed, np.where(np.isfinite(velocity), 0.8 * velocity, max_joint_speed))
    region = random_waypoints(spec.home, span, 40, seed + 7)
    ids = tuple(range(len(links)))
    direction = np.array([np.cos(view_azimuth) * np.cos(view_elevation),
                          np.sin(view_azimuth) * np.cos(view_elevation), np.sin(view_elevation)])
    if all(plant.HasFrameNamed(f"marker_{k}") for k in ids):
        tagged = spec
        X_WC, size = _camera_for(_marker_points(_plant(spec), spec, ids, region), direction, camera_width,
                                 camera_height, min_tag_pixels)
    else:
        X_WC, size = _camera_for(_link_points(plant, spec, links, region), direction, camera_width, camera_height,
                                 min_tag_pixels)
        for _ in range(2):                       # tags facing the camera, the camera fitted to the tags
            tagged = _placed_tags(plant, scene_graph.model_inspector(), spec, links, X_WC, region[:6], *size)
            X_WC, size = _camera_for(_marker_points(_plant(tagged), spec, ids, region), direction, camera_width,
                                     camera_height, min_tag_pixels)
    width, height = size
    text = spec.path.read_text()
    return DemoRobot(tagged, links, ids, X_WC, width, height, spec.home.copy(), span, speed, text,
                     hashlib.sha256(spec.path.read_bytes()).hexdigest())


def _camera_for(points: np.ndarray, direction: np.ndarray, width: int, height: int,
                min_tag_pixels: float) -> tuple[np.ndarray, tuple[int, int]]:
    """(X_WC, (width, height) [px]) of the camera that sees `points` (`_fit_camera`), its
    image enlarged (same aspect) where a tag at the farthest point would be smaller than
    min_tag_pixels."""
    X_WC = _fit_camera(points, direction, width / height)
    depth = (np.linalg.inv(X_WC) @ np.c_[points, np.ones(len(points))].T)[2].max()
    needed = min_tag_pixels * 2.0 * depth * np.tan(FOV_Y / 2) / TAG_SIZE
    rows = int(4 * np.ceil(max(height, needed) / 4))
    return X_WC, (int(4 * np.ceil(rows * width / height / 4)), rows)


def demo_plant(robot: DemoRobot, scene_graph: bool = False) -> MultibodyPlant:
    """The robot's finalised plant (tags and marker frames on, drives off) for kinematics."""
    return _plant(robot.spec, scene_graph)


def _plant(spec: RobotSpec, scene_graph: bool = True) -> MultibodyPlant:
    if scene_graph:
        plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    else:
        plant = MultibodyPlant(0.0)
    spec.add_model(plant, RobotDiagramConfig())
    plant.Finalize()
    return plant


def _plant_with_geometry(spec: RobotSpec) -> tuple[MultibodyPlant, SceneGraph, tuple[str, ...]]:
    """(plant, scene graph, chain links base first) of the bare file, finalised."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    spec.add_model(plant, RobotDiagramConfig())
    plant.Finalize()
    joints = [plant.GetJointByName(name) for name in spec.actuated_joints]
    links = (joints[0].parent_body().name(), *(joint.child_body().name() for joint in joints))
    return plant, scene_graph, links


def _joint_limits(plant: MultibodyPlant, spec: RobotSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    index = [plant.GetJointByName(name).position_start() for name in spec.actuated_joints]
    return (plant.GetPositionLowerLimits()[index], plant.GetPositionUpperLimits()[index],
            plant.GetVelocityUpperLimits()[index])


def _set(plant: MultibodyPlant, context: Context, spec: RobotSpec, q: ArrayLike) -> None:
    full = np.zeros(plant.num_positions())
    full[[plant.GetJointByName(name).position_start() for name in spec.actuated_joints]] = q
    plant.SetPositions(context, full)


def _link_points(plant: MultibodyPlant, spec: RobotSpec, links: Sequence[str],
                 configurations: np.ndarray) -> np.ndarray:
    """Each link's centre of mass in the world at each configuration (T·(n+1), 3) [m]."""
    context = plant.CreateDefaultContext()
    points = []
    for q in configurations:
        _set(plant, context, spec, q)
        for name in links:
            body = plant.GetBodyByName(name)
            points.append(body.EvalPoseInWorld(context).multiply(body.default_com()))
    return np.array(points)


def _marker_points(plant: MultibodyPlant, spec: RobotSpec, ids: Iterable[int],
                   configurations: np.ndarray) -> np.ndarray:
    """Each tag's centre and plate corners in the world at each configuration (T·(n+1)·5, 3) [m]."""
    context = plant.CreateDefaultContext()
    half = TAG_PLATE_SIZE / 2
    offsets = np.array([[0, 0, 0], [half, half, 0], [-half, half, 0], [half, -half, 0], [-half, -half, 0]])
    points = []
    for q in configurations:
        _set(plant, context, spec, q)
        for k in ids:
            X = plant.GetFrameByName(f"marker_{k}").CalcPoseInWorld(context).GetAsMatrix4()
            points.append(offsets @ X[:3, :3].T + X[:3, 3])
    return np.concatenate(points)


def _fit_camera(points: np.ndarray, direction: np.ndarray, aspect: float, fill: float = 0.9) -> np.ndarray:
    """X_WC looking along −direction at the middle of `points` (N, 3) [m] from the nearest
    distance (5 cm steps) that puts all of them within `fill` of the image."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    tan_y = fill * np.tan(FOV_Y / 2)
    tan_x = tan_y * aspect
    for distance in np.arange(0.5, 30.0, 0.05):
        X_WC = look_at(centre + distance * direction, centre)
        p_C = (np.linalg.inv(X_WC) @ np.c_[points, np.ones(len(points))].T)[:3]
        in_front = (p_C[2] > 0.3).all()
        if in_front and (np.abs(p_C[0] / p_C[2]) <= tan_x).all() and (np.abs(p_C[1] / p_C[2]) <= tan_y).all():
            return X_WC
    raise ValueError(f"camera: no distance below 30 m sees the robot's {len(points)} marker points")


def _placed_tags(plant: MultibodyPlant, inspector: SceneGraphInspector, spec: RobotSpec, links: Sequence[str],
                 X_WC: np.ndarray, check: np.ndarray, width: int, height: int, rounds: int = 6) -> RobotSpec:
    """`spec` with tags added, placed by `_tag_mounts` and checked by rendering the robot
    at home and at the configurations `check`: a tag the detector misses in more than
    half of them is placed again on its next variant, up to `rounds` times; the placement
    seen most often overall wins."""
    from robogp.diagrams.kinematics_camera import RenderedRobot

    variants = np.zeros(len(links), dtype=int)
    best, best_seen = None, -1.0
    q = np.vstack([spec.home, check])
    for _ in range(rounds):
        mounts = _tag_mounts(plant, inspector, spec, links, X_WC, variants)
        tagged = replace(spec, add_model=partial(_add_with_tags, spec.add_model, mounts))
        rendered = RenderedRobot(lambda p, tagged=tagged: tagged.add_model(p, RobotDiagramConfig()),
                                 range(len(links)), X_WC, width, height)
        seen = np.isfinite(rendered.marker_poses(np.c_[q, np.zeros((len(q), rendered.plant.num_positions()
                                                                    - q.shape[1]))]).poses[..., 0, 0]).mean(axis=0)
        if seen.mean() > best_seen:
            best, best_seen = tagged, seen.mean()
        if (seen > 0.5).all():
            break
        variants += seen <= 0.5
    return best


def _tag_mounts(plant: MultibodyPlant, inspector: SceneGraphInspector, spec: RobotSpec, links: Sequence[str],
                X_WC: np.ndarray, variants: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """(link, X_LM (4, 4)) of each added tag (module docstring) at the robot's home, tag k
    on its variants[k]: each variant turns the tilt a third of the way round and stands
    the plate 4 cm further off."""
    context = plant.CreateDefaultContext()
    _set(plant, context, spec, spec.home)
    camera = X_WC[:3, 3]
    placed, mounts = [], []
    for k, name in enumerate(links):
        body = plant.GetBodyByName(name)
        X_WB = body.EvalPoseInWorld(context).GetAsMatrix4()
        anchor = X_WB[:3, :3] @ body.default_com() + X_WB[:3, 3]
        normal = _tilted(camera - anchor, TAG_TILT, GOLDEN_ANGLE * k + 2.0 * np.pi / 3 * variants[k])
        reach = max([_support(inspector, g, X_WB, normal) for g in plant.GetVisualGeometriesForBody(body)],
                    default=normal @ anchor)
        centre = anchor + (max(reach - normal @ anchor, 0.0) + 0.015 + 0.04 * variants[k]) * normal
        centre = _apart(centre, normal, placed, X_WC)
        placed.append(centre)
        X_WM = _plate_frame(centre, normal, GOLDEN_ANGLE * k + 0.35)
        mounts.append((name, np.linalg.inv(X_WB) @ X_WM))
    return mounts


def _tilted(direction: np.ndarray, tilt: float, azimuth: float) -> np.ndarray:
    """The unit vector `tilt` [rad] off `direction`, towards `azimuth` [rad] about it."""
    d = direction / np.linalg.norm(direction)
    side = np.cross(d, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
    up = np.cross(side, d)
    return np.cos(tilt) * d + np.sin(tilt) * (np.cos(azimuth) * side + np.sin(azimuth) * up)


def _apart(centre: np.ndarray, normal: np.ndarray, placed: Sequence[np.ndarray], X_WC: np.ndarray) -> np.ndarray:
    """`centre` moved sideways (in the plane of the tag) until, seen from the camera, it
    stands at least 1.2 plates from every centre in `placed`."""
    camera = X_WC[:3, 3]
    side = np.cross(normal, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
    up = np.cross(side, normal)
    candidates = [centre] + [centre + r * (np.cos(a) * side + np.sin(a) * up)
                             for r in TAG_PLATE_SIZE * np.array([1.3, 2.0, 2.7])
                             for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    for candidate in candidates:
        if all(_seen_apart(candidate, other, camera) for other in placed):
            return candidate
    return centre


def _seen_apart(a: np.ndarray, b: np.ndarray, camera: np.ndarray) -> bool:
    ray_a, ray_b = a - camera, b - camera
    depth = min(np.linalg.norm(ray_a), np.linalg.norm(ray_b))
    angle = np.arccos(np.clip(ray_a @ ray_b / (np.linalg.norm(ray_a) * np.linalg.norm(ray_b)), -1, 1))
    return angle * depth >= 1.2 * TAG_PLATE_SIZE


def _support(inspector: SceneGraphInspector, geometry: GeometryId, X_WB: np.ndarray, normal: np.ndarray) -> float:
    """max n·x over the visual `geometry` of a body at X_WB [m] (a mesh: its convex hull)."""
    X_WG = X_WB @ inspector.GetPoseInFrame(geometry).GetAsMatrix4()
    shape, n = inspector.GetShape(geometry), X_WG[:3, :3].T @ normal
    centre = normal @ X_WG[:3, 3]
    if isinstance(shape, Box):
        return centre + 0.5 * (np.abs(n) @ [shape.width(), shape.depth(), shape.height()])
    if isinstance(shape, Cylinder):
        return centre + 0.5 * shape.length() * abs(n[2]) + shape.radius() * np.sqrt(max(1.0 - n[2] ** 2, 0.0))
    if isinstance(shape, Sphere):
        return centre + shape.radius()
    if isinstance(shape, Capsule):
        return centre + 0.5 * shape.length() * abs(n[2]) + shape.radius()
    if isinstance(shape, Ellipsoid):
        return centre + np.linalg.norm(n * [shape.a(), shape.b(), shape.c()])
    if isinstance(shape, (Mesh, Convex)):
        hull = shape.GetConvexHull()
        vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
        return centre + (vertices @ n).max()
    raise ValueError(f"geometry {inspector.GetName(geometry)!r}: a {type(shape).__name__}, which the tag "
                     "placement does not bound; expected a box, cylinder, sphere, capsule, ellipsoid or mesh")


def _plate_frame(centre: np.ndarray, normal: np.ndarray, spin: float) -> np.ndarray:
    """X_WM of a tag at `centre` facing `normal` (z out), x horizontal turned by `spin` [rad] about z."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, normal)
    x /= np.linalg.norm(x)
    y = np.cross(normal, x)
    c, s = np.cos(spin), np.sin(spin)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([c * x + s * y, -s * x + c * y, normal])
    X[:3, 3] = centre
    return X


def _add_with_tags(add_model: Callable[[MultibodyPlant, RobotDiagramConfig], None],
                   mounts: Sequence[tuple[str, np.ndarray]], plant: MultibodyPlant, config: RobotDiagramConfig) -> None:
    """`add_model`, then the tags of `mounts` [(link, X_LM)]: frames marker_k and, on a
    plant with a SceneGraph, textured plates (illustration and perception)."""
    add_model(plant, config)
    for k, (link, X_LM) in enumerate(mounts):
        body = plant.GetBodyByName(link)
        plant.AddFrame(FixedOffsetFrame(f"marker_{k}", body.body_frame(), RigidTransform(X_LM)))
        if plant.geometry_source_is_registered():
            X_LG = RigidTransform(X_LM @ _shift_z(-TAG_PLATE_THICKNESS / 2))
            plate = GeometryInstance(X_LG, Box(TAG_PLATE_SIZE, TAG_PLATE_SIZE, TAG_PLATE_THICKNESS), f"tag_{k}")
            plate.set_illustration_properties(_tag_properties(k, IllustrationProperties()))
            plate.set_perception_properties(_tag_properties(k, PerceptionProperties()))
            plant.RegisterVisualGeometry(body, plate)


def _tag_properties(k: int,
                    properties: IllustrationProperties | PerceptionProperties
                   ) -> IllustrationProperties | PerceptionProperties:
    properties.AddProperty("phong", "diffuse", Rgba(1.0, 1.0, 1.0, 1.0))
    properties.AddProperty("phong", "diffuse_map", str(tag_png(k)))
    return properties


def _shift_z(z: float) -> np.ndarray:
    X = np.eye(4)
    X[2, 3] = z
    return X
