"""The collision scenarios of thesis §4.6 on the simulated UR10 (drives, friction, PID).

- Collision-free data: reaching random points of a hemisphere with a rest of random
  length at each (`reaching_with_rests`), and the 30 cm circle at 30 mm/s followed by a
  rest (`circle_then_rest`).
- Pushes: `Push` is a human-like force on one link, 0.5–1 s long with 50 ms rise and
  fall, fed to the plant's applied-spatial-force input as an
  `ExternallyAppliedSpatialForce` at known times (`simulate_with_pushes`); between
  pushes the simulator runs freely, during one the force is updated every log period.
- `joint1_pushes`: pushes on the forearm (at link_3's centre of mass), horizontal and
  tangent to the base axis, so they load joint 1 above all (the arm's plane is offset
  from the base axis, so joint 2 sees about a tenth); `random_link_pushes`: on random
  links at their centres of mass, the tangent direction tilted by a random angle.

The measured current is the drive's current plus Gaussian measurement noise (the loop
itself runs on the noiseless one). A CollisionMonitor runs on the recorded signals by
`robogp.diagrams.replay.replay_dataset`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, RigidBody
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import System

from robogp.diagrams.robot_diagram import RobotSpec, add_model_file, build_robot_diagram
from robogp.diagrams.simulation import _dataset, _set_initial_state
from robogp.diagrams.ur10 import UR10_TOOL_FRAME, UR10Config, make_ur10_diagram, ur10_circle
from robogp.models.checks import check_seed
from robogp.models.datasets import Dataset
from robogp.models.robots import UR10_Q_REF, ur10_urdf
from robogp.models.trajectories import JointTrajectory, QuinticWaypoints, SplineTrajectory, random_hemisphere_waypoints

PUSH_LINKS = ("link_2", "link_3", "link_4", "link_5", "link_6")


@dataclass(frozen=True)
class Push:
    """A push on `body` (a link name) at `point` p_BoBq_B (3,) [m] of it, from `start`
    for `duration` [s]: F(t) = F_peak h(t), h rising from 0 to 1 in `rise` [s] (a raised
    cosine, about 1.5 kN/s for 80 N in 50 ms, as a hand pushes), holding, and falling in
    `rise` at the end; peak_force F_peak (3,) [N] in the world."""

    start: float
    duration: float
    body: str
    peak_force: tuple[float, float, float]
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rise: float = 0.05

    @property
    def end(self) -> float:
        return self.start + self.duration

    def force(self, t: float) -> np.ndarray:
        """F_W (3,) [N] at time t [s]."""
        if not self.start <= t <= self.end:
            return np.zeros(3)
        edge = min(t - self.start, self.end - t, self.rise) / self.rise
        return np.asarray(self.peak_force) * 0.5 * (1.0 - np.cos(np.pi * edge))


def ur10_plant() -> MultibodyPlant:
    """The UR10 alone (no drives), for inverse kinematics and link positions."""
    plant = MultibodyPlant(0.0)
    add_model_file(plant, ur10_urdf(markers=True), "link_0")
    plant.Finalize()
    return plant


def reaching_with_rests(num_points: int, seed: int, *, rest_range: tuple[float, float] = (0.3, 2.0),
                        max_joint_speed: float = 1.0, wrist_range: float = 1.5) -> QuinticWaypoints:
    """Reaching `num_points` random hemisphere points from UR10_Q_REF, resting a random
    U[rest_range] [s] at each (a repeated way-point). Joint 6 does not move the flange,
    so position-only IK leaves it still: each way-point draws it from U[±wrist_range]
    [rad] about UR10_Q_REF, and segments are re-timed for that motion. Every joint angle
    is wrapped into (−π, π] about UR10_Q_REF (the same pose: the joints are revolute), as
    the IK can wander to the ±2π joint limits, whose constraint forces no current model
    knows."""
    check_seed(seed)
    plant = ur10_plant()
    reach = random_hemisphere_waypoints(plant, plant.GetFrameByName(UR10_TOOL_FRAME), UR10_Q_REF,
                                        num_points=num_points, max_joint_speed=max_joint_speed,
                                        seed=seed)
    rng = np.random.default_rng([seed, 7])
    waypoints = UR10_Q_REF + wrap_angle(reach.waypoints - UR10_Q_REF)   # same poses, off the ±2π limits
    waypoints[1:, 5] = UR10_Q_REF[5] + rng.uniform(-wrist_range, wrist_range, num_points)
    speed = 1.875 * np.abs(np.diff(reach.waypoints, axis=0)).max(axis=1) / reach.durations
    speed = np.where(speed > 1e-6, speed, 0.5 * max_joint_speed)       # peak speed [rad/s]
    moves = np.maximum(1.875 * np.abs(np.diff(waypoints, axis=0)).max(axis=1) / speed, reach.durations)
    rests = rng.uniform(*rest_range, num_points)
    points = np.repeat(waypoints[1:], 2, axis=0)
    durations = np.column_stack([moves, rests]).reshape(-1)
    return QuinticWaypoints(np.vstack([waypoints[:1], points]), durations)


def wrap_angle(angle: ArrayLike) -> np.ndarray:
    """`angle` [rad] wrapped into (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=np.float64), 2.0 * np.pi)


