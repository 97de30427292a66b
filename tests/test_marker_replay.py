"""MarkerReplay: a StructureIdentifier fed by recorded marker poses sees the recorded samples,
and the model it learns from them drives the live arm in closed loop."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from robogp.diagrams.benches.kinematics import KinematicsBenchConfig, ur10_poses, ur10_train_signals
from robogp.diagrams.kinematics_loop import marker_poses_at
from robogp.models.kinematics import identify_structure
from robogp.models.kinematics.control import ControllerConfig
from robogp.models.robots import UR10_MARKER_IDS, ur10_urdf
from robogp.systems.gp_kinematic_controller import GPKinematicController
from robogp.systems.marker_replay import MarkerReplay
from robogp.systems.structure_identifier import StructureIdentifier

PERIOD = 0.25


@pytest.fixture(scope="module")
def recording():
    q, _ = ur10_train_signals(KinematicsBenchConfig(train_samples=60, fk_test=2))
    poses = ur10_poses(q)
    poses[::7, 3] = np.nan                                   # marker 3 unseen in some frames
    return PERIOD * np.arange(len(q)), q, poses


def run_identifier(time, q, poses, identify_period):
    builder = DiagramBuilder()
    replay = builder.AddSystem(MarkerReplay(time, q, poses, UR10_MARKER_IDS))
    identifier = builder.AddSystem(StructureIdentifier(UR10_MARKER_IDS, q.shape[1], PERIOD, identify_period))
    builder.Connect(replay.GetOutputPort("marker_observations"), identifier.GetInputPort("marker_poses"))
    builder.Connect(replay.GetOutputPort("joint_position"), identifier.GetInputPort("joint_position"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(replay.end_time)
    return identifier, identifier.GetMyMutableContextFromRoot(simulator.get_mutable_context())


def test_ports_match_the_docstring(assert_ports_match_docstring, recording):
    assert_ports_match_docstring(MarkerReplay(*recording, UR10_MARKER_IDS))


def test_the_identifier_accumulates_every_recorded_sample_with_its_own_q(recording):
    time, q, poses = recording
    identifier, context = run_identifier(time, q, poses, identify_period=100.0)
    seen_poses, seen_q = identifier.data(context)
    np.testing.assert_array_equal(seen_q, q)
    np.testing.assert_array_equal(seen_poses, poses)          # NaN where unseen, in place


def test_the_replayed_identification_is_that_of_the_recorded_arrays(recording):
    time, q, poses = recording
    identifier, context = run_identifier(time, q, poses, identify_period=100.0)
    estimate = identifier.identify_now(context)
    assert estimate.structure == identify_structure(poses, q, 0.02, 0.1, seed=0)
    assert estimate.structure.identified


def test_bad_recordings_are_refused(recording):
    time, q, poses = recording
    with pytest.raises(ValueError, match="increasing"):
        MarkerReplay(time[::-1], q, poses, UR10_MARKER_IDS)
    with pytest.raises(ValueError, match="marker_poses"):
        MarkerReplay(time, q, poses[:, :3], UR10_MARKER_IDS)


def test_identifications_on_growing_recordings_converge_and_train_the_forward_kinematics(recording):
    time, q, poses = recording
    builder = DiagramBuilder()
    replay = builder.AddSystem(MarkerReplay(time, q, poses, UR10_MARKER_IDS))
    identifier = builder.AddSystem(StructureIdentifier(UR10_MARKER_IDS, q.shape[1], PERIOD, 100.0, fk_samples=30))
    builder.Connect(replay.GetOutputPort("marker_observations"), identifier.GetInputPort("marker_poses"))
    builder.Connect(replay.GetOutputPort("joint_position"), identifier.GetInputPort("joint_position"))
    simulator = Simulator(builder.Build())
    context = identifier.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    estimates = []
    for count in (40, 60):
        simulator.AdvanceTo(time[count - 1] + 1.5 * PERIOD)
        estimates.append(identifier.identify_now(context))
    assert [e.num_samples for e in estimates] == [40, 60]
    assert [e.converged for e in estimates] == [False, True]
    fk = identifier.GetOutputPort("forward_kinematics").Eval(context)
    last = fk.structure.marker_sequence[-1]
    error = fk.predict(q[:5])[:, :3, 3] - poses[:5, last, :3, 3]
    assert np.abs(error[np.isfinite(error)]).max() < 0.01          # [m]


def test_a_model_learned_from_the_recording_drives_the_live_arm_to_a_target(recording):
    """Closed loop: MarkerReplay → StructureIdentifier → GPKinematicController → joint
    controller → the UR10 plant, whose q feeds the controller back."""
    time, q, poses = recording
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(1e-3))
    Parser(plant).AddModels(str(ur10_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    replay = builder.AddSystem(MarkerReplay(time, q, poses, UR10_MARKER_IDS))
    identifier = builder.AddSystem(StructureIdentifier(UR10_MARKER_IDS, 6, PERIOD, identify_period=replay.end_time / 3))
    controller = builder.AddSystem(GPKinematicController(6, 0.1, ControllerConfig(step=0.1)))
    joint = builder.AddSystem(InverseDynamicsController(plant, [100.0] * 6, [0.0] * 6, [20.0] * 6, False))
    position = builder.AddSystem(MatrixGain(np.hstack([np.eye(6), np.zeros((6, 6))])))
    to_state = builder.AddSystem(MatrixGain(np.vstack([np.eye(6), np.zeros((6, 6))])))
    builder.Connect(replay.GetOutputPort("marker_observations"), identifier.GetInputPort("marker_poses"))
    builder.Connect(replay.GetOutputPort("joint_position"), identifier.GetInputPort("joint_position"))
    builder.Connect(identifier.GetOutputPort("forward_kinematics"), controller.GetInputPort("forward_kinematics"))
    builder.Connect(plant.get_state_output_port(), position.get_input_port())
    builder.Connect(position.get_output_port(), controller.GetInputPort("joint_position"))
    builder.Connect(controller.GetOutputPort("q_des"), to_state.get_input_port())
    builder.Connect(to_state.get_output_port(), joint.get_input_port_desired_state())
    builder.Connect(plant.get_state_output_port(), joint.get_input_port_estimated_state())
    builder.Connect(joint.get_output_port_control(), plant.get_actuation_input_port())
    builder.ExportInput(controller.GetInputPort("target_pose"), "target_pose")
    diagram = builder.Build()

    last = len(UR10_MARKER_IDS) - 1
    target = marker_poses_at(plant, q[-5], last)[0]                  # a pose the recording reached
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("target_pose").FixValue(context, RigidTransform(target))
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q[5])
    start = np.linalg.norm(marker_poses_at(plant, q[5], last)[0][:3, 3] - target[:3, 3])
    Simulator(diagram, context).AdvanceTo(replay.end_time + 4.0)
    reached = marker_poses_at(plant, plant.GetPositions(plant.GetMyContextFromRoot(context)), last)[0]
    assert identifier.GetOutputPort("forward_kinematics").Eval(identifier.GetMyContextFromRoot(context)) is not None
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 0.2 * start, (start, reached[:3, 3], target[:3, 3])
