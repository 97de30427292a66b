"""Excitation trajectories in joint space: q(t), q̇(t), q̈(t) of n joints.

Every trajectory has `num_joints`, `duration` [s] (inf when it never ends) and
`evaluate(times) -> (q, qd, qdd)`, each of shape (T, n) [rad, rad/s, rad/s²; m for a
prismatic joint]; after `duration` it holds its last position at rest.

- `random_sinusoids`: each joint a sum of N sinusoids of random amplitude, angular
  velocity and phase (§2.6.1, §3.4: 200 sinusoids with ω in [−2, 2] rad/s); analytic
  derivatives; `within_limits` scales a joint's amplitudes down to keep it inside its
  limits over a duration.
- `random_hemisphere_waypoints`: reaching random points of a hemisphere (§4.6): the points
  are mapped to joint way-points by position-only inverse kinematics, then joined by
  rest-to-rest quintic segments in joint space at a random fraction of a speed limit.
- `cartesian_circle`: the end-effector point on a circle (radius 0.3 m at 30 mm/s in
  §3.4, §4.6), by inverse kinematics at regular samples and a cubic spline through them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable
from scipy.interpolate import CubicSpline

from robogp.models.checks import check_seed


class JointTrajectory(Protocol):
    """What a diagram follows (the module docstring): `SumOfSinusoids`, `QuinticWaypoints`,
    `SplineTrajectory`, or any object with these members."""

    @property
    def num_joints(self) -> int: ...

    @property
    def duration(self) -> float: ...

    def evaluate(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class SumOfSinusoids:
    """q_j(t) = offset_j + Σ_k a_jk sin(ω_jk t + φ_jk); arrays (n,) and (n, N) [rad, rad/s]."""

    offset: np.ndarray
    amplitudes: np.ndarray
    angular_velocities: np.ndarray
    phases: np.ndarray

    def __post_init__(self) -> None:
        offset = np.asarray(self.offset, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "offset", offset)
        for name in ("amplitudes", "angular_velocities", "phases"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.ndim != 2 or value.shape[0] != offset.size:
                raise ValueError(f"SumOfSinusoids.{name}: expected shape ({offset.size}, N) "
                                 f"to match the offset's {offset.size} joints, got {value.shape}")
            object.__setattr__(self, name, value)

    @property
    def num_joints(self) -> int:
        return self.offset.size

    @property
    def duration(self) -> float:
        return np.inf

    def evaluate(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = _times(times)[:, None, None]
        angle = self.angular_velocities * t + self.phases                     # (T, n, N)
        a, w = self.amplitudes, self.angular_velocities
        q = self.offset + (a * np.sin(angle)).sum(axis=-1)
        qd = (a * w * np.cos(angle)).sum(axis=-1)
        qdd = -(a * w**2 * np.sin(angle)).sum(axis=-1)
        return q, qd, qdd


def random_sinusoids(offset: ArrayLike, position_std: ArrayLike, num_sinusoids: int = 200,
                     max_angular_velocity: float = 2.0, seed: int = 0) -> SumOfSinusoids:
    """Sum of `num_sinusoids` sinusoids a joint, ω ~ U[−ω_max, ω_max] rad/s, φ ~ U[0, 2π).

    offset (n,) [rad]: the mean position; position_std (scalar or (n,)) [rad]: the
    amplitudes a ~ U[0, 1] are scaled so that the time standard deviation, √(Σ a²/2),
    equals it.
    """
    rng = np.random.default_rng(check_seed(seed))
    offset = np.asarray(offset, dtype=np.float64).reshape(-1)
    std = np.broadcast_to(np.asarray(position_std, dtype=np.float64), offset.shape)
    if num_sinusoids < 1 or not max_angular_velocity > 0 or (std < 0).any():
        raise ValueError(f"random_sinusoids: expected num_sinusoids ≥ 1, "
                         f"max_angular_velocity > 0, position_std ≥ 0; got {num_sinusoids}, "
                         f"{max_angular_velocity}, {position_std}")
    shape = (offset.size, num_sinusoids)
    amplitudes = rng.uniform(0.0, 1.0, shape)
    amplitudes *= (std / np.sqrt(0.5 * (amplitudes**2).sum(axis=1)))[:, None]
    angular_velocities = rng.uniform(-max_angular_velocity, max_angular_velocity, shape)
    phases = rng.uniform(0.0, 2.0 * np.pi, shape)
    return SumOfSinusoids(offset, amplitudes, angular_velocities, phases)


def within_limits(trajectory: SumOfSinusoids, lower: ArrayLike, upper: ArrayLike, duration: float, period: float,
                  margin: float = 0.05, velocity_limits: ArrayLike | None = None) -> SumOfSinusoids:
    """`trajectory` with each joint's amplitudes scaled down, where needed, so that on
    [0, duration] (sampled every `period` [s]) it stays `margin` of the joint's range
    inside its finite limits (n,) [rad or m]: a reference that reaches a limit would
    record the limit's force, which no rigid-body model has (a 200-sinusoid sum peaks near
    4 σ of its standard deviation). With velocity_limits (n,) [rad/s or m/s], also so that
    its speed stays below (1 − margin) of each finite limit."""
    times = np.arange(0.0, duration + period, period)
    q, qd, _ = trajectory.evaluate(times)
    q = q - trajectory.offset
    finite = np.isfinite(lower) & np.isfinite(upper)
    span = np.where(finite, upper - lower, 0.0)
    room = np.minimum(upper - trajectory.offset, trajectory.offset - lower) - margin * span
    peak = np.abs(q).max(axis=0, initial=0.0)
    scale = np.where(finite & (peak > room), room / np.maximum(peak, 1e-300), 1.0)
    if velocity_limits is not None:
        speed_room = (1.0 - margin) * np.asarray(velocity_limits, dtype=np.float64)
        speed = np.abs(qd).max(axis=0, initial=0.0)
        scale = np.minimum(scale, np.where(np.isfinite(speed_room) & (speed > speed_room),
                                           speed_room / np.maximum(speed, 1e-300), 1.0))
    return replace(trajectory, amplitudes=trajectory.amplitudes * scale[:, None])


@dataclass(frozen=True)
class QuinticWaypoints:
    """Rest-to-rest quintic segments through way-points (K, n) [rad] in `durations` (K−1,) [s]."""

    waypoints: np.ndarray
    durations: np.ndarray

    def __post_init__(self) -> None:
        waypoints = np.asarray(self.waypoints, dtype=np.float64)
        durations = np.asarray(self.durations, dtype=np.float64).reshape(-1)
        if waypoints.ndim != 2 or durations.shape != (waypoints.shape[0] - 1,):
            raise ValueError(f"QuinticWaypoints: expected waypoints (K, n) and K − 1 durations, "
                             f"got shapes {waypoints.shape} and {durations.shape}")
        if not (durations > 0).all():
            raise ValueError(f"QuinticWaypoints.durations: expected > 0 s, got {durations}")
        object.__setattr__(self, "waypoints", waypoints)
        object.__setattr__(self, "durations", durations)

    @property
    def num_joints(self) -> int:
        return self.waypoints.shape[1]

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    def evaluate(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(_times(times), 0.0, self.duration)
        starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, self.durations.size - 1)
        T = self.durations[k][:, None]
        s = ((t - starts[k])[:, None]) / T
        delta = self.waypoints[k + 1] - self.waypoints[k]
        q = self.waypoints[k] + delta * (10 * s**3 - 15 * s**4 + 6 * s**5)
        qd = delta * (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        qdd = delta * (60 * s - 180 * s**2 + 120 * s**3) / T**2
        return q, qd, qdd


@dataclass(frozen=True)
class SplineTrajectory:
    """Cubic spline through joint samples q (T, n) [rad] at `times` (T,) [s], from t = 0."""

    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64)
        positions = np.asarray(self.positions, dtype=np.float64)
        if times.ndim != 1 or positions.ndim != 2 or positions.shape[0] != times.size:
            raise ValueError(f"SplineTrajectory: expected times (T,) and positions (T, n), "
                             f"got shapes {times.shape} and {positions.shape}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "_spline", CubicSpline(times, positions, axis=0))

    @property
    def num_joints(self) -> int:
        return self.positions.shape[1]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def evaluate(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = _times(times)
        moving = (t <= self.duration)[:, None]
        t = np.clip(t, 0.0, self.duration)
        spline = self._spline
        return spline(t), moving * spline(t, 1), moving * spline(t, 2)


def position_ik(plant: MultibodyPlant, frame: Frame, targets: ArrayLike, q_start: ArrayLike, *,
                damping: float = 1e-2, posture_gain: float = 0.1, iterations: int = 200,
                tolerance: float = 1e-7, restarts: int = 20, reached: float = 1e-5) -> np.ndarray:
    """Joint positions (K, n) that put the origin of `frame` at each target p_WF (K, 3) [m].

    Damped least squares on the translational Jacobian, continued from one target to the
    next (so neighbouring targets give neighbouring solutions), with a null-space pull
    towards `q_start` and the plant's joint limits enforced. Where the continued solve
    ends farther than `reached` [m] from its target (stuck at a joint limit or a
    singularity), it is solved again from q_start and from `restarts` random
    configurations within ±π of it (seeded by the target's index; a joint that does not
    move the point at q_start, such as a wrist about its own axis, keeps its value), and
    the solution nearest the previous one (largest joint step) among those that reach it
    is kept. An
    unreachable target gives the nearest point any of them finds.
    """
    targets = np.atleast_2d(np.asarray(targets, dtype=np.float64))
    q_nominal = np.asarray(q_start, dtype=np.float64)
    n = plant.num_positions()
    if targets.shape[1] != 3 or q_nominal.shape != (n,):
        raise ValueError(f"position_ik: expected targets (K, 3) and q_start ({n},), "
                         f"got {targets.shape} and {q_nominal.shape}")
    solve = _DampedLeastSquares(plant, frame, q_nominal, damping, posture_gain, iterations, tolerance)
    q = q_nominal.copy()
    solutions = np.empty((targets.shape[0], n))
    for index, target in enumerate(targets):
        solution, error = solve(target, q)
        if error > reached:
            shifts = np.random.default_rng([index, 5]).uniform(-np.pi, np.pi, (restarts, n))
            shifts[:, solve.free] = 0.0
            starts = [q_nominal] * (index > 0) + list(np.clip(q_nominal + shifts, solve.lower, solve.upper))
            tries = [solve(target, start) for start in starts] + [(solution, error)]
            good = [t for t in tries if t[1] <= reached]
            solution = (min(good, key=lambda t: np.abs(t[0] - q).max()) if good
                        else min(tries, key=lambda t: t[1]))[0]
        q = solutions[index] = solution
    return solutions


@dataclass
class _DampedLeastSquares:
    """One position-IK solve of `position_ik` from a start q [rad]: (q, error [m])."""

    plant: MultibodyPlant
    frame: Frame
    q_nominal: np.ndarray
    damping: float
    posture_gain: float
    iterations: int
    tolerance: float

    def __post_init__(self) -> None:
        self.context = self.plant.CreateDefaultContext()
        self.lower = self.plant.GetPositionLowerLimits()
        self.upper = self.plant.GetPositionUpperLimits()
        self._position(self.q_nominal)
        self.free = np.abs(self._jacobian()).max(axis=0) < 1e-12   # joints that do not move the point

    def __call__(self, target: np.ndarray, q_start: np.ndarray) -> tuple[np.ndarray, float]:
        n = self.q_nominal.size
        q = np.asarray(q_start, dtype=np.float64)
        for _ in range(self.iterations):
            error = target - self._position(q)
            J = self._jacobian()
            J_pinv = J.T @ np.linalg.inv(J @ J.T + self.damping**2 * np.eye(3))
            null_space = np.eye(n) - np.linalg.pinv(J) @ J
            step = J_pinv @ error + null_space @ (self.posture_gain * (self.q_nominal - q))
            q = np.clip(q + step, self.lower, self.upper)
            if np.linalg.norm(error) < self.tolerance:
                break
        return q, float(np.linalg.norm(target - self._position(q)))

    def _position(self, q: np.ndarray) -> np.ndarray:
        self.plant.SetPositions(self.context, q)
        return self.plant.CalcPointsPositions(self.context, self.frame, np.zeros(3),
                                              self.plant.world_frame())[:, 0]

    def _jacobian(self) -> np.ndarray:
        """∂p/∂q (3, n) of the frame's origin at the context's q (set by `_position`)."""
        world = self.plant.world_frame()
        return self.plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kQDot, self.frame, np.zeros(3), world, world)


def random_hemisphere_waypoints(plant: MultibodyPlant, frame: Frame, q_start: ArrayLike, *,
                                num_points: int = 200, center: ArrayLike = (0.0, 0.0, 0.0),
                                radius_range: tuple[float, float] = (0.5, 1.1), max_joint_speed: float = 1.0,
                                seed: int = 0) -> QuinticWaypoints:
    """Reaching `num_points` random points of the upper half-shell around `center` [m].

    Points uniform in volume between radius_range [m], z ≥ center z; starts at rest at
    q_start [rad]. Each segment lasts 1.875 max|Δq| / (f · max_joint_speed) [s] (the peak
    speed of a quintic) with f ~ U[0.3, 1], so the joint speed varies from point to point.
    """
    rng = np.random.default_rng(check_seed(seed))
    if num_points < 1 or not max_joint_speed > 0:
        raise ValueError(f"random_hemisphere_waypoints: expected num_points ≥ 1 and "
                         f"max_joint_speed > 0 rad/s, got {num_points} and {max_joint_speed}")
    r_min, r_max = radius_range
    direction = rng.normal(size=(num_points, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    direction[:, 2] = np.abs(direction[:, 2])
    radius = np.cbrt(rng.uniform(r_min**3, r_max**3, num_points))[:, None]
    points = np.asarray(center, dtype=np.float64) + radius * direction
    q_start = np.asarray(q_start, dtype=np.float64)
    waypoints = np.vstack([q_start, position_ik(plant, frame, points, q_start)])
    speed = max_joint_speed * rng.uniform(0.3, 1.0, num_points)
    durations = np.maximum(1.875 * np.abs(np.diff(waypoints, axis=0)).max(axis=1) / speed, 0.1)
    return QuinticWaypoints(waypoints, durations)


def cartesian_circle(plant: MultibodyPlant, frame: Frame, q_start: ArrayLike, *, center: ArrayLike,
                     radius: float = 0.3, speed: float = 0.03, revolutions: float = 1.0,
                     sample_period: float = 0.1) -> SplineTrajectory:
    """The origin of `frame` on a horizontal circle of `radius` [m] at `speed` [m/s].

    center (3,) [m] in the world frame; the circle starts at center + (radius, 0, 0) and
    runs counter-clockwise about +z for `revolutions` turns, from the IK solution nearest
    q_start [rad]; joint samples every `sample_period` [s] joined by a cubic spline. The
    motion starts at full speed.
    """
    for name, value in (("radius", radius), ("speed", speed), ("revolutions", revolutions),
                        ("sample_period", sample_period)):
        if not value > 0:
            raise ValueError(f"cartesian_circle: expected {name} > 0, got {value}")
    duration = 2.0 * np.pi * radius * revolutions / speed
    times = np.linspace(0.0, duration, int(np.ceil(duration / sample_period)) + 1)
    angle = speed / radius * times
    points = np.asarray(center, dtype=np.float64) + radius * np.stack(
        [np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    return SplineTrajectory(times, position_ik(plant, frame, points, q_start))


def _times(times: ArrayLike) -> np.ndarray:
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if t.ndim != 1 or not np.isfinite(t).all():
        raise ValueError(f"times: expected a 1-D array of finite values [s], got shape {t.shape}")
    return t
