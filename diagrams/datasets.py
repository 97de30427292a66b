"""Dataset generation: simulate a robot's closed loop, then write the npz of `models.datasets`."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from robogp.diagrams.robot_diagram import RobotDiagramConfig, RobotSpec
from robogp.diagrams.robots import make_robot_diagram, robot_config, robot_name
from robogp.diagrams.simulation import simulate
from robogp.models.checks import check_seed
from robogp.models.datasets import Dataset, write_dataset
from robogp.models.trajectories import JointTrajectory


def generate_dataset(robot: str | RobotSpec, duration: float, seed: int, *,
                     config: RobotDiagramConfig | None = None, path: Path | None = None,
                     torque_noise_std: float = 0.0, current_noise_std: float = 0.0,
                     trajectory: JointTrajectory | None = None) -> Dataset:
    """Simulates `robot` (a name or a RobotSpec) for `duration` [s] on the trajectory drawn from `seed`.

    config: the robot's config (default: its defaults); its seed and duration are replaced
    by the arguments; `trajectory` (joint positions [rad] with `evaluate` and `num_joints`)
    replaces the one the config draws from the seed. Gaussian noise of torque_noise_std
    [N·m] on tau and current_noise_std [A] on the motor current is added after the
    simulation (σ = 0.01 N·m in §3.4), from its own stream of the same seed. With `path`,
    also writes the dataset there (npz). One sample every config.log_period, t < duration.
    """
    seed = check_seed(seed)
    if not duration >= 0:
        raise ValueError(f"duration: expected ≥ 0 s, got {duration}")
    if not (torque_noise_std >= 0 and current_noise_std >= 0):
        raise ValueError(f"noise: expected standard deviations ≥ 0, got "
                         f"{torque_noise_std} N·m and {current_noise_std} A")
    config = replace(config or robot_config(robot), seed=seed, duration=duration)
    diagram, plant, handles = make_robot_diagram(robot, config, trajectory=trajectory)
    metadata = {
        "robot": robot_name(robot), "seed": seed, "duration": duration, "config": asdict(config),
        "drive": asdict(handles.drive),
        "friction": None if handles.friction is None else asdict(handles.friction.params),
        "torque_noise_std": torque_noise_std, "current_noise_std": current_noise_std,
    }
    dataset = simulate(diagram, plant, handles, duration, metadata=metadata)
    rng = np.random.default_rng([seed, 1])
    dataset = replace(
        dataset,
        tau=dataset.tau + torque_noise_std * rng.standard_normal(dataset.tau.shape),
        motor_current=dataset.motor_current
        + current_noise_std * rng.standard_normal(dataset.motor_current.shape))
    if path is not None:
        write_dataset(path, dataset)
    return dataset
