"""MarkerCamera on rendered UR10 images: tag ids and poses against the plant's marker frames."""


import cv2
import numpy as np
import pytest
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, ImageRgba8U, RgbdSensor
from scipy.spatial.transform import Rotation

from robogp.models.kinematics.markers import (
    OBLIQUE_VIEW_ANGLE,
    MarkerObservations,
    camera_matrix,
    detect_markers,
    view_angle,
)
from robogp.models.robots import TAG_PLATE_SIZE, UR10_MARKER_IDS, UR10_Q_REF, tag_png, ur10_camera_pose, ur10_urdf
from robogp.systems.marker_camera import MarkerCamera

WIDTH, HEIGHT, FOV_Y = 1280, 960, np.deg2rad(45)


@pytest.fixture(scope="module")
def rendered_ur10():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    Parser(plant).AddModels(str(ur10_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    core = RenderCameraCore("vtk", CameraInfo(WIDTH, HEIGHT, FOV_Y), ClippingRange(0.1, 10.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), RigidTransform(ur10_camera_pose()),
                                          ColorRenderCamera(core, False),
                                          DepthRenderCamera(core, DepthRange(0.1, 9.9))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    camera = builder.AddSystem(MarkerCamera(camera_matrix(WIDTH, HEIGHT, FOV_Y), period=0.1, ids=UR10_MARKER_IDS))
    builder.Connect(sensor.color_image_output_port(), camera.get_input_port())
    return builder.Build(), plant, camera


def _observe(rendered_ur10, q):
    diagram, plant, camera = rendered_ur10
    context = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyContextFromRoot(context), q)
    Simulator(diagram, context).AdvanceTo(0.01)             # the detection at t = 0
    camera_context = camera.GetMyContextFromRoot(context)
    observations = camera.get_output_port().Eval(camera_context)
    X_CW = np.linalg.inv(ur10_camera_pose())
    truth = {tag: X_CW @ plant.GetFrameByName(f"marker_{tag}").CalcPoseInWorld(plant.GetMyContextFromRoot(context))
             .GetAsMatrix4() for tag in UR10_MARKER_IDS}
    return observations, truth


def test_ports_match_the_docstring(assert_ports_match_docstring):
    assert_ports_match_docstring(MarkerCamera(camera_matrix(640, 480, FOV_Y), period=0.1))


def test_rendered_tags_are_found_with_millimetre_poses_at_two_metres(rendered_ur10):
    rng = np.random.default_rng(0)
    position_errors, angle_errors = [], []
    for _ in range(4):
        observations, truth = _observe(rendered_ur10, UR10_Q_REF + rng.uniform(-0.4, 0.4, 6))
        assert isinstance(observations, MarkerObservations) and len(observations.poses) >= 4
        for tag, X in observations.poses.items():
            position_errors.append(np.linalg.norm(X[:3, 3] - truth[tag][:3, 3]))
            angle_errors.append(np.rad2deg(Rotation.from_matrix(X[:3, :3].T @ truth[tag][:3, :3]).magnitude()))
            assert observations.reprojection_errors[tag] < 1.0
    assert np.median(position_errors) < 0.005 and max(position_errors) < 0.02
    assert np.median(angle_errors) < 0.5


def test_an_image_without_tags_reports_no_marker():
    camera = MarkerCamera(camera_matrix(640, 480, FOV_Y), period=0.1)
    context = camera.CreateDefaultContext()
    camera.get_input_port().FixValue(context, ImageRgba8U(640, 480))
    Simulator(camera, context).AdvanceTo(0.01)
    observations = camera.get_output_port().Eval(context)
    assert observations.time == 0.0 and dict(observations.poses) == {}


def test_rendered_rig_truth_matches_the_dh_model_and_its_detections_are_close():
    from robogp.diagrams.benches.kinematics import UR10_WORKSPACE_CENTER, ur10_poses
    from robogp.diagrams.kinematics_camera import RenderedUR10, pose_errors

    q = UR10_WORKSPACE_CENTER + np.random.default_rng(1).uniform(-0.2, 0.2, (2, 6))
    frames = RenderedUR10(WIDTH, HEIGHT).marker_poses(q)
    assert np.allclose(frames.truth, ur10_poses(q), atol=1e-9)          # URDF + plant against DH formulas
    assert np.isfinite(frames.poses[..., 0, 0]).sum() >= 10
    position, angle = pose_errors(frames.poses, frames.truth)
    assert np.median(position) < 0.005 and np.median(angle) < 2.0
    assert pose_errors(frames.truth, frames.truth)[0].max() < 1e-12


def test_a_decoded_tag_the_arm_partly_hides_is_rejected_for_its_border():
    from robogp.diagrams.kinematics_camera import RenderedUR10
    from robogp.models.kinematics.markers import detect_corners, detect_markers, marker_pose

    rig = RenderedUR10(960, 720)                         # the wrist tag half behind link 5 (D_tr frame 1811)
    q = np.array([-3.0295, -1.9069, 0.9, 2.9431, 1.9048, 2.7834])
    frames = rig.marker_poses(q[None])
    image = rig.sensor.color_image_output_port().Eval(rig.sensor.GetMyContextFromRoot(rig._context)).data
    wrist = UR10_MARKER_IDS[6]
    corners = detect_corners(image, UR10_MARKER_IDS)[wrist]              # decoded all the same
    X, _ = marker_pose(corners, rig.K)
    assert np.linalg.norm(X[:3, 3] - frames.truth[0, 6, :3, 3]) > 0.05    # its corners sit on the occluding edge
    observations = detect_markers(image, rig.K, ids=UR10_MARKER_IDS)
    assert wrist not in observations.poses and observations.rejected[wrist] == "border"
    assert not np.isfinite(frames.poses[0, 6]).any()
    for tag, X in observations.poses.items():
        assert np.linalg.norm(X[:3, 3] - frames.truth[0, tag, :3, 3]) < 0.02


@pytest.mark.parametrize("occluder", [140, 255])
def test_a_tag_with_an_object_over_one_corner_is_rejected_and_a_clear_one_is_not(occluder):
    from robogp.models.kinematics.markers import border_is_intact, detect_corners, detect_markers, tag_corners
    from robogp.models.robots.tags import tag_image

    K = camera_matrix(640, 480, FOV_Y)
    canvas = np.full((480, 640), 200, np.uint8)
    tag = tag_image(3)                                   # 200 px: black square 160 px and its white border
    source = np.float32([[20, 20], [180, 20], [180, 180], [20, 180]])
    rvec, tvec = Rotation.from_euler("xyz", [np.pi + 0.5, -0.3, 0]).as_rotvec(), np.array([0.02, -0.01, 0.8])
    target = cv2.projectPoints(tag_corners(), rvec, tvec, K, None)[0].reshape(4, 2).astype(np.float32)
    warped = cv2.warpPerspective(tag, cv2.getPerspectiveTransform(source, target), (640, 480), borderValue=200)
    inside = cv2.warpPerspective(np.full_like(tag, 255), cv2.getPerspectiveTransform(source, target), (640, 480)) > 0
    clear = np.where(inside, warped, canvas)
    hidden = clear.copy()
    x, y = target[1].astype(int)
    hidden[y - 27:y + 7, x - 7:x + 27] = occluder        # a grey or white link over the top-right corner
    assert border_is_intact(clear, detect_corners(clear)[3])
    X = detect_markers(clear, K).poses[3]
    assert np.linalg.norm(X[:3, 3] - tvec) < 0.005
    assert np.abs(detect_corners(hidden)[3] - target).max() > 2.0      # still decoded, a corner 2 px off …
    camera = MarkerCamera(K, period=0.1)                 # … but the block reports it rejected, not its pose
    context = camera.CreateDefaultContext()
    image = ImageRgba8U(640, 480)
    image.mutable_data[:] = np.dstack([hidden] * 3 + [np.full_like(hidden, 255)])
    camera.get_input_port().FixValue(context, image)
    Simulator(camera, context).AdvanceTo(0.01)
    observations = camera.get_output_port().Eval(context)
    assert 3 not in observations.poses and observations.rejected == {3: "border"}


def _tag_image(tilt: float, tag: int = 3, width: int = 960, height: int = 720) -> tuple[np.ndarray, np.ndarray]:
    """A grey image of tag `tag`'s plate 1.5 m in front of the camera, turned `tilt` [rad]
    about its x axis, drawn by a homography of its PNG; and the camera's K."""
    K = camera_matrix(width, height, FOV_Y)
    X = np.eye(4)
    X[:3, :3] = Rotation.from_rotvec([np.pi + tilt, 0.0, 0.0]).as_matrix()     # facing the camera, then tilted
    X[:3, 3] = [0.0, 0.0, 1.5]
    half = TAG_PLATE_SIZE / 2
    plate = np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])
    seen = (K @ (plate @ X[:3, :3].T + X[:3, 3]).T).T
    texture = cv2.imread(str(tag_png(tag)), cv2.IMREAD_GRAYSCALE)
    side = texture.shape[0] - 1
    H = cv2.getPerspectiveTransform(np.float32([[0, 0], [side, 0], [side, side], [0, side]]),
                                    np.float32(seen[:, :2] / seen[:, 2:]))
    return cv2.warpPerspective(texture, H, (width, height), borderValue=90), K


def test_a_tag_seen_obliquely_is_rejected_and_a_facing_one_is_not():
    for tilt, reported in ((np.deg2rad(30.0), True), (OBLIQUE_VIEW_ANGLE + np.deg2rad(10.0), False)):
        image, K = _tag_image(tilt)
        assert 3 in detect_markers(image, K, ids=[3]).poses          # by default every facing tag is kept
        observations = detect_markers(image, K, ids=[3], max_view_angle=OBLIQUE_VIEW_ANGLE)
        assert (3 in observations.poses) == reported, (np.rad2deg(tilt), observations.rejected)
        if reported:
            assert abs(view_angle(observations.poses[3]) - tilt) < np.deg2rad(3.0)
        else:
            assert observations.rejected == {3: "oblique"}
