"""The rigid-body regressor: Φ^d π against Drake's inverse dynamics and simulated torques."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.robots import robot_config
from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.robots import SCARA_NOMINAL, scara_urdf_text, ur10_urdf_text

DESCRIPTIONS = {"scara": lambda: scara_urdf_text(SCARA_NOMINAL), "ur10": lambda: ur10_urdf_text(markers=False)}


def _drake_inverse_dynamics(text, q, qd, qdd):
    """τ = M q̈ + C q̇ − τ_g from a separately parsed plant (gravity as a force element)."""
    plant = MultibodyPlant(0.0)
    (instance,) = Parser(plant).AddModelsFromString(text, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.get_body(plant.GetBodyIndices(instance)[0]).body_frame())
    plant.Finalize()
    context, forces = plant.CreateDefaultContext(), MultibodyForces(plant)
    torques = []
    for state, acceleration in zip(np.hstack([q, qd]), qdd):
        plant.SetPositionsAndVelocities(context, state)
        forces.SetZero()
        plant.CalcForceElementsContribution(context, forces)
        torques.append(plant.CalcInverseDynamics(context, acceleration, forces))
    return np.array(torques)


@pytest.mark.parametrize("robot", ["scara", "ur10"])
def test_regressor_times_nominal_parameters_equals_drake_inverse_dynamics(robot):
    text = DESCRIPTIONS[robot]()
    regressor = RigidBodyRegressor(text)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-2, 2, (8, regressor.num_joints)) for _ in range(3))
    tau = regressor(q, qd, qdd) @ regressor.nominal_parameters
    reference = _drake_inverse_dynamics(text, q, qd, qdd)
    assert np.abs(reference).max() > 1.0
    assert np.abs(tau - reference).max() < 1e-9


def test_regressor_reproduces_simulated_scara_torques_and_sees_the_model_bias():
    nominal = RigidBodyRegressor(scara_urdf_text(SCARA_NOMINAL))
    assert nominal.joint_types == ("revolute", "revolute", "prismatic", "revolute")
    assert nominal.num_parameters == 40
    for kinematics_seed, biased in ((None, False), (3, True)):
        config = robot_config("scara", kinematics_seed=kinematics_seed)
        data = generate_dataset("scara", 0.3, 0, config=config)
        error = np.abs(nominal(data.q, data.qd, data.qdd) @ nominal.nominal_parameters - data.tau).max()
        assert (error > 1e-3) if biased else (error < 1e-9)


def test_regressor_refuses_inputs_of_the_wrong_width():
    regressor = RigidBodyRegressor(DESCRIPTIONS["scara"]())
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        regressor(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
