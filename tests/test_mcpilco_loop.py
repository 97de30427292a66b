"""The MC-PILCO loop (Algorithm 1): checkpoints after each trial read back with
weights_only=True, a resumed run equals an uninterrupted one, clear errors, and an
end-to-end smoke run on the Drake cart-pole."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from robogp.diagrams.mcpilco_cartpole import CartPoleTrialConfig, run_cartpole_trial
from robogp.models.mcpilco import (
    MCPilcoConfig,
    Trial,
    exploration_forces,
    latest_checkpoint,
    load_checkpoint,
    run_mcpilco,
)

CARTPOLE = {"wraps": [False, True], "input_limit": [10.0], "initial_mean": [0.0] * 4,
            "initial_std": [0.1] * 4, "target": [0.0, np.pi, 0.0, 0.0],
            "cost_lengthscales": [1.5, 1.0, 0.0, 0.0], "policy_span": [2.0, 1.0, 4.0, 10.0]}
TINY = MCPilcoConfig(**CARTPOLE, trial_duration=1.0, trials=2, particles=5, policy_units=6,
                     gp_max_iter=15, steps=3, steps_increment=2, mpk_degree=1, seed=3)


def _pendulum_system(trial, policy):
    """A cheap stand-in for the real system: a damped pendulum on a cart, Euler at 10 ms."""
    rng = np.random.default_rng(trial)
    x = rng.normal(0.0, 0.05, 4)
    forces = exploration_forces(TINY.horizon, 10.0, trial) if policy is None else None
    states, applied = [x], []
    for k in range(TINY.horizon):
        u = forces[k, 0] if policy is None else policy.action(states[-1])[0]
        for _ in range(10):
            acc = np.array([u - 0.1 * x[2], -9.8 * np.sin(x[1]) - u * np.cos(x[1])])
            x = np.concatenate([x[:2] + 0.01 * x[2:], x[2:] + 0.01 * acc])
        states.append(x)
        applied.append(u)
    return Trial(np.array(states), np.array(applied))


def test_checkpoints_round_trip_with_weights_only(tmp_path):
    result = run_mcpilco(TINY, _pendulum_system, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "trial_00.pt", "trial_01.pt", "trial_01_model.pt", "trial_02.pt", "trial_02_model.pt"]
    blob = torch.load(tmp_path / "trial_02.pt", weights_only=True)
    assert json.loads(blob["meta"])["config"]["seed"] == 3
    torch.load(tmp_path / "trial_02_model.pt", weights_only=True)
    loaded = load_checkpoint(latest_checkpoint(tmp_path))
    assert loaded.config == TINY and len(loaded.trials) == 3 and len(loaded.logs) == 2
    for name, value in result.policy.state_dict().items():
        torch.testing.assert_close(loaded.policy.state_dict()[name], value)
    np.testing.assert_array_equal(loaded.trials[1].states, result.trials[1].states)
    x = torch.zeros(3, 4, dtype=torch.float64)
    u = torch.zeros(3, dtype=torch.float64)
    torch.testing.assert_close(loaded.model.velocity_change(x, u), result.model.velocity_change(x, u))
    assert [len(log.costs) for log in loaded.logs] == [3, 5]          # steps grow over trials


def test_the_idle_step_timing_uses_the_final_model_of_the_checkpoints(tmp_path):
    from robogp.diagrams.benches.mcpilco import MCPilcoBenchConfig, idle_step_timing

    cfg = MCPilcoBenchConfig(timing_repeats=2, timing_particles=4, timing_horizon=3)
    assert idle_step_timing(cfg, tmp_path / "none") == {}
    run_mcpilco(TINY, _pendulum_system, tmp_path)
    timing = idle_step_timing(cfg, tmp_path)
    assert timing["seed"] == 3 and timing["training_points"] == 2 * TINY.horizon   # trials 0 and 1
    assert 0.0 < timing["step_s_median"] < 10.0


def test_the_longest_trial_is_optimised_again_from_its_checkpoint_with_the_same_steps(tmp_path):
    from robogp.diagrams.benches.mcpilco import idle_longest_trial

    result = run_mcpilco(TINY, _pendulum_system, tmp_path)
    trials = [{"opt_cpu_s": log.total_cpu_seconds, "steps": len(log.costs)} for log in result.logs]
    trials[0]["opt_cpu_s"] = 99.0                                   # the "longest": trial 1
    results = {"seed003": {"failed": False, "trials": trials}}
    again = idle_longest_trial(results, {"seed003": tmp_path})
    assert again["run"] == "seed003" and again["trial"] == 1 and again["sweep_cpu_s"] == 99.0
    assert again["same_steps"] and again["wall_s"] > 0.0
    assert idle_longest_trial(results, {"seed003": tmp_path / "gone"}) == {}


def test_a_resumed_run_continues_to_the_same_policy(tmp_path):
    whole = run_mcpilco(TINY, _pendulum_system, tmp_path / "whole")
    run_mcpilco(replace(TINY, trials=1), _pendulum_system, tmp_path / "split")
    with pytest.raises(ValueError, match="trials"):                 # the stored config differs
        run_mcpilco(TINY, _pendulum_system, tmp_path / "split", resume=True)
    stored = torch.load(tmp_path / "split" / "trial_01.pt", weights_only=True)
    meta = json.loads(stored["meta"])
    meta["config"]["trials"] = 2                                     # extend the plan, then resume
    stored["meta"] = json.dumps(meta)
    torch.save(stored, tmp_path / "split" / "trial_01.pt")
    calls = []
    resumed = run_mcpilco(TINY, lambda k, p: calls.append(k) or _pendulum_system(k, p),
                          tmp_path / "split", resume=True)
    assert calls == [2]
    for name, value in whole.policy.state_dict().items():
        torch.testing.assert_close(resumed.policy.state_dict()[name], value)


def test_missing_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no trial_KK.pt"):
        run_mcpilco(TINY, _pendulum_system, tmp_path, resume=True)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_checkpoint(tmp_path / "trial_07.pt")
    with pytest.raises(ValueError, match="checkpoint_dir"):
        run_mcpilco(TINY, _pendulum_system, None, resume=True)


def test_schedule_lowers_the_learning_rate_and_the_dropout_and_adds_steps():
    config = MCPilcoConfig(**CARTPOLE, learning_rate=0.01, learning_rate_decay=0.5, steps=100,
                           steps_increment=50, dropout=0.2, dropout_decay=0.25)
    assert config.schedule(1) == (0.01, 100, 0.2) and config.schedule(3) == (0.0025, 200, 0.0125)
    assert MCPilcoConfig(**CARTPOLE, dropout=0.2).schedule(4)[2] == 0.2     # no decay by default
    with pytest.raises(ValueError, match="dropout_decay"):
        MCPilcoConfig(**CARTPOLE, dropout_decay=1.5)
    assert config.horizon == 30
    with pytest.raises(ValueError, match="initial_std"):
        MCPilcoConfig(**{**CARTPOLE, "initial_std": [0.1] * 3})
    with pytest.raises(ValueError, match="input_limit"):
        MCPilcoConfig(**{**CARTPOLE, "input_limit": [-1.0]})


def test_smoke_exploration_and_one_policy_trial_on_the_drake_cartpole(tmp_path):
    config = replace(TINY, trials=1, trial_duration=3.0, steps=5)

    def system(trial, policy):
        return run_cartpole_trial(CartPoleTrialConfig(duration=3.0, seed=trial), policy)

    result = run_mcpilco(config, system, tmp_path)
    assert [t.states.shape for t in result.trials] == [(31, 4), (31, 4)]
    assert all(np.isfinite(t.true_states).all() for t in result.trials)
    assert (tmp_path / "trial_01.pt").is_file() and (tmp_path / "trial_01_model.pt").is_file()
    assert len(result.logs[0].costs) == 5 and np.isfinite(result.logs[0].costs).all()


def _seed_result(successes, cpu=True):
    """A stored seed run of the bench with trials at 3, 6, 9, 12 s of experience."""
    trials = [{"experience_s": 3.0 * k, "success": s, "time_up": 1.5 * s, "cart_distance": 0.2,
               "opt_s": 10.0 * k, "cost_first": 30.0, "cost_last": 20.0, **({"opt_cpu_s": 5.0 * k} if cpu else {})}
              for k, s in enumerate(successes, start=1)]
    return {"failed": False, "trials": trials, "opt_step_s_median": 0.2,
            **({"opt_step_cpu_s_median": 0.1} if cpu else {}),
            "model_study": {"rbf+mpk": {"rmse": [0.1, 0.2]}, "rbf": {"rmse": [0.3, 0.4]}}}


def test_bench_headline_counts_success_as_a_fraction_per_experience_time():
    from robogp.diagrams.benches.harness import BenchOptions
    from robogp.diagrams.benches.mcpilco import MCPilcoBenchConfig, headline, summarise

    results = {"seed000": _seed_result([False, True, True, True]),
               "seed001": _seed_result([False, False, False, True], cpu=False),
               "seed002": {"failed": True, "error": "boom"}}
    metrics = summarise(results, MCPilcoBenchConfig())
    head = headline(metrics, BenchOptions())
    assert head["seeds"] == 2 and head["runs_failed"] == 1
    assert [head[f"success_{t}s"] for t in (3, 6, 9, 12)] == [0.0, 0.5, 0.5, 1.0]
    assert head["time_up_12s"] == 1.5 and head["trial_opt_s_max"] == 40.0
    assert head["opt_step_cpu_s_median"] == 0.1 and head["trial_opt_cpu_s_max"] == 20.0
    assert head["model_rmse_rbf_mpk"] == pytest.approx(0.15) and head["model_rmse_rbf"] == pytest.approx(0.35)
    assert np.isnan(head["torchrl_pilco_success_12s"])
    assert head["opt_step_s_median"] == head["opt_step_s_median_in_sweep"] == 0.2
    assert np.isnan(head["trial_opt_idle_s"])
    metrics["idle_timing"], metrics["idle_longest_trial"] = {"step_s_median": 0.05}, {"wall_s": 30.0}
    head = headline(metrics, BenchOptions())
    assert head["opt_step_s_median"] == 0.05 and head["trial_opt_idle_s"] == 30.0


def test_bench_headline_reports_the_pilco_peer_on_the_same_experience_times(tmp_path):
    from robogp.diagrams.benches.harness import BenchOptions
    from robogp.diagrams.benches.mcpilco import MCPilcoBenchConfig, experience_table, headline, summarise
    from robogp.diagrams.benches.mcpilco_figures import plot_experience

    metrics = summarise({"seed000": _seed_result([False, True, True, True])}, MCPilcoBenchConfig())
    peers = [_seed_result([False, False, True, True]), _seed_result([False, False, False, True])]
    metrics["pilco"] = {"experience": experience_table(peers), "seeds_ok": 2, "failed": []}
    head = headline(metrics, BenchOptions())
    assert head["torchrl_pilco_seeds"] == 2
    assert [head[f"torchrl_pilco_success_{t}s"] for t in (3, 6, 9, 12)] == [0.0, 0.0, 0.5, 1.0]
    assert plot_experience(metrics, tmp_path / "experience.png").stat().st_size > 0


def test_the_pilco_peer_can_summarise_its_stored_seeds_without_running_the_others(tmp_path):
    """With peer_runs off, a sweep half done is reported on the seeds it stored; nothing runs
    (a PILCO seed takes minutes)."""
    pytest.importorskip("torchrl")
    from robogp.diagrams.benches.harness import BenchOptions
    from robogp.diagrams.benches.mcpilco import MCPilcoBenchConfig, pilco_peer_metrics

    stored = {"args": {}, **_seed_result([False, False, True, True])}
    (tmp_path / "seed001.json").write_text(json.dumps(stored))
    options = BenchOptions(resume=True, quiet=True, peer_runs=False)
    metrics = pilco_peer_metrics(MCPilcoBenchConfig(), {}, tmp_path, options)
    assert metrics["seeds_ok"] == 1 and metrics["experience"]["12"]["success_percent"] == 100.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed001.json"]
