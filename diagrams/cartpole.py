"""The PILCO cart-pole with a cart-position loop: `make_cartpole_diagram(config, meshcat=None)`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram

from robogp.diagrams.robot_diagram import (
    RobotDiagramConfig,
    RobotHandles,
    RobotSpec,
    add_model_file,
    build_robot_diagram,
)
from robogp.models.drives import CARTPOLE_DRIVE
from robogp.models.robots import CARTPOLE_GRAVITY, cartpole_sdf
from robogp.models.trajectories import JointTrajectory, SumOfSinusoids, random_sinusoids


@dataclass
class CartPoleConfig(RobotDiagramConfig):
    """RobotDiagramConfig for the cart-pole: only the cart is actuated (force ≤ 10 N), so the
    reference is the cart position [m] and the pole swings freely (q2 = 0 hanging).

    position_std: of the cart's sinusoids [m]; the "current" is the force in N (K_eq = 1).
    """

    log_period: float = 0.01
    num_sinusoids: int = 10
    max_angular_velocity: float = 2.0
    position_std: float = 0.2


def make_cartpole_diagram(config: CartPoleConfig | None = None, meshcat: Meshcat | None = None,
                          *, trajectory: JointTrajectory | None = None
                          ) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The cart-pole under a PID loop on the cart position (1-joint trajectory), g = 9.82."""
    return build_robot_diagram(CARTPOLE_SPEC, config or CartPoleConfig(), meshcat, trajectory)


def _add_cartpole(plant: MultibodyPlant, config: CartPoleConfig) -> None:
    add_model_file(plant, cartpole_sdf())
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -CARTPOLE_GRAVITY])


def _cartpole_trajectory(config: CartPoleConfig, plant: MultibodyPlant) -> SumOfSinusoids:
    if config.trajectory != "sinusoids":
        raise ValueError(f"config.trajectory: expected 'sinusoids' for the cart-pole, "
                         f"got {config.trajectory!r}")
    return random_sinusoids([0.0], config.position_std, config.num_sinusoids,
                            config.max_angular_velocity, config.seed)


CARTPOLE_SPEC = RobotSpec(
    name="cartpole",
    add_model=_add_cartpole,
    actuated_joints=(),
    drive=CARTPOLE_DRIVE,
    friction=None,
    kp=np.array([40.0]),      # N/m
    ki=np.array([0.0]),       # N/(m·s)
    kd=np.array([8.0]),       # N·s/m
    make_trajectory=_cartpole_trajectory,
)
