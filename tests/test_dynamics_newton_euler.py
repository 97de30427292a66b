"""The compiled Newton–Euler torques equal Drake's, through the regressor and through ParametricTorque."""

import numpy as np
import pytest

from robogp.models.collision import ParametricTorque
from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.dynamics.newton_euler import ChainInverseDynamics
from robogp.models.robots import SCARA_NOMINAL, scara_urdf_text, ur10_urdf_text


@pytest.mark.parametrize("text", [ur10_urdf_text(markers=False), scara_urdf_text(SCARA_NOMINAL)],
                         ids=["ur10", "scara"])
def test_the_torques_of_non_physical_parameter_rows_equal_the_regressor_and_drake(text):
    regressor = RigidBodyRegressor(text)
    rng = np.random.default_rng(3)
    scale = np.abs(regressor.nominal_parameters).max()
    parameters = regressor.nominal_parameters + scale * rng.normal(size=(5, regressor.num_parameters))
    parameters[1, ::10] = 0.0                                   # massless bodies
    chain, drake = ChainInverseDynamics(regressor, parameters), ParametricTorque(regressor, parameters)
    for _ in range(10):
        q, qd, qdd = 2.0 * rng.normal(size=(3, regressor.num_joints))
        phi = regressor(q[None], qd[None], qdd[None])[0]                           # (n, P)
        torque = chain(q, qd, qdd).copy()
        reference = parameters @ phi.T
        bound = 1e-12 * np.abs(parameters).max() * np.abs(phi).max()
        assert np.allclose(torque, reference, rtol=0, atol=bound)
        assert np.allclose(torque, drake(q, qd, qdd), rtol=0, atol=bound)


def test_parameters_of_the_wrong_width_are_refused():
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    with pytest.raises(ValueError, match="60 inertial parameters"):
        ChainInverseDynamics(regressor, np.zeros((2, 59)))


@pytest.mark.parametrize("text", [ur10_urdf_text(markers=False), scara_urdf_text(SCARA_NOMINAL)],
                         ids=["ur10", "scara"])
def test_the_momentum_terms_and_gravity_equal_drakes_mass_matrix_bias_and_gravity(text):
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from robogp.models.collision.reaction import GravityCompensation
    from robogp.models.dynamics.newton_euler import ChainMomentumTerms

    regressor = RigidBodyRegressor(text)
    plant = MultibodyPlant(0.0)
    (instance,) = Parser(plant).AddModelsFromString(text, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.get_body(plant.GetBodyIndices(instance)[0]).body_frame())
    plant.Finalize()
    context = plant.CreateDefaultContext()

    def mass(q):
        plant.SetPositions(context, q)
        return plant.CalcMassMatrix(context)

    step = 1e-6
    terms, gravity = ChainMomentumTerms(regressor, regressor.nominal_parameters, step), GravityCompensation(text)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd = 1.5 * rng.normal(size=(2, regressor.num_joints))
        plant.SetPositionsAndVelocities(context, np.concatenate([q, qd]))
        bias, weight = plant.CalcBiasTerm(context), -plant.CalcGravityGeneralizedForces(context)
        reference = np.stack([mass(q) @ qd, (mass(q + step * qd) - mass(q - step * qd)) @ qd / (2 * step),
                              bias, weight])
        scale = np.abs(reference).max(axis=1, keepdims=True)
        # Ṁ q̇ by the difference: both sides' rounding (1e-16 |M q̇|) over the step 1e-6
        tolerance = np.array([[1e-13], [2e-9], [1e-13], [1e-13]]) * scale
        assert (np.abs(terms(q, qd) - reference) <= tolerance).all()
        assert np.allclose(gravity(q), weight, rtol=0, atol=1e-13 * scale[3, 0])
