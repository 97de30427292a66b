"""Random serial chains: numpy marker kinematics equal Drake's, ground truth is consistent."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from robogp.models.robots import random_chain


def _drake_marker_poses(chain, q):
    plant = MultibodyPlant(0.0)
    model = chain.add_to(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    X_CW = RigidTransform(chain.X_WC).inverse()
    poses = np.empty((len(q), chain.n_links, 4, 4))
    for t, q_t in enumerate(q):
        positions = np.zeros(plant.num_positions())
        for k, column in enumerate(chain.joint_signals):            # chain joint k+1 ← q[:, column]
            positions[plant.GetJointByName(f"joint_{k + 1}", model).position_start()] = q_t[column]
        plant.SetPositions(context, positions)
        for m in range(chain.n_links):
            X_WM = plant.GetFrameByName(f"marker_{m}", model).CalcPoseInWorld(context)
            poses[t, m] = (X_CW @ X_WM).GetAsMatrix4()
    return poses


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_numpy_marker_poses_equal_drake_plant_kinematics(seed):
    chain = random_chain(6, seed)
    q = np.random.default_rng(seed).uniform(-1.0, 1.0, (5, 5))
    assert np.abs(chain.marker_poses(q) - _drake_marker_poses(chain, q)).max() < 1e-9


def test_ground_truth_is_a_shuffled_structure_with_both_joint_types():
    chains = [random_chain(6, seed) for seed in range(20)]
    for chain in chains:
        assert sorted(chain.marker_sequence) == list(range(6))
        assert list(chain.marker_sequence) != sorted(chain.marker_sequence)
        assert sorted(chain.joint_signals) == list(range(5))
        assert set(chain.joint_types) <= {"revolute", "prismatic"}
    assert {t for c in chains for t in c.joint_types} == {"revolute", "prismatic"}
    assert any(list(c.joint_signals) != sorted(c.joint_signals) for c in chains)


def test_joint_signal_drives_the_link_the_ground_truth_names():
    chain = random_chain(6, 5)
    q = np.zeros((2, 5))
    k = 2                                                           # move chain joint 3 only
    q[1, chain.joint_signals[k]] = 0.3
    moved = np.abs(np.diff(chain.marker_poses(q), axis=0)).max(axis=(0, 2, 3)) > 1e-12
    expected = np.zeros(6, bool)
    expected[list(chain.marker_sequence[k + 1:])] = True           # markers beyond that joint
    assert np.array_equal(moved, expected)


def test_camera_looks_at_the_chain_from_about_two_metres():
    for seed in range(10):
        chain = random_chain(6, seed)
        p_CM = chain.marker_poses(np.zeros((1, 5)))[0, :, :3, 3]
        assert np.all(p_CM[:, 2] > 0.5)                             # in front of the camera
        assert 1.5 < np.median(p_CM[:, 2]) < 2.5


def test_same_seed_gives_the_same_chain():
    a, b = random_chain(4, 11), random_chain(4, 11)
    assert a.urdf == b.urdf and a.marker_sequence == b.marker_sequence
    assert np.array_equal(a.X_WC, b.X_WC)


@pytest.mark.parametrize(
    "n_links, seed, message",
    [(0, 0, "n_links: expected"), (-2, 0, "n_links: expected"), (2.0, 0, "n_links: expected"),
     (100, 0, "n_links: expected"), (3, 0.5, "seed: expected an int"), (3, "0", "seed: expected an int")],
)
def test_bad_arguments_raise_clear_value_errors(n_links, seed, message):
    with pytest.raises(ValueError, match=message):
        random_chain(n_links, seed)


def test_marker_poses_rejects_wrong_joint_count():
    with pytest.raises(ValueError, match=r"q: expected shape \(T, 5\)"):
        random_chain(6, 0).marker_poses(np.zeros((3, 4)))
