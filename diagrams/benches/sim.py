"""``robogp bench sim``: simulation speed of the robot diagrams.

Headline: ``ur10_realtime_factor`` — simulated over wall seconds of a 10 s UR10 run under
PD control (PidController with ki = 0) with a 1 ms plant step and the drive model
(goal ≥ 5 on 2 cores); ``scara_dataset_2000_s`` — wall seconds to build, simulate and
collect the 2000-sample SCARA dataset of §3.4 (200 sinusoids a joint, 10 ms samples,
σ = 0.01 N·m torque noise). Each timing is the median of 3 runs; --quick runs once, with a
2 s UR10 horizon.
"""

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config
from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.robot_diagram import RobotDiagramConfig
from robogp.diagrams.robots import make_robot_diagram, robot_config
from robogp.diagrams.simulation import simulate


@dataclass
class SimBenchConfig:
    """ur10_seconds: simulated horizon of each UR10 run [s]; scara_samples: size of the
    SCARA dataset; repeats: timings whose median is reported; seed: of the references."""

    ur10_seconds: float = 10.0
    scara_samples: int = 2000
    repeats: int = 3
    seed: int = 0


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("sim", SimBenchConfig, options)
    ur10_seconds, scara_samples, repeats, seed = cfg.ur10_seconds, cfg.scara_samples, cfg.repeats, cfg.seed
    ur10_runs = {
        "pd": dict(ki=[0.0] * 6),
        "pd_friction": dict(ki=[0.0] * 6, friction=True),
        "inverse_dynamics": dict(controller="inverse_dynamics", kp=[400.0] * 6,
                                 ki=[0.0] * 6, kd=[40.0] * 6),
    }
    metrics = {}
    for name, overrides in ur10_runs.items():
        config = robot_config("ur10", seed=seed, duration=ur10_seconds, **overrides)
        metrics[f"ur10_{name}"] = _time_simulation("ur10", config, ur10_seconds, repeats)
    scara_config = robot_config("scara", seed=seed)
    scara_seconds = scara_samples * scara_config.log_period
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        data = generate_dataset("scara", scara_seconds, seed, config=scara_config,
                                torque_noise_std=0.01)
        walls.append(time.perf_counter() - start)
    metrics["scara_dataset"] = {"samples": data.num_samples, "wall_s": _median(walls),
                                "wall_s_runs": walls}
    headline = {
        "ur10_realtime_factor": metrics["ur10_pd"]["realtime_factor"],
        "scara_dataset_2000_s": metrics["scara_dataset"]["wall_s"],
        "ur10_realtime_factor_friction": metrics["ur10_pd_friction"]["realtime_factor"],
        "ur10_realtime_factor_inverse_dynamics":
            metrics["ur10_inverse_dynamics"]["realtime_factor"],
        "ur10_pd_rms_position_error_rad": metrics["ur10_pd"]["rms_position_error_rad"],
    }
    metrics["runs"] = {"ur10": ur10_runs, "scara": scara_config}
    return BenchReport(headline=headline, metrics=metrics, config=cfg)


def _time_simulation(robot: str, config: RobotDiagramConfig, seconds: float, repeats: int) -> dict:
    """Median wall time of `simulate` alone (the diagram is built outside the clock)."""
    walls, build = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        diagram, plant, handles = make_robot_diagram(robot, config)
        middle = time.perf_counter()
        data = simulate(diagram, plant, handles, seconds)
        walls.append(time.perf_counter() - middle)
        build.append(middle - start)
    wall = _median(walls)
    return {"simulated_s": seconds, "wall_s": wall, "wall_s_runs": walls,
            "build_s": _median(build), "realtime_factor": seconds / wall,
            "rms_position_error_rad": float(np.sqrt(np.mean(data.position_error**2))),
            "max_abs_position_error_rad": float(np.abs(data.position_error).max())}


def _median(values: Sequence[float]) -> float:
    return float(np.median(values))
