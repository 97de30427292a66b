"""The UR10 kinematics loop: learn from way-points through the camera, then reach targets."""

import numpy as np
import pytest

from robogp.diagrams.kinematics_loop import KinematicsLoopConfig, make_kinematics_loop_diagram, run_kinematics_loop

SHORT = KinematicsLoopConfig(waypoints=14, max_joint_speed=1.0, camera_period=0.1, identify_period=8.0,
                             targets=2, settle_time=4.0)


def test_loop_diagram_exports_the_selector_and_target_inputs():
    loop = make_kinematics_loop_diagram(KinematicsLoopConfig(waypoints=3))
    names = {loop.diagram.get_input_port(i).get_name() for i in range(loop.diagram.num_input_ports())}
    assert names == {"reference_selector", "target_pose"}
    with pytest.raises(ValueError, match="camera"):
        make_kinematics_loop_diagram(KinematicsLoopConfig(camera="stereo"))


@pytest.mark.slow
def test_ur10_learns_its_structure_in_the_loop_then_the_controller_approaches_the_targets(one_torch_thread):
    result = run_kinematics_loop(SHORT)
    assert result["identified"], result
    assert result["marker_sequence"] == list(range(7)) and result["joint_signals"] == list(range(6))
    assert result["joint_types"] == ["revolute"] * 6
    assert result["samples"] > 100
    for run in result["runs"]:
        start, reached = np.linalg.norm(run["start_error"][:3]), np.linalg.norm(run["true_error"][:3])
        assert reached < min(0.1, start / 3), (start, reached)
