"""Way-point datasets of thesis §2.6.2–2.6.3: D_tr and D_test through the same way-points.

D_tr: the robot moves through K random way-points (rest-to-rest quintic segments in
joint space) and a sample is taken at evenly spaced times; D_test visits the same
way-points in another order, so its trajectory differs but covers the same region.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from robogp.models.trajectories import QuinticWaypoints


def random_waypoints(center: ArrayLike, span: ArrayLike, count: int, seed: int) -> np.ndarray:
    """`count` way-points (K, J) [rad] uniform in center (J,) ± span [rad or m], a scalar or
    one a joint (J,)."""
    center = np.asarray(center, dtype=np.float64)
    spans = np.broadcast_to(np.asarray(span, dtype=np.float64), center.shape)
    if not (spans > 0).all() or count < 2:
        raise ValueError(f"span, count: expected span > 0 rad and count ≥ 2, got {span!r}, {count!r}")
    bound = spans if np.ndim(span) else float(span)
    return center + np.random.default_rng(seed).uniform(-bound, bound, (count, center.size))


def waypoint_trajectory(waypoints: ArrayLike, order: ArrayLike | None = None,
                        max_joint_speed: ArrayLike = 0.5) -> QuinticWaypoints:
    """Rest-to-rest quintic segments through waypoints (K, J) [rad] in `order` (all, as given,
    when None); a segment lasts 1.875 max_j |Δq_j| / max_joint_speed_j [s] (a quintic's peak
    speed), max_joint_speed a scalar or one a joint (J,) [rad/s or m/s]."""
    waypoints = np.asarray(waypoints, dtype=np.float64)
    ordered = waypoints if order is None else waypoints[np.asarray(order)]
    durations = np.maximum(1.875 * (np.abs(np.diff(ordered, axis=0)) / max_joint_speed).max(axis=1), 0.1)
    return QuinticWaypoints(ordered, durations)


def sample_trajectory(trajectory: QuinticWaypoints, samples: int) -> np.ndarray:
    """q (samples, J) [rad] at evenly spaced times over the whole trajectory."""
    if samples < 2:
        raise ValueError(f"samples: expected at least 2, got {samples!r}")
    return trajectory.evaluate(np.linspace(0.0, trajectory.duration, samples))[0]


def train_test_joint_signals(center: ArrayLike, span: float, count: int, train_samples: int, test_samples: int,
                             seed: int, max_joint_speed: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(way-points (K, J), q of D_tr (train_samples, J), q of D_test (test_samples, J)) [rad];
    D_test visits the way-points in a random order drawn from `seed`."""
    waypoints = random_waypoints(center, span, count, seed)
    order = np.random.default_rng([seed, 1]).permutation(count)
    train = sample_trajectory(waypoint_trajectory(waypoints, None, max_joint_speed), train_samples)
    test = sample_trajectory(waypoint_trajectory(waypoints, order, max_joint_speed), test_samples)
    return waypoints, train, test
