"""SCARA description: prismatic joint axis, DH kinematics, bounded seeded perturbations."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from robogp.models.robots import SCARA_NOMINAL, perturbed_scara_urdf, scara_urdf
from robogp.models.robots.dh import dh_frames
from robogp.models.robots.scara import SCARA_ANGLE_PERTURBATION, SCARA_LENGTH_PERTURBATION


def _plant(urdf_text=None):
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.AddModelsFromString(urdf_text, "urdf") if urdf_text else parser.AddModels(str(scara_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0"))
    plant.Finalize()
    return plant


def _end_effector(plant, context, q):
    plant.SetPositions(context, q)
    return plant.GetFrameByName("dh_4").CalcPoseInWorld(context).translation()


def test_nominal_prismatic_joint_moves_end_effector_straight_down():
    plant = _plant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for q in rng.uniform([-2.5, -2.5, 0.0, -4.0], [2.5, 2.5, 0.0, 4.0], (10, 4)):
        p0 = _end_effector(plant, context, q)
        p1 = _end_effector(plant, context, q + [0, 0, 0.1, 0])
        assert np.allclose(p1 - p0, [0, 0, -0.1], atol=1e-12)


def test_nominal_reach_and_joint_kinds_are_adept_ones():
    plant = _plant()
    context = plant.CreateDefaultContext()
    assert np.allclose(_end_effector(plant, context, np.zeros(4)), [0.8, 0, 0.877 - 0.2], atol=1e-12)
    kinds = [plant.GetJointByName(f"joint_{i}").type_name() for i in range(1, 5)]
    assert kinds == ["revolute", "revolute", "prismatic", "revolute"]
    assert np.isclose(plant.GetJointByName("joint_3").position_upper_limits()[0], 0.195)


@pytest.mark.parametrize("seed", [0, 7])
def test_perturbed_copy_differs_from_nominal_within_bounds_and_matches_its_dh(seed):
    perturbed = SCARA_NOMINAL.perturbed(seed)
    for field, bound in [("d", SCARA_LENGTH_PERTURBATION), ("a", SCARA_LENGTH_PERTURBATION),
                         ("theta", SCARA_ANGLE_PERTURBATION), ("alpha", SCARA_ANGLE_PERTURBATION)]:
        delta = np.subtract(getattr(perturbed, field), getattr(SCARA_NOMINAL, field))
        assert np.all(np.abs(delta) <= bound) and np.all(delta != 0), field
    plant = _plant(perturbed_scara_urdf(seed))
    context = plant.CreateDefaultContext()
    q = np.array([0.4, -0.7, 0.1, 1.2])
    expected = dh_frames(perturbed.dh(), q[None])[0, -1, :3, 3]
    assert np.abs(_end_effector(plant, context, q) - expected).max() < 1e-9
    assert np.linalg.norm(expected - dh_frames(SCARA_NOMINAL.dh(), q[None])[0, -1, :3, 3]) > 1e-3


def test_perturbation_is_reproducible_from_its_seed():
    assert perturbed_scara_urdf(3) == perturbed_scara_urdf(3)
    assert perturbed_scara_urdf(3) != perturbed_scara_urdf(4)


@pytest.mark.parametrize("seed", [1.0, "1", None, True])
def test_perturbation_rejects_a_seed_that_is_not_an_int(seed):
    with pytest.raises(ValueError, match="seed: expected an int"):
        perturbed_scara_urdf(seed)
