"""The UR10 under PD feedback plus a learned feed-forward torque, and the tracking
comparison of chapter 3: PD alone, PD + each learned model, and Drake's
InverseDynamicsController on the true plant.

```
trajectory source ─ desired state, acceleration ─┬─ PD (PidController, ki = 0) ─┐
                                                 └─ GPInverseDynamicsFeedforward ┴─ + ─ drive ─ plant
```
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram

from robogp.diagrams.robot_diagram import RobotHandles
from robogp.diagrams.simulation import simulate
from robogp.diagrams.ur10 import UR10Config, make_ur10_diagram
from robogp.models.datasets import Dataset
from robogp.models.drives import UR10_DRIVE
from robogp.models.dynamics import InverseDynamicsEstimator
from robogp.models.trajectories import JointTrajectory
from robogp.systems.gp_inverse_dynamics_feedforward import GPInverseDynamicsFeedforward


@dataclass
class TrackingConfig:
    """One tracking comparison on the UR10.

    control_period: of the feed-forward block [s] (exact in binary); duration: of each
    run [s]; friction: the JointFriction block in the plant; seed: of the reference
    trajectory (the UR10Config sinusoids); id_kp [1/s²], id_kd [1/s]: the
    InverseDynamicsController's gains on the acceleration.
    """

    control_period: float = 1.0 / 512
    duration: float = 5.0
    friction: bool = True
    seed: int = 0
    id_kp: float = 400.0
    id_kd: float = 40.0


def make_ur10_feedforward_diagram(model: InverseDynamicsEstimator, config: UR10Config | None = None,
                                  meshcat: Meshcat | None = None, *, control_period: float = 1.0 / 512,
                                  trajectory: JointTrajectory | None = None
                                  ) -> tuple[Diagram, MultibodyPlant, RobotHandles]:
    """The UR10 under PD (config's kp, kd; ki forced to 0) plus `model`'s feed-forward
    torque every `control_period` [s]. Returns (diagram, plant, handles) as
    `make_ur10_diagram`; ``handles.feedforward`` is the block."""
    config = replace(config or UR10Config(), controller="pid", ki=[0.0] * 6)
    block = GPInverseDynamicsFeedforward(model, control_period)
    return make_ur10_diagram(config, meshcat, trajectory=trajectory, feedforward=block)


def motor_torque(dataset: Dataset) -> np.ndarray:
    """K_eq i [N·m] (T, 6): what the controller must command, rotor inertia, motor damping
    and friction included — the target a feed-forward model learns."""
    return UR10_DRIVE.current_to_torque * dataset.motor_current


def tracking_rmse(dataset: Dataset) -> float:
    """Root mean square of the position error over samples and joints [rad]."""
    return float(np.sqrt(np.mean(dataset.position_error ** 2)))


def compare_tracking(models: dict[str, InverseDynamicsEstimator],
                     config: TrackingConfig | None = None) -> dict[str, dict[str, float]]:
    """Tracks the same reference with "pd", "<name>_pd" for every model and "true_id";
    returns per run the RMSE and largest position error [rad] and the real-time factor."""
    config = config or TrackingConfig()
    base = UR10Config(seed=config.seed, duration=config.duration, friction=config.friction)
    runs = {"pd": lambda: make_ur10_diagram(replace(base, ki=[0.0] * 6))}
    for name, model in models.items():
        runs[f"{name}_pd"] = lambda model=model: make_ur10_feedforward_diagram(
            model, base, control_period=config.control_period)
    runs["true_id"] = lambda: make_ur10_diagram(replace(
        base, controller="inverse_dynamics", kp=[config.id_kp] * 6, ki=[0.0] * 6, kd=[config.id_kd] * 6))
    return {name: _track(build, config.duration) for name, build in runs.items()}


def _track(build: Callable[[], tuple[Diagram, MultibodyPlant, RobotHandles]], duration: float) -> dict[str, float]:
    diagram, plant, handles = build()
    start = time.perf_counter()
    data = simulate(diagram, plant, handles, duration)
    wall = time.perf_counter() - start
    return {"rmse_rad": tracking_rmse(data), "max_error_rad": float(np.abs(data.position_error).max()),
            "wall_s": wall, "realtime_factor": duration / wall}
