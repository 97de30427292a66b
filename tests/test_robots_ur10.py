"""UR10 description: DH forward kinematics, published data, markers visible to a camera."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from robogp.models.robots import (
    UR10_MARKER_IDS,
    UR10_Q_REF,
    dh_forward_kinematics,
    ur10_camera_pose,
    ur10_marker_poses,
    ur10_urdf,
)
from robogp.models.robots.ur10 import UR10_COMS, UR10_MASSES


def _plant(markers=True):
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(ur10_urdf(markers)))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    return plant


def _dh_reference(q):
    """Standard DH product written out independently of robogp.models.robots.dh."""
    d = [0.1273, 0, 0, 0.163941, 0.1157, 0.0922]
    a = [0, -0.612, -0.5723, 0, 0, 0]
    alpha = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]
    T, frames = np.eye(4), []
    for i in range(6):
        ct, st, ca, sa = np.cos(q[i]), np.sin(q[i]), np.cos(alpha[i]), np.sin(alpha[i])
        A = np.array(
            [[ct, -st * ca, st * sa, a[i] * ct], [st, ct * ca, -ct * sa, a[i] * st], [0, sa, ca, d[i]], [0, 0, 0, 1]]
        )
        T = T @ A
        frames.append(T)
    return np.stack(frames)


@pytest.mark.parametrize("markers", [True, False])
def test_plant_dh_frames_equal_dh_formula_at_random_configurations(markers):
    plant = _plant(markers)
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, (20, 6)):
        plant.SetPositions(context, q)
        expected = _dh_reference(q)
        assert np.allclose(dh_forward_kinematics(q), expected, rtol=0, atol=1e-12)
        for i in range(6):
            X = plant.GetFrameByName(f"dh_{i + 1}").CalcPoseInWorld(context).GetAsMatrix4()
            assert np.abs(X - expected[i]).max() < 1e-9, f"DH frame {i + 1} at q = {q}"


def test_plant_carries_published_masses_centres_of_mass_and_limits():
    plant = _plant()
    context = plant.CreateDefaultContext()
    for i, (mass, com) in enumerate(zip(UR10_MASSES, UR10_COMS)):
        body = plant.GetBodyByName(f"link_{i + 1}")
        assert body.default_mass() == mass
        assert np.allclose(body.CalcCenterOfMassInBodyFrame(context), com, atol=1e-15)
        assert body.CalcSpatialInertiaInBodyFrame(context).IsPhysicallyValid()
    joints = [plant.GetJointByName(f"joint_{i}") for i in range(1, 7)]
    assert np.allclose([j.velocity_upper_limits()[0] for j in joints], [2.094, 2.094, 3.14, 3.14, 3.14, 3.14])
    assert np.allclose([j.position_upper_limits()[0] for j in joints], 2 * np.pi)
    efforts = [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()]
    assert np.allclose(efforts, [330, 330, 150, 54, 54, 54])


def test_markers_are_rotated_away_from_their_link_axes():
    for X in ur10_marker_poses():
        cosines = np.abs(X[:3, :3])                     # |cos| between marker and link axes
        assert cosines.max() < np.cos(np.deg2rad(5)), "a marker axis lies along a link axis"


def test_marker_frames_in_plant_match_marker_poses():
    plant = _plant()
    context = plant.CreateDefaultContext()
    for link, (tag, X_LM) in enumerate(zip(UR10_MARKER_IDS, ur10_marker_poses())):
        frame = plant.GetFrameByName(f"marker_{tag}")
        assert frame.body().name() == f"link_{link}"
        assert np.allclose(frame.CalcPose(context, frame.body().body_frame()).GetAsMatrix4(), X_LM, atol=1e-12)


def test_marker_free_variant_has_no_tag_geometry():
    assert "tag36h11" not in ur10_urdf(markers=False).read_text()
    assert ur10_urdf(markers=True).read_text().count("tag36h11_") == 7


def test_rendered_arm_shows_at_least_five_tags_with_their_ids():
    cv2 = pytest.importorskip("cv2")
    from pydrake.geometry import (
        ClippingRange,
        ColorRenderCamera,
        DepthRange,
        DepthRenderCamera,
        MakeRenderEngineVtk,
        RenderCameraCore,
        RenderEngineVtkParams,
    )
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.sensors import CameraInfo, RgbdSensor

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))    # before parsing
    Parser(plant).AddModels(str(ur10_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    core = RenderCameraCore("vtk", CameraInfo(1280, 960, np.deg2rad(45)), ClippingRange(0.1, 10.0), RigidTransform())
    sensor = builder.AddSystem(
        RgbdSensor(
            scene_graph.world_frame_id(),
            RigidTransform(ur10_camera_pose()),
            ColorRenderCamera(core, False),
            DepthRenderCamera(core, DepthRange(0.1, 9.9)),
        )
    )
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyContextFromRoot(context), UR10_Q_REF)
    rgba = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context)).data
    grey = cv2.cvtColor(np.ascontiguousarray(rgba[:, :, :3]), cv2.COLOR_RGB2GRAY)

    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    _, ids, _ = cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers(grey)
    found = set() if ids is None else set(ids.ravel().tolist())
    assert found <= set(UR10_MARKER_IDS), f"ids not on the arm: {found - set(UR10_MARKER_IDS)}"
    assert len(found) >= 5, f"detected only {sorted(found)}"
