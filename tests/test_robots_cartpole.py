"""Cart-pole description: Drake's dynamics equal PILCO's published cart-pole equations."""

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from robogp.models.robots import (
    CARTPOLE_CART_MASS,
    CARTPOLE_FORCE_LIMIT,
    CARTPOLE_FRICTION,
    CARTPOLE_GRAVITY,
    CARTPOLE_POLE_LENGTH,
    CARTPOLE_POLE_MASS,
    cartpole_sdf,
)


def _plant():
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(cartpole_sdf()))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -CARTPOLE_GRAVITY])
    plant.Finalize()
    return plant


def _pilco_accelerations(z, f):
    """PILCO's cartPole dynamics (Deisenroth), z = [x, dx, theta, dtheta], theta = 0 hanging."""
    l, m1, m2, b, g = CARTPOLE_POLE_LENGTH, CARTPOLE_CART_MASS, CARTPOLE_POLE_MASS, CARTPOLE_FRICTION, CARTPOLE_GRAVITY
    _, dx, th, dth = z
    s, c = np.sin(th), np.cos(th)
    ddx = (2 * m2 * l * dth**2 * s + 3 * m2 * g * s * c + 4 * f - 4 * b * dx) / (4 * (m1 + m2) - 3 * m2 * c**2)
    ddth = (-3 * m2 * l * dth**2 * s * c - 6 * (m1 + m2) * g * s - 6 * (f - b * dx) * c) / (
        4 * l * (m1 + m2) - 3 * m2 * l * c**2
    )
    return np.array([ddx, ddth])


def test_plant_accelerations_equal_pilco_equations_at_random_states_and_forces():
    plant = _plant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(50):
        x, dx, th, dth = rng.uniform([-2, -3, -np.pi, -8], [2, 3, 3 * np.pi, 8])
        f = rng.uniform(-CARTPOLE_FORCE_LIMIT, CARTPOLE_FORCE_LIMIT)
        plant.SetPositionsAndVelocities(context, [x, th, dx, dth])
        plant.get_actuation_input_port().FixValue(context, [f])
        vdot = plant.EvalTimeDerivatives(context).get_generalized_velocity().CopyToVector()
        assert np.abs(vdot - _pilco_accelerations([x, dx, th, dth], f)).max() < 1e-9


def test_pole_tip_is_at_x_plus_l_sin_theta_minus_l_cos_theta_as_in_pilco():
    plant = _plant()
    context = plant.CreateDefaultContext()
    pole = plant.GetBodyByName("pole")
    l = CARTPOLE_POLE_LENGTH
    for theta in [0.0, np.pi / 2, np.pi, 2.0]:                  # hanging, sideways, upright
        plant.SetPositions(context, [0.3, theta])
        tip = plant.CalcPointsPositions(context, pole.body_frame(), [0, 0, -l], plant.world_frame())[:, 0]
        assert np.allclose(tip[[0, 2]], [0.3 + l * np.sin(theta), -l * np.cos(theta)], atol=1e-12)


def test_only_the_cart_is_actuated_with_the_force_limit():
    plant = _plant()
    assert plant.num_positions() == 2 and plant.num_actuators() == 1
    actuator = plant.get_joint_actuator(plant.GetJointActuatorIndices()[0])
    assert actuator.joint().name() == "x"
    assert actuator.effort_limit() == CARTPOLE_FORCE_LIMIT
    assert plant.GetJointByName("x").position_start() == 0
