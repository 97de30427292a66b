"""IdealMarkerCamera, StructureIdentifier and GPKinematicController, in isolation and in a short loop."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from robogp.models.kinematics.control import ControllerConfig
from robogp.models.kinematics.markers import MarkerObservations
from robogp.models.robots import random_chain
from robogp.systems.gp_kinematic_controller import GPKinematicController
from robogp.systems.ideal_marker_camera import IdealMarkerCamera
from robogp.systems.structure_identifier import StructureIdentifier

CHAIN_SEED = 3                   # a 4-link chain: 3 joints


def chain_plant():
    chain = random_chain(4, CHAIN_SEED)
    plant = MultibodyPlant(0.0)
    chain.add_to(plant)
    plant.Finalize()
    return chain, plant


@pytest.fixture(scope="module")
def learned(one_torch_thread):
    """A StructureIdentifier fed 60 samples of a random chain, identified and with its FK."""
    chain = random_chain(4, CHAIN_SEED)
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (60, 3))
    poses = chain.marker_poses(q)
    block = StructureIdentifier(ids=range(4), num_joints=3, period=0.1, identify_period=1e6, fk_samples=60)
    context = block.CreateDefaultContext()
    simulator = Simulator(block, context)
    for t in range(len(q) + 1):                  # like a camera block: at t it shows what it saw at t − 0.1
        seen = MarkerObservations(-1.0) if t == 0 else MarkerObservations.of(
            0.1 * (t - 1), {m: poses[t - 1, m] for m in range(4)}, {m: 0.0 for m in range(4)})
        block.GetInputPort("marker_poses").FixValue(context, seen)
        block.GetInputPort("joint_position").FixValue(context, q[min(t, len(q) - 1)])
        simulator.AdvanceTo(0.1 * t + 0.05)
    return chain, block, context, q


def ideal_camera():
    plant = chain_plant()[1]
    return IdealMarkerCamera(plant, {0: plant.GetFrameByName("marker_0")}, np.eye(4), 0.1)


@pytest.mark.parametrize("make", [
    ideal_camera,
    lambda: StructureIdentifier(range(4), 3, 0.1, 1.0),
    lambda: GPKinematicController(3, 0.1),
])
def test_ports_match_the_docstring(make, assert_ports_match_docstring):
    assert_ports_match_docstring(make())


def test_ideal_camera_reports_plant_marker_poses_with_the_configured_noise():
    chain, plant = chain_plant()
    markers = {m: plant.GetFrameByName(f"marker_{m}") for m in range(4)}
    q = np.array([0.3, -0.2, 0.5])
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, chain.chain_positions(q[None])[0])
    truth = chain.marker_poses(q[None])[0]
    for std in (0.0, 0.003):
        camera = IdealMarkerCamera(plant, markers, chain.X_WC, 0.1, position_std=std, rotation_std=std, seed=1)
        context = camera.CreateDefaultContext()
        camera.get_input_port().FixValue(context, plant.get_body_poses_output_port().Eval(plant_context))
        Simulator(camera, context).AdvanceTo(0.01)
        observations = camera.get_output_port().Eval(context)
        errors = [np.linalg.norm(observations.poses[m][:3, 3] - truth[m][:3, 3]) for m in range(4)]
        assert (max(errors) < 1e-9) if std == 0 else (1e-4 < np.mean(errors) < 0.02)


def test_identifier_converges_to_the_true_structure_and_trains_fk(learned):
    chain, block, context, q = learned
    first = block.identify_now(context)
    assert first.structure.identified and not first.converged and first.num_samples == 60
    second = block.identify_now(context)
    assert second.converged
    s = second.structure
    assert (s.marker_sequence, s.joint_types, s.joint_signals) == (chain.marker_sequence, chain.joint_types,
                                                                   chain.joint_signals)
    fk = block.GetOutputPort("forward_kinematics").Eval(context)
    q_test = np.random.default_rng(5).uniform(-1.0, 1.0, (20, 3))
    X_true = chain.marker_poses(q_test)[:, s.marker_sequence[-1]]
    assert np.sqrt(np.mean((fk.predict(q_test)[:, :3, 3] - X_true[:, :3, 3]) ** 2)) < 0.01


def _learned_fk(learned):
    """The chain, the identifier's FK model (identifying now if it has none yet) and its last marker."""
    chain, block, context, _ = learned
    if block.GetOutputPort("forward_kinematics").Eval(context) is None:
        block.identify_now(context), block.identify_now(context)
    fk = block.GetOutputPort("forward_kinematics").Eval(context)
    return chain, fk, fk.structure.marker_sequence[-1]


