"""Training the UR10 demo's models, or loading them from a cache (see `robogp.diagrams.demo_ur10`).

The feed-forward (GIP with its friction option) learns K_eq i [N·m] from PD motion on
sinusoids about the way-point region and on filtered random way-points of it: on the
sinusoids alone (independent joints, never at rest) it extrapolated badly to the demo's
way-points, where all joints start, accelerate and stop together (joint 6: 5 N·m RMS
error on a torque of 3 N·m RMS, worse than no feed-forward; with the way-points 1 N·m).
The monitor's FC current model learns from the same robot under GIP + PD on
collision-free way-points with rests, the references passed through the demo's filter. Everything is trained by marginal likelihood (L-BFGS-B).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from robogp.diagrams.collision_scenario import simulate_with_pushes
from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.demo_ur10_config import UR10DemoConfig, filtered_trajectory, joint_control_config
from robogp.diagrams.inverse_dynamics_loop import motor_torque
from robogp.diagrams.kinematics_camera import UR10_WORKSPACE_CENTER
from robogp.models.collision import (FCCurrentEstimator, MonitorSignals, StepPredictor, Thresholds,
                                     fixed_thresholds, load_current_estimator, variance_thresholds)
from robogp.models.arrays import even_subset
from robogp.models.dynamics import GIPInverseDynamics, RigidBodyRegressor, load_gp_estimator
from robogp.models.kinematics.waypoints import random_waypoints, waypoint_trajectory
from robogp.models.robots import ur10_urdf_text
from robogp.models.trajectories import QuinticWaypoints, random_sinusoids
from robogp.systems.gp_inverse_dynamics_feedforward import GPInverseDynamicsFeedforward

@dataclass
class UR10DemoModels:
    """The learned parts: the GIP feed-forward (K_eq i [N·m]), the FC current model and
    its thresholds σ_CD (6) [A]; train_s: wall time of each training step [s]; loaded:
    read from a cache instead of trained."""

    feedforward: GIPInverseDynamics
    current_model: FCCurrentEstimator
    thresholds: Thresholds
    train_s: dict[str, float]
    loaded: bool = False


def train_ur10_demo_models(config: UR10DemoConfig, cache_dir: Path | None = None) -> UR10DemoModels:
    """Trains the feed-forward and the monitor's model (module docstring) by marginal
    likelihood; with `cache_dir`, loads them from there when they were saved with the
    same config, else trains and saves them there."""
    torch.set_num_threads(1)
    cached = _load_models(config, cache_dir)
    if cached is not None:
        return cached
    clock = {}
    start = time.perf_counter()
    q, qd, qdd, tau = dynamics_training_data(config)
    clock["dynamics_data_s"] = time.perf_counter() - start
    start = time.perf_counter()
    rows = even_subset(len(q), config.dynamics_samples)
    gip = GIPInverseDynamics(["revolute"] * 6, friction=True, max_iter=config.gp_max_iter,
                             train_samples=config.gp_train_samples, seed=config.seed)
    gip.fit(q[rows], qd[rows], qdd[rows], tau[rows])
    clock["gip_fit_s"] = time.perf_counter() - start
    start = time.perf_counter()
    reaching = filtered_trajectory(waypoints_with_rests(config, config.seed + 200), config)
    block = GPInverseDynamicsFeedforward(gip, config.control_period)
    monitor_data, _ = simulate_with_pushes(reaching, [], reaching.duration, config=joint_control_config(config),
                                           current_noise_std=config.current_noise_std, seed=config.seed + 200,
                                           feedforward=block)
    clock["monitor_data_s"] = time.perf_counter() - start
    start = time.perf_counter()
    current_model, thresholds = _fit_monitor(config, monitor_data)
    clock["monitor_fit_s"] = time.perf_counter() - start
    models = UR10DemoModels(gip, current_model, thresholds, clock)
    if cache_dir is not None:
        _save_models(models, config, Path(cache_dir))
    return models


def dynamics_training_data(config: UR10DemoConfig) -> tuple[np.ndarray, ...]:
    """The feed-forward's data (module docstring): q, q̇, q̈ [rad, rad/s, rad/s²] and
    K_eq i [N·m] (T, 6) of dynamics_seconds of PD motion on sinusoids followed by PD
    motion through config.dynamics_waypoints random way-points of the region passed
    through the demo's reference filter (other seeds than the demo's way-points)."""
    kin, control = config.kinematics, joint_control_config(config)
    sinusoids = random_sinusoids(UR10_WORKSPACE_CENTER, config.position_std, 20,
                                 config.max_angular_velocity, config.seed + 100)
    on_sinusoids = generate_dataset("ur10", config.dynamics_seconds, config.seed + 100, config=control,
                                    current_noise_std=config.current_noise_std, trajectory=sinusoids)
    points = random_waypoints(UR10_WORKSPACE_CENTER, kin.waypoint_span, config.dynamics_waypoints, config.seed + 300)
    reference = filtered_trajectory(waypoint_trajectory(points, max_joint_speed=kin.max_joint_speed), config)
    on_waypoints, _ = simulate_with_pushes(reference, [], reference.duration, config=control,
                                           current_noise_std=config.current_noise_std, seed=config.seed + 300)
    runs = (on_sinusoids, on_waypoints)
    return (*(np.concatenate([getattr(run, name) for run in runs]) for name in ("q", "qd", "qdd")),
            np.concatenate([motor_torque(run) for run in runs]))


def waypoints_with_rests(config: UR10DemoConfig, seed: int) -> QuinticWaypoints:
    """config.monitor_waypoints random way-points of the region (as the demo's), each held
    for a rest of U[rest_range] [s] (a repeated way-point)."""
    kin = config.kinematics
    points = random_waypoints(UR10_WORKSPACE_CENTER, kin.waypoint_span, config.monitor_waypoints, seed)
    moves = waypoint_trajectory(points, max_joint_speed=kin.max_joint_speed).durations
    rests = np.random.default_rng([seed, 5]).uniform(*config.rest_range, moves.size)
    held = np.insert(points, np.arange(1, len(points)), points[1:], axis=0)   # p0 p1 p1 p2 p2 … pK pK
    return QuinticWaypoints(held, np.column_stack([moves, rests]).reshape(-1))


def _fit_monitor(config: UR10DemoConfig, data) -> tuple[FCCurrentEstimator, Thresholds]:
    """FC on the first 70 % of `data`; its thresholds (config.threshold_mode) from its
    largest errors on the rest × margin."""
    cut = int(0.7 * data.num_samples)
    signals = MonitorSignals.from_dataset(data)
    rows = even_subset(cut, config.monitor_samples)
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    model = FCCurrentEstimator(regressor, sigma_v=config.sigma_v, max_iter=config.monitor_max_iter,
                               train_samples=config.monitor_train_samples, seed=config.seed)
    model.fit(signals.rows(rows), data.motor_current[rows])
    rest = np.arange(cut, data.num_samples)
    step = StepPredictor(model, with_variance=config.threshold_mode == "variance")
    estimate = step.mean(signals.rows(rest))
    if config.threshold_mode == "fixed":
        rule = fixed_thresholds(data.motor_current[rest], estimate)
    else:
        rule = variance_thresholds(data.motor_current[rest], estimate, step.variance(signals.rows(rest)),
                                   model.noise_std_)
    return model, replace(rule, values=config.threshold_margin * rule.values)


def _save_models(models: UR10DemoModels, config: UR10DemoConfig, directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    models.feedforward.save(directory / "feedforward")
    models.current_model.save(directory / "current_model")
    rule = models.thresholds
    thresholds = {"mode": rule.mode, "values": rule.values.tolist(),
                  "noise_var": None if rule.noise_var is None else rule.noise_var.tolist()}
    meta = {"config": asdict(config), "thresholds": thresholds, "train_s": models.train_s}
    (directory / "models.json").write_text(json.dumps(meta, indent=1))


def _load_models(config: UR10DemoConfig, directory: Path | None) -> UR10DemoModels | None:
    """The models saved in `directory` with this very config, or None."""
    if directory is None or not (Path(directory) / "models.json").exists():
        return None
    meta = json.loads((Path(directory) / "models.json").read_text())
    if meta["config"] != json.loads(json.dumps(asdict(config))):
        return None
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    return UR10DemoModels(load_gp_estimator(Path(directory) / "feedforward"),
                          load_current_estimator(Path(directory) / "current_model", regressor),
                          Thresholds(**meta["thresholds"]), meta["train_s"], loaded=True)
