"""TorchRL's PILCO as the MC-PILCO bench's baseline: data, policy adapter and one real trial."""

from dataclasses import asdict, replace

import numpy as np
import pytest

pytest.importorskip("torchrl")
pytest.importorskip("botorch")

from robogp.diagrams.benches.mcpilco import MCPilcoBenchConfig  # noqa: E402
from robogp.diagrams.benches.pilco_peer import PilcoPeerConfig, pilco_seed_run, transitions  # noqa: E402
from robogp.models.mcpilco import Trial  # noqa: E402


def test_transitions_pair_each_measured_state_with_its_force_and_successor():
    states = [np.arange(12.0).reshape(3, 4), 100 + np.arange(8.0).reshape(2, 4)]
    data = transitions([Trial(states[0], np.array([1.0, 2.0])), Trial(states[1], np.array([3.0]))])
    np.testing.assert_array_equal(data["observation"].numpy(), np.vstack([states[0][:2], states[1][:1]]))
    np.testing.assert_array_equal(data["next", "observation"].numpy(), np.vstack([states[0][1:], states[1][1:]]))
    np.testing.assert_array_equal(data["action"].numpy()[:, 0], [1.0, 2.0, 3.0])


def test_one_pilco_trial_on_the_drake_cartpole_lowers_its_expected_cost():
    cfg = MCPilcoBenchConfig(seeds=1, peer=PilcoPeerConfig(steps=25))
    cfg = replace(cfg, learner=replace(cfg.learner, trials=1))
    result = pilco_seed_run(0, asdict(cfg))
    (trial,) = result["trials"]
    assert trial["experience_s"] == 3.0
    assert trial["cost_last"] < trial["cost_first"] <= 30.0   # Σ of 30 costs in [0, 1]
    assert 0.0 <= trial["time_up"] <= 3.0 and trial["cart_distance"] >= 0.0
