"""The UR10 in closed loop: `make_ur10_diagram(config, meshcat=None, *, trajectory=None)`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, System

from robogp.diagrams.robot_diagram import (
    RobotDiagramConfig,
    RobotHandles,
    RobotSpec,
    add_model_file,
    build_robot_diagram,
)
from robogp.models.drives import UR10_DRIVE
from robogp.models.friction import ur10_friction
from robogp.models.robots import UR10_Q_REF, ur10_urdf
from robogp.models.trajectories import (
    JointTrajectory,
    QuinticWaypoints,
    SplineTrajectory,
    cartesian_circle,
    random_hemisphere_waypoints,
    random_sinusoids,
)

UR10_TOOL_FRAME = "dh_6"        # the flange (DH frame 6)


@dataclass
class UR10Config(RobotDiagramConfig):
    """RobotDiagramConfig for the UR10 (1 ms plant step, data every 8 ms as in §4.6).

    position_std: of the sinusoids about UR10_Q_REF [rad]; num_waypoints and
    max_joint_speed [rad/s] of hemisphere reaching (points 0.5–1.1 m from the base, z ≥ 0);
    wrist_range [rad]: with reaching, each way-point also turns joint 6 to a uniform
    random angle within ±wrist_range of UR10_Q_REF's (0: joint 6 stays, as the position
    IK leaves it), at most max_joint_speed;
    circle_radius [m] and circle_speed [m/s]: the Cartesian circle of §3.4/§4.6
    (`ur10_circle`).
    """

    num_sinusoids: int = 20
    max_angular_velocity: float = 1.0
    position_std: float = 0.25
    num_waypoints: int = 10
    max_joint_speed: float = 1.0
    wrist_range: float = 0.0
    circle_radius: float = 0.3
    circle_speed: float = 0.03


def make_ur10_diagram(config: UR10Config | None = None, meshcat: Meshcat | None = None, *,
                      trajectory: JointTrajectory | None = None, feedforward: System | None = None
                      ) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The UR10 under PID (or inverse-dynamics) control following `trajectory` (6 joints).

    Without `trajectory`, the one `config.trajectory` names. The base link_0 is welded to
    the world; the markers are drawn only in Meshcat (the plain loop has no geometry).
    feedforward: a torque System added to the controller's (see `build_robot_diagram`).
    """
    return build_robot_diagram(UR10_SPEC, config or UR10Config(), meshcat, trajectory,
                               feedforward)


def _add_ur10(plant: MultibodyPlant, config: UR10Config) -> None:
    add_model_file(plant, ur10_urdf(markers=True), "link_0")


def _ur10_trajectory(config: UR10Config, plant: MultibodyPlant) -> JointTrajectory:
    tool = plant.GetFrameByName(UR10_TOOL_FRAME)
    if config.trajectory == "sinusoids":
        return random_sinusoids(UR10_Q_REF, config.position_std, config.num_sinusoids,
                                config.max_angular_velocity, config.seed)
    if config.trajectory == "waypoints":
        reaching = random_hemisphere_waypoints(plant, tool, UR10_Q_REF,
                                               num_points=config.num_waypoints,
                                               max_joint_speed=config.max_joint_speed,
                                               seed=config.seed)
        return _turn_wrist(reaching, config) if config.wrist_range > 0 else reaching
    if config.trajectory == "circle":
        return ur10_circle(plant, config)
    raise ValueError(f"config.trajectory: expected 'sinusoids', 'waypoints' or 'circle', "
                     f"got {config.trajectory!r}")


def ur10_circle(plant: MultibodyPlant, config: UR10Config, revolutions: float = 1.0) -> SplineTrajectory:
    """The circle of §3.4/§4.6 for `plant`'s UR10: config.circle_radius [m] at
    config.circle_speed [m/s], `revolutions` turns, horizontal, centred circle_radius in +x
    of the flange's position at UR10_Q_REF, from the IK solution nearest UR10_Q_REF. (A
    circle centred in −x passes 3 cm from the base's axis: the shoulder singularity, where
    the IK spun joint 1 at 11 rad/s.)"""
    tool = plant.GetFrameByName(UR10_TOOL_FRAME)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, UR10_Q_REF)
    start = plant.CalcPointsPositions(context, tool, np.zeros(3), plant.world_frame())[:, 0]
    center = start + np.array([config.circle_radius, 0.0, 0.0])
    return cartesian_circle(plant, tool, UR10_Q_REF, center=center, radius=config.circle_radius,
                            speed=config.circle_speed, revolutions=revolutions)


def _turn_wrist(reaching: QuinticWaypoints, config: UR10Config) -> QuinticWaypoints:
    """`reaching` with joint 6 sent to a random angle at every way-point but the start;
    a segment lasts long enough that joint 6's quintic peaks at most at max_joint_speed."""
    rng = np.random.default_rng([config.seed, 6])
    waypoints = reaching.waypoints.copy()
    waypoints[1:, 5] = UR10_Q_REF[5] + rng.uniform(-config.wrist_range, config.wrist_range,
                                                   waypoints.shape[0] - 1)
    wrist = 1.875 * np.abs(np.diff(waypoints[:, 5])) / config.max_joint_speed
    return QuinticWaypoints(waypoints, np.maximum(reaching.durations, wrist))


UR10_SPEC = RobotSpec(
    name="ur10",
    add_model=_add_ur10,
    actuated_joints=tuple(f"joint_{i}" for i in range(1, 7)),
    drive=UR10_DRIVE,
    friction=ur10_friction,
    kp=np.array([3000.0, 3000.0, 1500.0, 300.0, 300.0, 100.0]),       # N·m/rad
    ki=np.array([3000.0, 3000.0, 1500.0, 300.0, 300.0, 100.0]),       # N·m/(rad·s)
    kd=np.array([150.0, 150.0, 75.0, 15.0, 15.0, 5.0]),               # N·m·s/rad
    make_trajectory=_ur10_trajectory,
)
