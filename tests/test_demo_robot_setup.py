"""The demo's view of a robot from its file: tags on every link, a camera that sees them."""

import numpy as np
import pytest

from robogp.diagrams.demo.setup import demo_plant, demo_robot
from robogp.diagrams.kinematics_camera import RenderedRobot
from robogp.diagrams.robot_diagram import RobotDiagramConfig
from robogp.diagrams.robot_file import robot_from_file
from robogp.models.robots import robot_description


@pytest.mark.slow
def test_stanford_arm_gets_a_tag_per_link_that_the_rendered_camera_detects():
    robot = demo_robot(robot_from_file(robot_description("stanford5")))
    assert robot.links == ("link_0", "link_1", "link_2", "link_3", "link_4", "link_5")
    assert robot.marker_ids == tuple(range(6))
    assert robot.span[2] == pytest.approx(0.25 * (50 - 12) * 0.0254)         # the boom: a quarter of its range [m]
    plant = demo_plant(robot)
    assert all(plant.HasFrameNamed(f"marker_{k}") for k in robot.marker_ids)
    rendered = RenderedRobot(lambda p: robot.spec.add_model(p, RobotDiagramConfig()), robot.marker_ids, robot.X_WC,
                             robot.camera_width, robot.camera_height)
    frames = rendered.marker_poses(np.vstack([robot.home, robot.region(8, 5)]))
    seen = np.isfinite(frames.poses[..., 0, 0])
    assert seen[0].all(), seen[0]                                           # every tag at home
    assert (seen.mean(axis=0) >= 0.5).all(), seen.mean(axis=0)
    error = np.linalg.norm(frames.poses[seen][:, :3, 3] - frames.truth[seen][:, :3, 3], axis=1)
    assert np.median(error) < 0.01                                          # m


def test_a_file_with_its_own_tags_keeps_them_and_only_urdf_is_taken():
    from robogp.diagrams.demo.ur10 import ur10_spec
    spec = ur10_spec()
    robot = demo_robot(spec)
    assert robot.spec is spec and robot.marker_ids == tuple(range(7))          # the file's marker_0 … marker_6
    assert robot.regressor_urdf == robot_description("ur10").read_text()
    with pytest.raises(ValueError, match="URDF"):
        demo_robot(robot_from_file(robot_description("cartpole"), effort_limits=[10.0, 1.0]))
