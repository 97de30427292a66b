"""The peers' own cart-pole plants equal robogp's Drake cart-pole on one force sequence
(needs their checkouts: ROBOGP_PEERS=DIR with DIR/pilco_python and DIR/MC-PILCO)."""

import os

import numpy as np
import pytest

from robogp.diagrams.benches.peers import AUTHORS_ORDER, PILCO_ORDER, PeerFolder, plant_check

PEERS = os.environ.get("ROBOGP_PEERS")
needs_peers = pytest.mark.skipif(PEERS is None, reason="ROBOGP_PEERS is not set: no checkouts of the peers "
                                                      "(pilco_python, MC-PILCO) to read")


def test_the_state_orders_are_permutations_of_robogps():
    ours = np.array([1.0, 2.0, 3.0, 4.0])                 # x, θ, ẋ, θ̇
    np.testing.assert_array_equal(ours[PILCO_ORDER], [1.0, 3.0, 4.0, 2.0])      # x, ẋ, θ̇, θ
    np.testing.assert_array_equal(ours[AUTHORS_ORDER], [1.0, 3.0, 2.0, 4.0])    # x, ẋ, θ, θ̇
    np.testing.assert_array_equal(ours[PILCO_ORDER][np.argsort(PILCO_ORDER)], ours)


def test_a_folder_without_the_checkouts_is_refused(tmp_path):
    with pytest.raises(ValueError, match="pilco_python"):
        PeerFolder(tmp_path)


@needs_peers
def test_each_peers_own_plant_equals_robogps_to_1e_6():
    check = plant_check(PeerFolder(PEERS), seed=1, steps=20)
    assert check["pilco_max_abs_diff"] <= 1e-6
    assert check["authors_max_abs_diff"] <= 1e-6
    assert check["authors_default_tolerance_max_abs_diff"] > check["authors_max_abs_diff"]


def test_the_wilson_interval_equals_scipys():
    from scipy.stats import binomtest

    from robogp.diagrams.benches.mcpilco_peers import wilson_interval

    for wins, total in [(0, 5), (3, 5), (27, 30), (30, 30)]:
        reference = binomtest(wins, total).proportion_ci(confidence_level=0.95, method="wilson")
        np.testing.assert_allclose(wilson_interval(wins, total), (reference.low, reference.high), atol=1e-4)


def test_a_peers_success_after_each_experience_counts_its_policy_trials():
    from robogp.diagrams.benches.mcpilco_peers import summarise_peer

    def trial(success, wall=0.0):
        return {"success": success, "time_up": 1.0 if success else 0.0, "learn_wall_s": wall, "learn_cpu_s": wall}

    results = {"a": {"failed": False, "trials": [trial(False), trial(False, 10), trial(True, 20), trial(True, 30)]},
               "b": {"failed": False, "trials": [trial(False), trial(True, 40), trial(False, 50), trial(True, 60)]},
               "c": {"failed": True}}
    head = summarise_peer(results, "p")
    assert head["p_seeds"] == 2 and head["p_runs_failed"] == 1
    assert (head["p_success_3s"], head["p_success_6s"], head["p_success_9s"]) == (0.5, 0.5, 1.0)
    assert np.isnan(head["p_success_12s"])                   # no seed ran a fourth policy trial
    assert head["p_trial_s_median"] == 35.0


def test_the_authors_rollout_interface_runs_robogps_plant_in_their_state_order():
    from robogp.diagrams.benches.peers import DrakeCartpoleSystem, drake_cartpole_states

    x0 = np.array([0.1, -0.2, 0.3, 0.05])                 # robogp's order
    forces = np.array([3.0, -2.0, 5.0, 1.0])
    noisy, inputs, states = DrakeCartpoleSystem().rollout(
        x0[AUTHORS_ORDER], lambda x, t: forces[min(int(round(t / 0.1)), 3):][:1], 0.4, 0.1, np.zeros(4))
    np.testing.assert_allclose(states[:, np.argsort(AUTHORS_ORDER)], drake_cartpole_states(x0, forces), atol=1e-9)
    np.testing.assert_array_equal(noisy, states)           # no noise asked for
    np.testing.assert_array_equal(inputs[:4, 0], forces)
