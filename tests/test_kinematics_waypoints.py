"""The way-point datasets D_tr / D_test of thesis §2.6.2–2.6.3."""

import numpy as np
import pytest

from robogp.models.kinematics.waypoints import random_waypoints, train_test_joint_signals, waypoint_trajectory


def test_train_and_test_visit_the_same_waypoints_in_different_orders():
    waypoints, train, test = train_test_joint_signals(np.zeros(3), 0.5, 6, 400, 410, seed=0)
    assert train.shape == (400, 3) and test.shape == (410, 3)
    assert np.allclose(train[0], waypoints[0]) and np.allclose(train[-1], waypoints[-1])
    for q in (train, test):                              # every way-point is passed, at rest
        assert all(np.linalg.norm(q - w, axis=1).min() < 0.02 for w in waypoints)
        assert np.abs(q).max() <= 0.5 + 1e-12             # quintic segments stay in the box
    assert not np.allclose(train[: len(train) // 2].mean(0), test[: len(test) // 2].mean(0), atol=1e-3)


def test_segment_durations_respect_the_joint_speed():
    waypoints = random_waypoints(np.zeros(2), 1.0, 4, seed=1)
    trajectory = waypoint_trajectory(waypoints, max_joint_speed=0.5)
    times = np.linspace(0.0, trajectory.duration, 4000)
    _, qd, _ = trajectory.evaluate(times)
    assert np.abs(qd).max() <= 0.5 + 1e-6


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="span"):
        random_waypoints(np.zeros(2), 0.0, 4, seed=0)
