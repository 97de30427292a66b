"""The UR10 demo: one Diagram that learns its structure through the rendered camera, tracks
under GIP + PD, reaches a target on the learned FK and detects a scripted push."""

from dataclasses import replace

import numpy as np
import pytest

from robogp.diagrams.demo.config import filtered_trajectory
from robogp.diagrams.demo.training import model_cache, waypoints_with_rests
from robogp.diagrams.demo.ur10 import QUICK_KINEMATICS, UR10DemoConfig, train_ur10_demo_models, ur10_demo_robot
from robogp.models.collision import FCCurrentEstimator, MonitorSignals, load_current_estimator
from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.robots import ur10_urdf_text


@pytest.fixture(scope="module")
def tiny_run(demo_document):
    """The UR10 part of the session's demo run (conftest: TINY_UR10_DEMO) and its folder."""
    document, out = demo_document
    return document["results"]["ur10"], out


def test_the_camera_and_identifier_find_the_ur10s_six_revolute_joints_in_order(tiny_run):
    structure = tiny_run[0]["structure"]
    assert structure["identified"], structure
    assert structure["matches_truth"]
    assert structure["marker_sequence"] == list(range(7)) and structure["joint_signals"] == list(range(6))


def test_gip_plus_pd_tracks_the_waypoints_and_the_controller_approaches_the_target(tiny_run):
    result = tiny_run[0]
    assert result["tracking"]["waypoints_rmse_rad"] < 0.05, result["tracking"]
    assert result["tracking"]["feedforward_always_valid"]
    for run in result["tracking"]["reach"]:                    # e_p: on the learned FK [m, rad]
        assert run["e_p"] < 0.5 * np.linalg.norm(run["start_error"]), run
        assert np.linalg.norm(run["error"][:3]) < 0.1, run
    fk = result["fk_error"]
    assert (np.array(fk["position_median_abs_m"]) < 0.25 * np.array(fk["position_std_m"])).all(), fk


def test_gip_plus_pd_tracks_every_joint_better_than_pd_alone_on_the_same_reference(tiny_run):
    tracking = tiny_run[0]["tracking"]
    with_feedforward = np.array(tracking["waypoints_rmse_per_joint_rad"])
    pd_only = np.array(tracking["pd_only_waypoints_rmse_per_joint_rad"])
    assert (with_feedforward < pd_only).all(), (with_feedforward, pd_only)
    assert tracking["waypoints_rmse_rad"] < 0.5 * tracking["pd_only_waypoints_rmse_rad"], tracking


def test_the_monitor_flags_the_push_inside_its_window_and_not_while_holding_before_it(tiny_run):
    monitoring = tiny_run[0]["monitoring"]
    assert monitoring["detected"], monitoring
    assert monitoring["push_start_s"] <= monitoring["detection_time_s"] <= monitoring["push_end_s"]
    assert not monitoring["flag_in_hold_before_push"], monitoring
    assert monitoring["valid_fraction"] == 1.0


def test_the_held_flag_stays_up_through_the_push_and_the_reaction_hands_back_on_resume(tiny_run):
    monitoring, reaction = tiny_run[0]["monitoring"], tiny_run[0]["reaction"]
    assert monitoring["held_fraction"] >= 0.9, monitoring
    assert monitoring["false_positives"] == 0, monitoring
    assert reaction["switched"] and reaction["reacting_at_push_end"] and not reaction["reacting_before_push"], reaction
    assert reaction["resumed_s"] is not None and reaction["resumed_s"] >= reaction["resume_command_s"], reaction
    headline = tiny_run[0]["headline"]
    assert headline["reaction_switched"] and headline["push_held_fraction"] == monitoring["held_fraction"]


def test_the_demo_writes_its_figures_and_the_meshcat_page(tiny_run):
    result, out = tiny_run
    assert set(result["figures"]) >= {"monitoring", "reaction", "tracking", "animation"}
    for name in result["figures"].values():
        assert (out / name).stat().st_size > 1000, name
    assert "<html" in (out / "ur10_demo.html").read_text()[:2000].lower()


def test_models_saved_with_the_same_config_are_loaded_instead_of_trained(tiny_run, tiny_ur10_demo_config):
    cache = model_cache(ur10_demo_robot(tiny_ur10_demo_config), tiny_run[1])
    models = train_ur10_demo_models(tiny_ur10_demo_config, cache_dir=cache)
    assert models.loaded
    assert models.thresholds.values.shape == (6,) and models.observer_thresholds.values.shape == (6,)
    assert models.thresholds.mode == "variance" and models.thresholds.noise_var.shape == (6,)


@pytest.mark.parametrize("change, field", [({"push_force": -1.0}, "push_force"),
                                            ({"push_load": 0.0}, "push_load"),
                                            ({"push_delay": 5.0}, "push_delay"),
                                            ({"monitor_samples": 0}, "monitor_samples"),
                                            ({"threshold_mode": "adaptive"}, "threshold_mode"),
                                            ({"kinematics": replace(QUICK_KINEMATICS, camera="ideal")}, "camera")])
def test_a_bad_config_is_refused_with_the_field_named(change, field):
    with pytest.raises(ValueError, match=field):
        UR10DemoConfig(quick=True, **change)


def test_a_saved_fc_current_model_predicts_as_the_fitted_one(tmp_path, one_torch_thread):
    rng = np.random.default_rng(0)
    signals = MonitorSignals(*(rng.normal(0, 0.3, (60, 6)) for _ in range(6)))
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    current = rng.normal(0, 1, (60, 6))
    model = FCCurrentEstimator(regressor, sigma_v=0.2, max_iter=3, train_samples=30).fit(signals, current)
    loaded = load_current_estimator(model.save(tmp_path / "fc"), regressor)
    assert np.allclose(loaded.predict(signals, return_var=False), model.predict(signals, return_var=False))


def test_the_monitor_trains_on_filtered_waypoints_that_rest_at_each_point():
    config = UR10DemoConfig(quick=True, monitor_waypoints=3)
    reaching = waypoints_with_rests(ur10_demo_robot(config), config, 0)
    assert np.array_equal(reaching.waypoints[1], reaching.waypoints[2])
    reference = filtered_trajectory(reaching, config)
    times = np.linspace(0.0, reference.duration, 400)
    q, qd, _ = reference.evaluate(times)
    assert np.allclose(q[0], reaching.waypoints[0]) and np.allclose(qd[0], 0.0)
    assert np.abs(q[-1] - reaching.waypoints[-1]).max() < 0.05
    assert np.abs(qd).max() <= np.abs(reaching.evaluate(times)[1]).max()      # no faster than the way-points
