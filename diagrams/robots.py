"""Robot builders by name: ``"ur10" | "scara" | "cartpole"``."""

from __future__ import annotations

import importlib
from dataclasses import replace

from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram

from robogp.diagrams.robot_diagram import RobotDiagramConfig, RobotHandles

# name -> (module, config class, builder); imported on use.
ROBOTS: dict[str, tuple[str, str, str]] = {
    "ur10": ("robogp.diagrams.ur10", "UR10Config", "make_ur10_diagram"),
    "scara": ("robogp.diagrams.scara", "ScaraConfig", "make_scara_diagram"),
    "cartpole": ("robogp.diagrams.cartpole", "CartPoleConfig", "make_cartpole_diagram"),
}


def robot_config(robot: str, **overrides) -> RobotDiagramConfig:
    """The default config of `robot`, with `overrides` (field=value) applied."""
    return replace(getattr(_module(robot), ROBOTS[robot][1])(), **overrides)


def make_robot_diagram(robot: str, config: RobotDiagramConfig | None = None,
                       meshcat: Meshcat | None = None, *, trajectory=None
                       ) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The closed-loop diagram of `robot` (see each robot's ``make_*_diagram``)."""
    builder = getattr(_module(robot), ROBOTS[robot][2])
    return builder(config or robot_config(robot), meshcat, trajectory=trajectory)


def _module(robot: str):
    if robot not in ROBOTS:
        raise ValueError(f"robot: expected one of {tuple(ROBOTS)}, got {robot!r}")
    return importlib.import_module(ROBOTS[robot][0])
