"""The UR10's one-diagram demo: `robogp.diagrams.demo.robot` on the UR10's file, its way-point
region about UR10_WORKSPACE_CENTER (the wrist turned so that the camera sees its tags).
The names users import from here keep working."""

from __future__ import annotations

from pathlib import Path

from pydrake.geometry import Meshcat

from robogp.diagrams.demo.robot import (
    FULL_KINEMATICS,
    QUICK_KINEMATICS,
    DemoRobot,
    RobotDemo,
    RobotDemoConfig,
    RobotDemoModels,
    make_robot_demo_diagram,
    robot_for_demo,
    run_robot_demo,
    train_robot_demo_models,
)
from robogp.diagrams.kinematics_camera import UR10_WORKSPACE_CENTER
from robogp.diagrams.robot_diagram import RobotSpec
from robogp.diagrams.robot_file import robot_from_file
from robogp.diagrams.ur10 import UR10_SPEC
from robogp.models.robots import ur10_urdf

UR10DemoConfig = RobotDemoConfig
UR10DemoModels = RobotDemoModels
UR10Demo = RobotDemo

__all__ = ["UR10DemoConfig", "UR10DemoModels", "UR10Demo", "QUICK_KINEMATICS", "FULL_KINEMATICS", "ur10_spec",
           "ur10_demo_robot", "make_ur10_demo_diagram", "train_ur10_demo_models", "run_ur10_demo"]


def ur10_spec() -> RobotSpec:
    """The UR10 read from its file (base link_0), home UR10_WORKSPACE_CENTER, with the
    hand-written spec's gains and friction (the drive the file gives is already its own)."""
    return robot_from_file(ur10_urdf(), base_link="link_0", home=UR10_WORKSPACE_CENTER, kp=UR10_SPEC.kp,
                           ki=UR10_SPEC.ki, kd=UR10_SPEC.kd, friction=UR10_SPEC.friction)


def ur10_demo_robot(config: RobotDemoConfig) -> DemoRobot:
    """The UR10 as the demo sees it under `config`."""
    return robot_for_demo(ur10_spec(), config)


def train_ur10_demo_models(config: RobotDemoConfig, cache_dir: Path | None = None) -> RobotDemoModels:
    """`train_robot_demo_models` on the UR10."""
    return train_robot_demo_models(ur10_demo_robot(config), config, cache_dir)


def make_ur10_demo_diagram(config: RobotDemoConfig, models: RobotDemoModels,
                           meshcat: Meshcat | None = None) -> RobotDemo:
    """`make_robot_demo_diagram` on the UR10."""
    return make_robot_demo_diagram(ur10_demo_robot(config), config, models, meshcat)


def run_ur10_demo(config: RobotDemoConfig, out: Path, meshcat: bool = True) -> dict:
    """`run_robot_demo` on the UR10."""
    return run_robot_demo(ur10_demo_robot(config), config, out, meshcat)
