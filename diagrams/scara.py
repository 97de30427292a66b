"""The SCARA (RRPR) in closed loop: `make_scara_diagram(config, meshcat=None, *, trajectory=None)`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram

from robogp.diagrams.robot_diagram import (
    RobotDiagramConfig,
    RobotHandles,
    RobotSpec,
    add_model_file,
    add_urdf_text,
    build_robot_diagram,
)
from robogp.models.drives import SCARA_DRIVE
from robogp.models.friction import scara_friction
from robogp.models.robots import perturbed_scara_urdf, scara_urdf
from robogp.models.trajectories import JointTrajectory, SumOfSinusoids, random_sinusoids, within_limits


@dataclass
class ScaraConfig(RobotDiagramConfig):
    """RobotDiagramConfig for the SCARA: the excitation of §3.4 (200 sinusoids a joint,
    ω in [−2, 2] rad/s), one sample every 10 ms, no drive dynamics (the data are joint
    torques). The default gains suit drive = False; with the drive's rotors, raise joint 4's.

    position_std: standard deviation of each joint about the middle of its range [rad, rad,
    m, rad], at most a sixth of the range, and scaled down where the reference would come
    within 5 % of the range of a limit before `duration` (`within_limits`);
    kinematics_seed: None for the nominal SCARA, or the seed of a kinematically perturbed
    copy (the data-generating robot of the model-bias study,
    `robogp.models.robots.scara.perturbed_scara_urdf`).
    """

    log_period: float = 0.01
    drive: bool = False
    position_std: list[float] = field(default_factory=lambda: [0.6, 0.6, 0.03, 0.6])
    kinematics_seed: int | None = None


def make_scara_diagram(config: ScaraConfig | None = None, meshcat: Meshcat | None = None, *,
                       trajectory: JointTrajectory | None = None) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The SCARA under PID (or inverse-dynamics) control following `trajectory` (4 joints)."""
    return build_robot_diagram(SCARA_SPEC, config or ScaraConfig(), meshcat, trajectory)


def _add_scara(plant: MultibodyPlant, config: ScaraConfig) -> None:
    if config.kinematics_seed is None:
        add_model_file(plant, scara_urdf())
    else:
        add_urdf_text(plant, perturbed_scara_urdf(config.kinematics_seed))


def _scara_trajectory(config: ScaraConfig, plant: MultibodyPlant) -> SumOfSinusoids:
    if config.trajectory != "sinusoids":
        raise ValueError(f"config.trajectory: expected 'sinusoids' for the SCARA, "
                         f"got {config.trajectory!r}")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    finite = np.isfinite(lower) & np.isfinite(upper)
    offset = np.where(finite, 0.5 * (lower + upper), 0.0)
    std = np.asarray(config.position_std, dtype=np.float64)
    std = np.where(finite, np.minimum(std, (upper - lower) / 6.0), std)
    trajectory = random_sinusoids(offset, std, config.num_sinusoids, config.max_angular_velocity,
                                  config.seed)
    return within_limits(trajectory, lower, upper, config.duration, config.log_period)



# Gains: about 20–60 rad/s and damping ratio 0.6–0.8 on the link inertias (joint 4 carries
# a 0.025 kg·m² gripper and payload), with kd·h below 0.25 of the smallest effective inertia
# for the 1 ms explicit controller step.
SCARA_SPEC = RobotSpec(
    name="scara",
    add_model=_add_scara,
    actuated_joints=(),
    drive=SCARA_DRIVE,
    friction=scara_friction,
    kp=np.array([2000.0, 600.0, 20000.0, 90.0]),    # N·m/rad, N/m for joint 3
    ki=np.array([2000.0, 600.0, 20000.0, 90.0]),    # N·m/(rad·s), N/(m·s)
    kd=np.array([150.0, 30.0, 400.0, 2.0]),         # N·m·s/rad, N·s/m
    make_trajectory=_scara_trajectory,
)