def test_controller_follows_q_without_a_model_then_descends_e_p(learned):
    chain, fk, last = _learned_fk(learned)
    q0, q_target = np.array([0.1, 0.2, -0.1]), np.array([0.3, 0.0, 0.1])
    controller = GPKinematicController(3, 0.1, ControllerConfig(step=0.05))
    c = controller.CreateDefaultContext()
    controller.GetInputPort("target_pose").FixValue(c, RigidTransform(chain.marker_poses(q_target[None])[0, last]))
    controller.GetInputPort("joint_position").FixValue(c, q0)
    controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(None))
    update = controller.EvalUniquePeriodicDiscreteUpdate(c)
    assert np.array_equal(update.get_vector(0).CopyToVector(), q0)
    controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(fk))
    errors = []
    for _ in range(40):
        c.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(c))
        errors.append(controller.GetOutputPort("error").Eval(c)[0])
    assert errors[-1] < errors[0] / 3
    assert np.all(np.diff(errors) <= 1e-12)


def test_short_closed_loop_camera_to_identifier():
    chain, plant = chain_plant()
    builder = DiagramBuilder()
    plant = builder.AddSystem(plant)
    camera = builder.AddSystem(IdealMarkerCamera(plant, {m: plant.GetFrameByName(f"marker_{m}") for m in range(4)},
                                                 chain.X_WC, 0.1, position_std=1e-3, rotation_std=1e-3))
    identifier = builder.AddSystem(StructureIdentifier(range(4), 3, 0.1, 1.0, fk_samples=30))
    q_source = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    builder.Connect(plant.get_body_poses_output_port(), camera.get_input_port())
    builder.Connect(camera.get_output_port(), identifier.GetInputPort("marker_poses"))
    builder.Connect(q_source.get_output_port(), identifier.GetInputPort("joint_position"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    Simulator(diagram, context).AdvanceTo(1.05)
    estimate = identifier.GetOutputPort("kinematic_structure").Eval(identifier.GetMyContextFromRoot(context))
    assert estimate.num_samples == 9            # samples 0.1 … 0.9: each sees the camera one period late
    assert not estimate.structure.identified and "distinct configurations" in estimate.structure.reason


def test_identifier_pairs_each_observation_with_q_at_its_time_stamp():
    block = StructureIdentifier(ids=range(2), num_joints=1, period=0.1, identify_period=1e6)
    context = block.CreateDefaultContext()
    simulator = Simulator(block, context)
    pose = np.eye(4)
    for t, stamp in enumerate([-1.0, 0.0, 0.05, 0.2]):            # the third is stale and mistimed
        block.GetInputPort("marker_poses").FixValue(context, MarkerObservations.of(stamp, {0: pose, 1: pose}, {}))
        block.GetInputPort("joint_position").FixValue(context, [10.0 * t])
        simulator.AdvanceTo(0.1 * t + 0.05)
    poses, q = block.data(context)
    assert q.ravel().tolist() == [0.0, 20.0] and poses.shape == (2, 2, 4, 4)


def test_controller_restarts_its_step_for_a_new_target(learned):
    chain, fk, last = _learned_fk(learned)
    controller = GPKinematicController(3, 0.1, ControllerConfig(step=0.05, min_step=1e-3))
    c = controller.CreateDefaultContext()
    controller.GetInputPort("joint_position").FixValue(c, np.zeros(3))
    controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(fk))
    errors = {}
    for name, q_target in (("first", np.array([0.3, 0.0, 0.1])), ("second", np.array([-0.2, 0.3, 0.0]))):
        target = RigidTransform(chain.marker_poses(q_target[None])[0, last])
        controller.GetInputPort("target_pose").FixValue(c, target)
        for _ in range(60):
            c.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(c))
        q = controller.GetOutputPort("q_des").Eval(c)
        errors[name] = np.linalg.norm(chain.marker_poses(q[None])[0, last, :3, 3] - target.translation())
    assert errors["first"] < 0.01 and errors["second"] < 0.01, errors


