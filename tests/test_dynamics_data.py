"""The UR10 data the inverse-dynamics estimators learn from: with friction, the logged
motor torque K_eq i is the rigid-body torque plus the drive's plus the friction the
plant felt, at the logged q̈ (so the label is the torque that acts); turning the wrist
makes joint 6 carry a signal."""

from dataclasses import replace

import numpy as np
import pytest

from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.inverse_dynamics_loop import motor_torque
from robogp.diagrams.ur10 import UR10Config, make_ur10_diagram
from robogp.models.drives import UR10_DRIVE
from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.robots import UR10_Q_REF, ur10_urdf_text


@pytest.fixture(scope="module")
def reaching():
    config = UR10Config(trajectory="waypoints", friction=True, ki=[0.0] * 6, num_waypoints=3,
                        wrist_range=1.0)
    return generate_dataset("ur10", 4.0, 5, config=config)


def test_motor_torque_is_rigid_body_plus_drive_minus_friction_at_the_logged_acceleration(reaching):
    data = reaching
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    rigid = regressor(data.q, data.qd, data.qdd) @ regressor.nominal_parameters
    drive = UR10_DRIVE.reflected_inertia * data.qdd + UR10_DRIVE.joint_damping * data.qd
    residual = motor_torque(data) - (rigid + drive - data.friction_torque)
    assert np.abs(data.friction_torque).max() > 5.0
    assert np.abs(residual).max() < 0.05


def test_wrist_range_sends_joint_6_to_random_angles_within_it_and_zero_leaves_it():
    config = UR10Config(trajectory="waypoints", num_waypoints=4, wrist_range=1.0, seed=5)
    turned = make_ur10_diagram(config)[2].trajectory
    still = make_ur10_diagram(replace(config, wrist_range=0.0))[2].trajectory
    offsets = turned.waypoints[1:, 5] - UR10_Q_REF[5]
    assert np.abs(offsets).max() <= 1.0 and np.ptp(offsets) > 0.1
    assert np.allclose(turned.waypoints[:, :5], still.waypoints[:, :5])
    assert np.allclose(still.waypoints[:, 5], UR10_Q_REF[5])
    peak_speed = 1.875 * np.abs(np.diff(turned.waypoints[:, 5])) / turned.durations
    assert peak_speed.max() <= config.max_joint_speed + 1e-12