def circle_then_rest(config: UR10Config, revolutions: float = 1.0) -> SplineTrajectory:
    """The UR10's circle (`ur10_circle`) of `config` (radius, speed), `revolutions` turns;
    it holds its end at rest after."""
    return ur10_circle(ur10_plant(), config, revolutions)


def body_centre(plant: MultibodyPlant, body: str) -> tuple[float, float, float]:
    """p_BoBcm of `body` [m], where a push on it lands."""
    return tuple(float(v) for v in plant.GetBodyByName(body).default_com())


def tangent_direction(plant: MultibodyPlant, q: ArrayLike, body: str) -> np.ndarray:
    """The horizontal unit vector at `body`'s centre of mass tangent to circles about the
    base z axis."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    p = plant.CalcPointsPositions(context, plant.GetFrameByName(body), body_centre(plant, body),
                                  plant.world_frame())[:, 0]
    tangent = np.array([-p[1], p[0], 0.0])
    return tangent / max(np.linalg.norm(tangent), 1e-9)


def joint1_pushes(trajectory: JointTrajectory, starts: Iterable[float], seed: int,
                  force_range: tuple[float, float] = (40.0, 80.0),
                  duration_range: tuple[float, float] = (0.5, 1.0)) -> list[Push]:
    """Pushes on link_3's centre of mass, tangent to the base axis (mostly joint 1), of
    random sign, peak force U[force_range] [N] and duration U[duration_range] [s]."""
    rng = np.random.default_rng([check_seed(seed), 11])
    plant = ur10_plant()
    pushes = []
    for start in starts:
        q = trajectory.evaluate([start])[0][0]
        direction = rng.choice([-1.0, 1.0]) * tangent_direction(plant, q, "link_3")
        pushes.append(Push(float(start), float(rng.uniform(*duration_range)), "link_3",
                           tuple(rng.uniform(*force_range) * direction), body_centre(plant, "link_3")))
    return pushes


def random_link_pushes(trajectory: JointTrajectory, starts: Iterable[float], seed: int,
                       force_range: tuple[float, float] = (40.0, 80.0),
                       duration_range: tuple[float, float] = (0.5, 1.0), max_tilt: float = np.pi / 4) -> list[Push]:
    """Pushes on random links of PUSH_LINKS at their origins: the tangent direction of
    random sign tilted up or down by U[−max_tilt, max_tilt] [rad]."""
    rng = np.random.default_rng([check_seed(seed), 13])
    plant = ur10_plant()
    pushes = []
    for start in starts:
        body = str(rng.choice(PUSH_LINKS))
        q = trajectory.evaluate([start])[0][0]
        tilt = rng.uniform(-max_tilt, max_tilt)
        direction = rng.choice([-1.0, 1.0]) * np.cos(tilt) * tangent_direction(plant, q, body)
        direction[2] = np.sin(tilt)
        pushes.append(Push(float(start), float(rng.uniform(*duration_range)), body,
                           tuple(rng.uniform(*force_range) * direction), body_centre(plant, body)))
    return pushes


def push_joint_torques(trajectory: JointTrajectory, pushes: list[Push]) -> np.ndarray:
    """Jᵀ F_peak of each push at the configuration where it starts (P, n) [N·m]."""
    plant = ur10_plant()
    context = plant.CreateDefaultContext()
    torques = []
    for push in pushes:
        plant.SetPositions(context, trajectory.evaluate([push.start])[0][0])
        J = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, plant.GetFrameByName(push.body), np.asarray(push.point),
            plant.world_frame(), plant.world_frame())
        torques.append(J.T @ np.asarray(push.peak_force))
    return np.array(torques).reshape(len(pushes), plant.num_velocities())


def scenario_config(seed: int = 0) -> UR10Config:
    """The UR10 of chapter 4: drives, friction, the default PID (integral action on)."""
    return UR10Config(friction=True, seed=check_seed(seed))


def simulate_with_pushes(trajectory: JointTrajectory, pushes: list[Push], duration: float, *,
                         config: UR10Config | None = None, current_noise_std: float = 0.0,
                         seed: int = 0, feedforward: System | None = None, hold: float = 0.0,
                         robot: RobotSpec | None = None) -> tuple[Dataset, float]:
    """Simulates the UR10 (or `robot`, whose config `config` then is) on `trajectory` for
    `duration` [s] with `pushes`; returns the logged Dataset (measured current = drive
    current + N(0, current_noise_std²) [A]) and the wall time of the simulation [s].
    feedforward: a torque block added to the controller's (see `make_ur10_diagram`).
    hold [s]: first the arm holds the trajectory's first point for about that long (a whole number of log periods), not
    logged — the controller starts from zero current, and its integral takes about a
    second to carry the arm — and the data's time starts at 0 when the trajectory does."""
    config = replace(config or scenario_config(seed), duration=duration)
    skip = int(round(hold / config.log_period))
    hold = skip * config.log_period
    total = replace(config, duration=duration + hold)
    shifted = [replace(p, start=p.start + hold) for p in pushes]
    if robot is None:
        diagram, plant, handles = make_ur10_diagram(total, trajectory=HeldStart(trajectory, hold),
                                                    feedforward=feedforward)
    else:
        diagram, plant, handles = build_robot_diagram(robot, total, None, HeldStart(trajectory, hold), feedforward)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    _set_initial_state(plant, handles, context)
    ResetIntegratorFromFlags(simulator, "explicit_euler", plant.time_step())
    start = time.perf_counter()
    advance_with_pushes(simulator, plant, shifted, duration + hold, config.log_period)
    wall = time.perf_counter() - start
    metadata = {"config": asdict(config), "pushes": [asdict(p) for p in pushes],
                "current_noise_std": current_noise_std, "seed": seed, "hold_s": hold}
    data = _dataset(plant, handles, context, duration + hold, metadata)
    data = _from_sample(data, skip, config.log_period)
    noise = np.random.default_rng([check_seed(seed), 3]).standard_normal(data.motor_current.shape)
    return replace(data, motor_current=data.motor_current + current_noise_std * noise), wall