def test_controller_with_damping_takes_least_squares_steps_capped_at_its_step(learned):
    chain, fk, last = _learned_fk(learned)
    q0, q_target = np.array([0.1, 0.2, -0.1]), np.array([0.5, -0.2, 0.3])
    controller = GPKinematicController(3, 0.1, ControllerConfig(step=0.1, damping=0.05))
    c = controller.CreateDefaultContext()
    controller.GetInputPort("target_pose").FixValue(c, RigidTransform(chain.marker_poses(q_target[None])[0, last]))
    controller.GetInputPort("joint_position").FixValue(c, q0)
    controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(fk))
    q_des = [q0]
    for _ in range(15):
        c.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(c))
        q_des.append(controller.GetOutputPort("q_des").Eval(c).copy())
    assert np.abs(np.diff(q_des, axis=0)).max() <= 0.1 + 1e-12
    assert controller.GetOutputPort("error").Eval(c)[0] < 0.01


def test_controller_with_starts_begins_at_the_training_sample_nearest_the_target(learned):
    chain, fk, last = _learned_fk(learned)
    _, _, _, q = learned
    q0, q_target = np.array([0.9, -0.9, 0.9]), q[17] + 0.01
    X_target = chain.marker_poses(q_target[None])[0, last]
    start_error = {}
    for starts in (0, 5):
        controller = GPKinematicController(3, 0.1, ControllerConfig(step=0.1, damping=0.05, starts=starts))
        c = controller.CreateDefaultContext()
        controller.GetInputPort("target_pose").FixValue(c, RigidTransform(X_target))
        controller.GetInputPort("joint_position").FixValue(c, q0)
        controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(fk))
        c.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(c))
        start_error[starts] = controller.GetOutputPort("error").Eval(c)[0]
        first = controller.GetOutputPort("q_des").Eval(c)
        if starts:
            assert np.abs(first - q[17]).max() < 0.15           # it began at (and stepped from) the sample
    assert start_error[5] < 0.5 * start_error[0], start_error


class _ShiftedModel:
    """A forward-kinematics model off by a constant pose offset: a learned model's error at a target."""

    def __init__(self, fk, offset):
        self.fk, self.offset, self.structure = fk, np.asarray(offset, dtype=np.float64), fk.structure

    def pose_vector(self, q):
        import torch
        return self.fk.pose_vector(q) + torch.as_tensor(self.offset, dtype=q.dtype)

    def jacobian(self, q):
        return self.fk.jacobian(q)


def test_controller_with_camera_feedback_reaches_the_target_its_model_misses(learned):
    chain, fk, last = _learned_fk(learned)
    model = _ShiftedModel(fk, [0.0, 0.0, 0.02, 0.0, 0.0, 0.0])         # 2 cm off along the camera's z
    q0, q_target = np.array([0.1, 0.2, -0.1]), np.array([0.4, -0.1, 0.2])
    X_target = chain.marker_poses(q_target[None])[0, last]
    errors = {}
    for feedback in (False, True):
        controller = GPKinematicController(3, 0.1, ControllerConfig(step=0.1, damping=0.05),
                                           marker_ids=range(4) if feedback else None)
        c = controller.CreateDefaultContext()
        controller.GetInputPort("target_pose").FixValue(c, RigidTransform(X_target))
        controller.GetInputPort("forward_kinematics").FixValue(c, AbstractValue.Make(model))
        q = q0
        for k in range(60):                                  # the arm at q_des one update later
            c.SetTime(0.1 * k)
            controller.GetInputPort("joint_position").FixValue(c, q)
            if feedback:
                seen = chain.marker_poses(q[None])[0]
                controller.GetInputPort("marker_observations").FixValue(c, MarkerObservations.of(
                    0.1 * k, {m: seen[m] for m in range(4)}, {m: 0.0 for m in range(4)}))
            c.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(c))
            q = controller.GetOutputPort("q_des").Eval(c).copy()
        errors[feedback] = np.linalg.norm(chain.marker_poses(q[None])[0, last, :3, 3] - X_target[:3, 3])
    assert errors[False] > 0.005 and errors[True] < 0.001, errors
