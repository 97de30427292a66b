"""MarkerReplay: a StructureIdentifier fed by recorded marker poses sees the recorded samples."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from robogp.diagrams.kinematics_bench import KinematicsBenchConfig, ur10_poses, ur10_train_signals
from robogp.models.kinematics import identify_structure
from robogp.models.robots import UR10_MARKER_IDS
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
