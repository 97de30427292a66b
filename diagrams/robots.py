"""Robot builders by name (``"ur10" | "scara" | "cartpole"``) or by RobotSpec (any robot,
e.g. one read by `robot_from_file`)."""

from __future__ import annotations

import importlib
from dataclasses import replace
from types import ModuleType
from typing import Any

from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, System

from robogp.diagrams.robot_diagram import RobotDiagramConfig, RobotHandles, RobotSpec, build_robot_diagram
from robogp.diagrams.robot_file import RobotFileConfig, robot_from_file
from robogp.models.trajectories import JointTrajectory

# name -> (module, config class, builder); imported on use.
ROBOTS: dict[str, tuple[str, str, str]] = {
    "ur10": ("robogp.diagrams.ur10", "UR10Config", "make_ur10_diagram"),
    "scara": ("robogp.diagrams.scara", "ScaraConfig", "make_scara_diagram"),
    "cartpole": ("robogp.diagrams.cartpole", "CartPoleConfig", "make_cartpole_diagram"),
}

__all__ = ["ROBOTS", "RobotFileConfig", "RobotSpec", "make_robot_diagram", "robot_config", "robot_from_file",
           "robot_name"]


def robot_config(robot: str | RobotSpec, **overrides: Any) -> RobotDiagramConfig:
    """The default config of `robot` (a name or a RobotSpec), with `overrides` (field=value) applied."""
    if isinstance(robot, RobotSpec):
        return replace(robot.default_config(), **overrides)
    return replace(getattr(_module(robot), ROBOTS[robot][1])(), **overrides)


def make_robot_diagram(robot: str | RobotSpec, config: RobotDiagramConfig | None = None,
                       meshcat: Meshcat | None = None, *, trajectory: JointTrajectory | None = None,
                       feedforward: System | None = None
                       ) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The closed-loop diagram of `robot`: a name (see each robot's ``make_*_diagram``) or a
    RobotSpec (`build_robot_diagram`). feedforward: a torque System added to the
    controller's (a RobotSpec, or the UR10)."""
    if isinstance(robot, RobotSpec):
        return build_robot_diagram(robot, config or robot_config(robot), meshcat, trajectory, feedforward)
    builder = getattr(_module(robot), ROBOTS[robot][2])
    extra = {} if feedforward is None else {"feedforward": feedforward}
    return builder(config or robot_config(robot), meshcat, trajectory=trajectory, **extra)


def robot_name(robot: str | RobotSpec) -> str:
    """The name of a robot given by name or by RobotSpec."""
    return robot.name if isinstance(robot, RobotSpec) else robot


def _module(robot: str) -> ModuleType:
    if robot not in ROBOTS:
        raise ValueError(f"robot: expected one of {tuple(ROBOTS)}, got {robot!r} (or a RobotSpec: robot_from_file)")
    return importlib.import_module(ROBOTS[robot][0])
