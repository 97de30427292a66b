"""Dataset generation and the npz + JSON file format."""

import json

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.robots import make_robot_diagram, robot_config
from robogp.models.datasets import Dataset, read_dataset, write_dataset


@pytest.fixture(scope="module")
def ur10_data():
    return generate_dataset("ur10", 0.4, seed=3, config=robot_config("ur10", friction=True),
                            current_noise_std=0.01)


def test_dataset_survives_a_write_read_round_trip(ur10_data, tmp_path):
    path = write_dataset(tmp_path / "ur10", ur10_data)
    assert path.suffix == ".npz"
    back = read_dataset(path)
    for name in ("time", "q", "qd", "qdd", "tau", "motor_current", "commanded_current",
                 "position_error", "velocity_error", "friction_torque"):
        assert np.array_equal(getattr(back, name), getattr(ur10_data, name)), name
    assert back.metadata["robot"] == "ur10" and back.metadata["seed"] == 3
    assert back.metadata["config"]["friction"] is True
    assert json.loads(json.dumps(back.metadata)) == back.metadata


def test_generated_dataset_has_the_thesis_sampling_and_shapes(ur10_data):
    assert ur10_data.num_samples == 50 and ur10_data.num_joints == 6     # 0.4 s at 8 ms
    assert np.allclose(np.diff(ur10_data.time), 0.008)
    assert np.abs(ur10_data.motor_current - ur10_data.commanded_current).max() > 0  # noise


def test_generated_dataset_is_reproducible_from_its_seed():
    a = generate_dataset("scara", 0.2, seed=1)
    b = generate_dataset("scara", 0.2, seed=1)
    c = generate_dataset("scara", 0.2, seed=2)
    assert np.array_equal(a.q, b.q) and not np.allclose(a.q, c.q)


def test_dataset_torque_is_the_rigid_body_inverse_dynamics_of_its_motion():
    config = robot_config("ur10", drive=False)
    data = generate_dataset("ur10", 0.2, seed=0, config=config)
    _, plant, _ = make_robot_diagram("ur10", config)
    context = plant.CreateDefaultContext()
    for q, qd, qdd, tau in zip(data.q, data.qd, data.qdd, data.tau):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, qd)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)
        expected = plant.CalcInverseDynamics(context, qdd, forces)
        assert np.allclose(tau, expected, atol=1e-6 * (1 + np.abs(expected).max()))


def test_generate_dataset_rejects_bad_arguments():
    with pytest.raises(ValueError, match=r"robot: expected one of .* got 'puma'"):
        generate_dataset("puma", 1.0, seed=0)
    with pytest.raises(ValueError, match="seed: expected an int, got '7'"):
        generate_dataset("ur10", 1.0, seed="7")
    with pytest.raises(ValueError, match=r"duration: expected ≥ 0 s, got -2"):
        generate_dataset("ur10", -2, seed=0)


def test_dataset_rejects_signals_of_mismatched_shape():
    good = {name: np.zeros((3, 2)) for name in (
        "q", "qd", "qdd", "tau", "motor_current", "commanded_current", "position_error",
        "velocity_error", "friction_torque")}
    with pytest.raises(ValueError, match=r"Dataset.tau: expected shape \(3, 2\).*got \(3, 4\)"):
        Dataset(time=np.zeros(3), **{**good, "tau": np.zeros((3, 4))})
