"""Closed-loop robot diagrams: tracking, drives and friction in the loop, bad arguments."""

import numpy as np
import pytest

from robogp.diagrams.robots import ROBOTS, make_robot_diagram, robot_config
from robogp.diagrams.simulation import simulate
from robogp.diagrams.ur10 import UR10_TOOL_FRAME, ur10_circle
from robogp.models.robots.ur10 import UR10_Q_REF
from robogp.models.trajectories import QuinticWaypoints, random_sinusoids, within_limits


def run(robot, duration=2.0, **overrides):
    diagram, plant, handles = make_robot_diagram(robot, robot_config(robot, **overrides))
    return simulate(diagram, plant, handles, duration), plant, handles


def test_ur10_pid_loop_stays_finite_and_tracks_its_reference():
    data, _, _ = run("ur10")
    assert data.num_samples == 250                         # 2 s at 8 ms
    assert np.isfinite(data.q).all() and np.isfinite(data.motor_current).all()
    assert np.abs(data.position_error).max() < 0.05        # rad
    assert np.abs(data.q - UR10_Q_REF).max() > 0.1          # and it did move


def test_ur10_inverse_dynamics_reference_tracks_tighter_than_pid():
    pid, _, _ = run("ur10", duration=1.0, drive=False)
    computed_torque, _, _ = run("ur10", duration=1.0, drive=False, controller="inverse_dynamics",
                                kp=[400.0] * 6, ki=[0.0] * 6, kd=[40.0] * 6)
    assert np.abs(computed_torque.position_error).max() < 1e-3
    assert np.abs(computed_torque.position_error).max() < np.abs(pid.position_error).max() / 10


def test_ur10_with_drive_and_friction_tracks_and_current_follows_the_command():
    data, _, handles = run("ur10", duration=1.0, friction=True)
    assert np.abs(data.position_error).max() < 0.05
    assert np.abs(data.friction_torque).max() > 1.0        # friction acted
    limit = handles.drive.current_limit
    assert np.allclose(data.motor_current, np.clip(data.commanded_current, -limit, limit))


def rest_after_approach(offset):
    """Joint 1 comes to UR10_Q_REF from UR10_Q_REF + offset [rad] in 1 s, then rests 1 s."""
    start = UR10_Q_REF + np.array([offset, 0, 0, 0, 0, 0])
    approach = QuinticWaypoints(np.stack([start, UR10_Q_REF]), [1.0])
    config = robot_config("ur10", friction=True, ki=[0.0] * 6, duration=2.0)
    diagram, plant, handles = make_robot_diagram("ur10", config, trajectory=approach)
    return simulate(diagram, plant, handles, 2.0)


def test_ur10_rest_current_of_joint_1_depends_on_the_approach_direction():
    """§4.4.2, Fig. 4.1: same configuration at rest, different currents (stiction)."""
    from_below, from_above = rest_after_approach(-0.3), rest_after_approach(0.3)
    for data in (from_below, from_above):
        assert np.abs(data.qd[-10:, 0]).max() < 1e-3                 # joint 1 at rest
        assert np.abs(data.friction_torque[:, 0]).max() <= 1.3 * 9.0 + 1e-9
    i_below, i_above = from_below.motor_current[-1, 0], from_above.motor_current[-1, 0]
    assert i_below > 0.05 and i_above < -0.05                         # A: opposite signs


def test_scara_pid_loop_stays_finite_and_tracks_its_reference():
    data, _, _ = run("scara")
    assert np.isfinite(data.q).all()
    assert np.abs(data.position_error[:, [0, 1, 3]]).max() < 0.05   # rad
    assert np.abs(data.position_error[:, 2]).max() < 0.005          # m


def test_cartpole_cart_tracks_its_reference_and_force_stays_within_10_n():
    data, plant, _ = run("cartpole", duration=3.0)
    assert np.isfinite(data.q).all() and plant.num_positions() == 2
    assert np.abs(data.position_error).max() < 0.1                  # m
    assert np.abs(data.motor_current).max() <= 10.0                 # N (K_eq = 1)


def test_unknown_robot_name_is_rejected_with_the_known_names():
    with pytest.raises(ValueError, match=r"robot: expected one of \('ur10', 'scara', 'cartpole'\), got 'kuka'"):
        make_robot_diagram("kuka")
    assert tuple(ROBOTS) == ("ur10", "scara", "cartpole")


def test_seed_that_is_not_an_int_is_rejected():
    with pytest.raises(ValueError, match="seed: expected an int, got 0.5"):
        make_robot_diagram("ur10", robot_config("ur10", seed=0.5))