@dataclass(frozen=True)
class HeldStart:
    """`trajectory` delayed by `hold` [s], at rest at its first point before."""

    trajectory: object
    hold: float

    @property
    def num_joints(self) -> int:
        return self.trajectory.num_joints

    @property
    def duration(self) -> float:
        return self.trajectory.duration + self.hold

    def evaluate(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇, q̈ (T, n) at `times` (T,) [s]."""
        times = np.asarray(times, dtype=np.float64)
        q, qd, qdd = self.trajectory.evaluate(np.maximum(times - self.hold, 0.0))
        before = (times < self.hold)[:, None]
        return q, np.where(before, 0.0, qd), np.where(before, 0.0, qdd)


def _from_sample(data: Dataset, first: int, period: float) -> Dataset:
    """The samples of `data` from index `first` on, their time k·period from 0 (exactly the
    update times of blocks of that period, for a replay)."""
    if first == 0:
        return data
    fields = {name: getattr(data, name)[first:] for name in
              ("q", "qd", "qdd", "tau", "motor_current", "commanded_current", "position_error",
               "velocity_error", "friction_torque")}
    return Dataset(time=period * np.arange(data.num_samples - first), **fields, metadata=data.metadata)


def advance_with_pushes(simulator: Simulator, plant: MultibodyPlant, pushes: list[Push],
                        until: float, step: float) -> None:
    """Advances `simulator` to time `until` [s] with the `pushes` that start before it on
    `plant`'s applied-spatial-force input, the force updated every `step` [s] during a
    push (held at its mid-step value) and no force otherwise."""
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    port = plant.get_applied_spatial_force_input_port()
    port.FixValue(plant_context, [])
    for push in sorted(pushes, key=lambda p: p.start):
        if push.start >= until:
            break
        simulator.AdvanceTo(push.start)
        body = plant.GetBodyByName(push.body)
        for t in np.arange(push.start, min(push.end, until), step):
            port.FixValue(plant_context, [_spatial_force(body, push.point, push.force(t + 0.5 * step))])
            simulator.AdvanceTo(min(t + step, until))
        port.FixValue(plant_context, [])
    simulator.AdvanceTo(until)


def _spatial_force(body: RigidBody, point: ArrayLike, force: np.ndarray) -> ExternallyAppliedSpatialForce:
    applied = ExternallyAppliedSpatialForce()
    applied.body_index = body.index()
    applied.p_BoBq_B = np.asarray(point, dtype=np.float64)
    applied.F_Bq_W = SpatialForce(np.zeros(3), force)
    return applied
