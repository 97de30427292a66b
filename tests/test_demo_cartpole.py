"""The cart-pole demo: the shipped MC-PILCO policy swings the pole up in closed loop on
the Drake cart-pole, the demo writes its figure and Meshcat page, a policy that does not
swing up is reported as a failure, the shipped files are package data, bad configs are
refused."""

import base64
import fnmatch
import json
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from robogp.diagrams.demo.cartpole import (
    FIGURE_NAME,
    HTML_NAME,
    QUICK_RUNS,
    CartPoleDemoConfig,
    export_policy,
    run_cartpole_demo,
)
from robogp.diagrams.mcpilco_cartpole import CartPoleTrialConfig, cartpole_learner, system_for
from robogp.models.mcpilco import RBFPolicy, pretrained_policy_path, read_policy_metadata, run_mcpilco
from robogp.models.robots import CARTPOLE_FORCE_LIMIT

pytestmark = pytest.mark.usefixtures("one_torch_thread")
ROOT = Path(__file__).resolve().parents[1]
TINY_LEARNER = replace(cartpole_learner(), trial_duration=1.0, trials=1, particles=5, policy_units=6,
                       gp_max_iter=10, steps=2, mpk_degree=1, seed=2)


def meshcat_commands(html: str) -> list[bytes]:
    """The msgpack commands a StaticHtml page replays, base64-decoded."""
    return [base64.b64decode(data) for data in
            re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)]


@pytest.fixture(scope="module")
def quick_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return run_cartpole_demo(CartPoleDemoConfig(quick=True), out), out


def test_the_shipped_policy_swings_the_pole_up_and_keeps_it_up(quick_demo):
    result, _ = quick_demo
    assert result["success"] and result["successes"] == QUICK_RUNS == len(result["runs"])
    for run in result["runs"]:
        assert 0.3 < run["swing_up_time_s"] < 3.0        # hanging at t = 0, up before the 3 s of training
        assert run["max_force_n"] <= CARTPOLE_FORCE_LIMIT
        assert run["final_cart_distance_m"] < 0.3
    assert result["swing_up_time_s"] <= result["swing_up_time_s_max"] < 3.0
    json.dumps(result)                                     # what the demo report stores


def test_the_demo_writes_its_figure_and_a_meshcat_recording_of_a_swing_up(quick_demo):
    result, out = quick_demo
    assert result["figures"] == [FIGURE_NAME] and result["html"] == HTML_NAME
    assert (out / FIGURE_NAME).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / HTML_NAME).read_text()
    assert "meshcat" in html
    commands = meshcat_commands(html)
    assert any(b"set_animation" in c for c in commands)                     # the recording
    assert any(b"/drake/visualizer/cartpole/pole" in c for c in commands)   # of the cart-pole


def test_a_policy_that_does_not_swing_up_is_reported_as_a_failure(tmp_path):
    path = tmp_path / "untrained.pt"
    RBFPolicy(cartpole_learner().space, units=10, seed=4).save(path)
    result = run_cartpole_demo(CartPoleDemoConfig(runs=1, duration=2.0, policy=str(path)),
                               tmp_path, meshcat=False)
    assert not result["success"] and result["successes"] == 0
    assert result["swing_up_time_s"] is None and result["html"] is None
    assert not (tmp_path / HTML_NAME).exists()


def test_the_shipped_policy_is_package_data_and_records_its_source():
    path = pretrained_policy_path()
    meta = read_policy_metadata(path)
    assert path.stat().st_size < 50_000
    source = meta["source"]
    assert source["trial"] == 4 and source["trial_metrics"]["success"]
    assert source["learner_config"]["seed"] == source["learner_seed"]
    assert meta["check"]["successes"] == meta["check"]["runs"] >= 10
    assert meta["produced_by"].endswith("export_policy")
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["robogp.models.mcpilco"]
    for shipped in (path, path.with_suffix(".json")):
        relative = shipped.relative_to(ROOT / "models" / "mcpilco").as_posix()
        assert any(fnmatch.fnmatch(relative, pattern) for pattern in patterns)


def test_with_train_the_demo_runs_a_policy_it_learned_itself(tmp_path):
    config = CartPoleDemoConfig(runs=1, duration=2.0, train=True, learner=TINY_LEARNER, seed=6)
    result = run_cartpole_demo(config, tmp_path, meshcat=False)
    source = result["policy"]
    assert source["trained"] and source["trial"] == TINY_LEARNER.trials == 1
    assert source["learner_config"]["seed"] == 6 and source["learner_config"]["policy_units"] == 6
    assert len(result["runs"]) == 1 and result["max_force_n"] <= CARTPOLE_FORCE_LIMIT
    assert (tmp_path / FIGURE_NAME).is_file()


def test_export_refuses_a_checkpoint_whose_policy_does_not_swing_up(tmp_path):
    run_mcpilco(TINY_LEARNER, system_for(TINY_LEARNER, CartPoleTrialConfig()), tmp_path / "run")
    with pytest.raises(ValueError, match="swings up and stays up"):
        export_policy(tmp_path / "run" / "trial_01.pt", tmp_path / "policy.pt", runs=1, duration=2.0)
    with pytest.raises(ValueError, match="policy trial"):
        export_policy(tmp_path / "run" / "trial_00.pt", tmp_path / "policy.pt")
    assert not (tmp_path / "policy.pt").exists()


@pytest.mark.parametrize("change, message", [
    ({"runs": 0}, "config.runs"), ({"duration": 0.5}, "config.duration"),
    ({"period": 0.0}, "config.period"), ({"measurement_noise_std": -0.1}, "measurement_noise_std"),
    ({"policy": "no_such_policy"}, "shipped policies"), ({"seed": 1.5}, "seed"),
    ({"train": True, "learner": {"trials": 1}}, "config.learner")])
def test_a_bad_config_is_a_clear_value_error(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        run_cartpole_demo(CartPoleDemoConfig(**change), tmp_path, meshcat=False)