def test_negative_duration_is_rejected():
    diagram, plant, handles = make_robot_diagram("ur10")
    with pytest.raises(ValueError, match=r"duration: expected ≥ 0 s, got -1.0"):
        simulate(diagram, plant, handles, -1.0)


def test_trajectory_of_the_wrong_width_is_rejected():
    with pytest.raises(ValueError, match="trajectory: expected a width of 6 joints .* got 4"):
        make_robot_diagram("ur10", trajectory=random_sinusoids(np.zeros(4), 0.1))


def test_bad_controller_and_gain_options_are_rejected():
    with pytest.raises(ValueError, match="config.controller: expected one of"):
        make_robot_diagram("ur10", robot_config("ur10", controller="lqr"))
    with pytest.raises(ValueError, match="config.kp: expected 6 gains"):
        make_robot_diagram("ur10", robot_config("ur10", kp=[1.0, 2.0]))
    with pytest.raises(ValueError, match="config.friction: True needs config.drive"):
        make_robot_diagram("ur10", robot_config("ur10", friction=True, drive=False))
    with pytest.raises(ValueError, match="'inverse_dynamics' needs a fully actuated plant"):
        make_robot_diagram("cartpole", robot_config("cartpole", controller="inverse_dynamics"))


def test_meshcat_recording_is_written_as_static_html(tmp_path):
    from pydrake.geometry import Meshcat
    meshcat = Meshcat()
    diagram, plant, handles = make_robot_diagram("ur10", robot_config("ur10"), meshcat)
    simulate(diagram, plant, handles, 0.1, html_path=tmp_path / "ur10.html")
    html = (tmp_path / "ur10.html").read_text()
    assert "<html" in html.lower() and len(html) > 10_000


def test_ur10_circle_keeps_clear_of_the_shoulder_singularity():
    _, plant, _ = make_robot_diagram("ur10", robot_config("ur10", trajectory="circle"))
    circle = ur10_circle(plant, robot_config("ur10"))
    q, qd, _ = circle.evaluate(np.arange(0.0, circle.duration, 0.05))
    assert np.abs(qd).max() < 0.3                       # rad/s; through the singularity, 11
    context = plant.CreateDefaultContext()
    tool = plant.GetFrameByName(UR10_TOOL_FRAME)
    radial = []
    for q_t in q[::20]:
        plant.SetPositions(context, q_t)
        p = plant.CalcPointsPositions(context, tool, np.zeros(3), plant.world_frame())[:, 0]
        radial.append(np.hypot(p[0], p[1]))
    assert min(radial) > 0.15                           # m from the base's axis


def test_scara_reference_stays_inside_the_joint_limits_where_its_sinusoids_would_not():
    lower, upper = np.array([-1.0, -1.0, 0.0, -1.0]), np.array([1.0, 1.0, 0.195, 1.0])
    offset = 0.5 * (lower + upper)
    raw = random_sinusoids(offset, [0.2, 0.6, 0.03, 0.2], seed=39)
    times = np.arange(0.0, 100.0, 0.05)
    kept = within_limits(raw, lower, upper, duration=100.0, period=0.05)
    q_raw, q_kept = raw.evaluate(times)[0], kept.evaluate(times)[0]
    room = 0.45 * (upper - lower)                         # 5 % of the range from each limit
    assert (np.abs(q_raw - offset).max(axis=0) > room)[[1, 2]].all()      # the draw crosses
    assert (np.abs(q_kept - offset).max(axis=0) <= room + 1e-12).all()
    np.testing.assert_array_equal(kept.amplitudes[[0, 3]], raw.amplitudes[[0, 3]])
    np.testing.assert_array_equal(kept.angular_velocities, raw.angular_velocities)


def test_scara_kinematics_seed_builds_the_perturbed_robot():
    def tool_position(config):
        _, plant, _ = make_robot_diagram("scara", config)
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, [0.3, 0.5, 0.1, 0.2])
        return plant.CalcPointsPositions(context, plant.GetFrameByName("dh_4"), np.zeros(3),
                                         plant.world_frame())[:, 0]
    nominal = tool_position(robot_config("scara"))
    perturbed = tool_position(robot_config("scara", kinematics_seed=4))
    assert 1e-3 < np.linalg.norm(perturbed - nominal) < 0.3


def test_cartpole_plant_uses_pilco_gravity():
    _, plant, _ = make_robot_diagram("cartpole")
    assert np.allclose(plant.gravity_field().gravity_vector(), [0.0, 0.0, -9.82])
