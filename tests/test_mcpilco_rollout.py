"""Particle rollouts and policy optimisation: shapes, batching over particles, the
reparameterised gradient against finite differences, the saturated policy, NaN handling."""

import warnings

import numpy as np
import pytest
import torch

from robogp.models.mcpilco import (
    RBFPolicy,
    RolloutSetup,
    SaturatingCost,
    SpeedIntegrationModel,
    StateSpace,
    estimate_cost,
    optimise_policy,
    rollout,
)
from robogp.models.mcpilco.optimise import Monitoring, annealed_dropout, dropout_mask

SPACE = StateSpace((False, True))
COST = SaturatingCost(SPACE, [0.0, np.pi, 0.0, 0.0], [1.5, 1.0, 0.0, 0.0])
SETUP = RolloutSetup((0.0, 0.0, 0.0, 0.0), (0.05, 0.05, 0.05, 0.05), particles=4, horizon=3, cost=COST)


def _policy(units, seed=0):
    return RBFPolicy(SPACE, units=units, input_limit=[10.0], state_span=[2.0, 1.0, 4.0, 10.0], seed=seed)


@pytest.fixture(scope="module")
def model():
    """A GP model fitted on a short random-force trial of a pendulum-like system, measured
    with noise (so that the posterior variance is well above rounding)."""
    rng = np.random.default_rng(0)
    x, u = [np.zeros(4)], rng.uniform(-10, 10, 20)
    for k in range(20):
        q, v = x[-1][:2], x[-1][2:]
        delta = np.array([0.1 * u[k] - 0.01 * v[0], -1.0 * np.sin(q[1]) - 0.1 * u[k] * np.cos(q[1])])
        x.append(np.concatenate([q + 0.1 * (v + 0.5 * delta), v + delta]))
    measured = np.array(x) + rng.normal(0.0, 0.05, (21, 4))
    return SpeedIntegrationModel(SPACE, "rbf+mpk", mpk_degree=1).fit([measured], [u], max_iter=30)


def _generator(seed=0):
    return torch.Generator().manual_seed(seed)


def test_rollout_shapes_and_the_first_state_is_the_start(model):
    start = torch.zeros(6, 4, dtype=torch.float64)
    states, forces = rollout(model, _policy(5), start, 7, _generator())
    assert states.shape == (8, 6, 4) and forces.shape == (7, 6, 1)
    assert torch.equal(states[0], start) and torch.isfinite(states).all()


def test_batched_particles_equal_particles_rolled_out_one_by_one(model):
    policy = _policy(5, seed=2)
    start = torch.randn(50, 4, generator=_generator(1), dtype=torch.float64) * 0.3
    states, _ = rollout(model, policy, start, 5, _generator(3))
    noise = torch.randn(5, 50, 2, generator=_generator(3), dtype=torch.float64)   # the same draws
    for m in (0, 17, 49):
        x = start[m:m + 1]
        for t in range(5):
            x = model.step(x, policy(x), noise[t, m:m + 1])
        torch.testing.assert_close(x[0], states[-1, m], rtol=1e-10, atol=1e-12)


def test_one_particle_and_fifty_share_the_noise_free_mean(model):
    policy = _policy(5, seed=4)
    setup = RolloutSetup((0.1, 0.2, 0.0, 0.0), (0.0,) * 4, particles=1, horizon=4, cost=COST)
    one = estimate_cost(model, policy, setup, _generator(0))
    many = estimate_cost(model, policy, RolloutSetup(setup.initial_mean, (0.0,) * 4, 50, 4, COST), _generator(0))
    # the model's spread is what differs: same start, so the costs agree to its uncertainty
    assert abs(one.item() - many.item()) < 0.5
    assert torch.isfinite(one) and torch.isfinite(many)


def test_expected_cost_gradient_matches_finite_differences(model):
    policy = _policy(3, seed=5)
    with torch.no_grad():
        policy.weights.mul_(10.0)                       # forces well inside the tanh's slope
    cost = estimate_cost(model, policy, SETUP, _generator(7))
    cost.backward()
    for parameter in (policy.weights, policy.centers, policy.raw_lengthscales):
        assert torch.isfinite(parameter.grad).all()
    flat = [(policy.weights, (1,)), (policy.centers, (0, 3)), (policy.raw_lengthscales, (2,))]
    for parameter, index in flat:
        h, original = 1e-6, parameter[index].item()
        values = []
        for sign in (1.0, -1.0):
            with torch.no_grad():
                parameter[index] = original + sign * h
                values.append(float(estimate_cost(model, policy, SETUP, _generator(7))))
        with torch.no_grad():
            parameter[index] = original
        finite_difference = (values[0] - values[1]) / (2 * h)
        assert float(parameter.grad[index]) == pytest.approx(finite_difference, rel=1e-4, abs=1e-8)


def test_policy_saturates_at_the_force_limit():
    policy = _policy(10, seed=0)
    states = torch.randn(200, 4, generator=_generator(2), dtype=torch.float64) * 3
    with torch.no_grad():
        policy.weights.fill_(1e3)
        assert torch.allclose(policy(states).max(), torch.tensor(10.0, dtype=torch.float64), atol=1e-6)
        policy.weights.fill_(-1e3)
        assert policy(states).min() >= -10.0
        policy.weights.copy_(torch.randn(10, 1, generator=_generator(3), dtype=torch.float64) * 50)
        assert policy(states).abs().max() <= 10.0
    assert policy.action(np.zeros(4))[0] == pytest.approx(policy(torch.zeros(4, dtype=torch.float64)).item())


def test_policy_force_rejects_a_wrong_width_and_nan():
    policy = _policy(4)
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        policy.action(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        policy.action([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="units"):
        _policy(0)


def test_dropout_mask_keeps_the_expected_weight_and_is_seeded():
    mask = dropout_mask(10000, 0.25, _generator(0))
    assert set(np.unique(mask.numpy())) == {0.0, 1 / 0.75}
    assert float(mask.mean()) == pytest.approx(1.0, abs=0.03)
    assert torch.equal(mask, dropout_mask(10000, 0.25, _generator(0)))
    assert dropout_mask(10, 0.0, _generator(0)) is None
    with pytest.raises(ValueError, match="dropout"):
        dropout_mask(10, 1.0, _generator(0))


def test_dropout_is_annealed_linearly_to_zero_over_the_steps():
    probabilities = [annealed_dropout(0.25, step, 100) for step in range(100)]
    assert probabilities[0] == 0.25 and probabilities[50] == pytest.approx(0.125)
    assert probabilities[-1] == pytest.approx(0.0025) and np.all(np.diff(probabilities) < 0)


def test_optimisation_lowers_the_expected_cost(model):
    policy = _policy(10, seed=1)
    setup = RolloutSetup((0.0,) * 4, (0.01,) * 4, particles=10, horizon=8, cost=COST)
    before = estimate_cost(model, policy, setup, _generator(9)).item()
    log = optimise_policy(model, policy, setup, 30, 0.05, _generator(1), dropout=0.1)
    after = estimate_cost(model, policy, setup, _generator(9)).item()
    assert len(log.costs) == len(log.step_seconds) == 30 and log.resets == 0
    assert after < before


def test_the_policy_kept_is_the_lowest_monitoring_check(model):
    """An over-large learning rate makes Ĵ jump about; the policy returned is the one of
    the lowest check, re-evaluated on the checks' fixed particles."""
    policy = _policy(10, seed=2)
    setup = RolloutSetup((0.0,) * 4, (0.01,) * 4, particles=10, horizon=8, cost=COST)
    log = optimise_policy(model, policy, setup, 40, 2.0, _generator(4), dropout=0.2,
                          monitoring=Monitoring(check_every=5, patience=None))
    steps, values = zip(*log.checks)
    assert steps == tuple(range(0, 41, 5)) and len(log.costs) == 40
    assert log.kept_step == steps[int(np.argmin(values))]
    check_seed = int(torch.randint(2 ** 62, (1,), generator=_generator(4)))
    again = estimate_cost(model, policy, setup, _generator(check_seed)).item()
    assert again == pytest.approx(min(values), rel=1e-12)


def test_the_optimisation_stops_after_patience_steps_without_a_new_lowest(model):
    policy = _policy(10, seed=2)
    setup = RolloutSetup((0.0,) * 4, (0.01,) * 4, particles=10, horizon=8, cost=COST)
    log = optimise_policy(model, policy, setup, 100, 0.0, _generator(4),       # Ĵ never falls
                          monitoring=Monitoring(check_every=10, patience=30, plateau=None))
    assert len(log.costs) == 30 and log.kept_step == 0 and log.checks[-1][0] == 30


@pytest.mark.parametrize("restart_above, runs", [(None, 1), (1.0, 1), (0.0, 3)])
def test_an_optimisation_that_would_stop_above_restart_above_starts_a_new_run(model, restart_above, runs):
    """Ĵ never falls (learning rate 0): without `restart_above`, or with every Ĵ below it,
    the optimisation stops at step 30; with every Ĵ above it, a new run from a
    re-initialised policy starts at step 30 and, 30 steps after its first check at 40,
    at 70; the lowest of all is kept."""
    policy = _policy(10, seed=2)
    setup = RolloutSetup((0.0,) * 4, (0.01,) * 4, particles=10, horizon=8, cost=COST)
    log = optimise_policy(model, policy, setup, 100, 0.0, _generator(4),
                          monitoring=Monitoring(check_every=10, patience=30, plateau=None,
                                                restart_above=restart_above))
    assert log.runs == runs and log.restarts == 0
    assert len(log.costs) == (30 if runs == 1 else 100)
    steps, values = zip(*log.checks)
    assert log.kept_step == steps[int(np.argmin(values))]
    if runs > 1:
        assert len(set(values)) > 1                      # each run's policy is another draw


def test_a_policy_stuck_on_the_cost_plateau_is_reinitialised_instead_of_stopping(model):
    """From hanging, no particle nears upright in 8 steps: Ĵ ≈ H + 1, its maximum, and
    every `patience` steps the policy is drawn afresh, even when Ĵ crept down, until the
    steps run out (the same run without `plateau` stops at step 30, test above)."""
    policy = _policy(10, seed=2)
    before = policy.centers.detach().clone()
    setup = RolloutSetup((0.0,) * 4, (0.01,) * 4, particles=10, horizon=8, cost=COST)
    log = optimise_policy(model, policy, setup, 100, 0.0, _generator(4),
                          monitoring=Monitoring(check_every=10, patience=30, plateau=0.95))
    assert min(value for _, value in log.checks) > 0.95 * (setup.horizon + 1)
    assert log.restarts == 3 and len(log.costs) == 100 and log.resets == 0
    steps, values = zip(*log.checks)
    assert log.kept_step == steps[int(np.argmin(values))]
    assert log.kept_step == 0 or not torch.equal(before, policy.centers)


class _NaNModel:
    """A model whose every prediction is NaN."""

    space = SPACE

    def step(self, states, forces, noise, features=None):
        return states * float("nan") + forces


def test_a_nan_rollout_is_redrawn_then_the_policy_reinitialised_with_warnings():
    policy = _policy(4, seed=0)
    before = policy.centers.detach().clone()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = optimise_policy(_NaNModel(), policy, SETUP, 1, 0.01, _generator(0))
    messages = [str(w.message) for w in caught]
    assert any("drawing the particles again" in m for m in messages)
    assert any("re-initialising the policy" in m for m in messages)
    assert log.resets == 1 and log.costs == []
    assert not torch.equal(before, policy.centers)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_initial_policy_pushes_a_few_newtons_both_ways_over_the_visited_states(seed):
    """Random forces visit |q1| ≲ 1 m, any angle, |q̇1| ≲ 2.5 m/s, |q̇2| ≲ 10 rad/s: there
    the initial policy's forces span a few newtons, of both signs, far from saturation."""
    rng = np.random.default_rng(seed)
    states = torch.tensor(rng.uniform([-1.0, -np.pi, -2.5, -10.0], [1.0, np.pi, 2.5, 10.0], (2000, 4)))
    forces = _policy(100, seed=seed)(states)
    assert 2.0 < forces.std() < 7.0
    assert forces.min() < -4.0 and forces.max() > 4.0
    assert (forces.abs() > 9.5).double().mean() < 0.15


def test_two_positions_two_inputs_each_squashed_to_its_limit_and_rolled_out():
    """A 2-link arm layout (both angles wrap, two torques): the policy's inputs stay in
    their own limits, the model learns one GP per velocity and the gradient reaches θ."""
    space = StateSpace((True, True), inputs=2)
    rng = np.random.default_rng(5)
    x, u = [np.zeros(4)], rng.uniform(-1, 1, (20, 2)) * [3.0, 1.0]
    for k in range(20):
        q, v = x[-1][:2], x[-1][2:]
        delta = 0.1 * np.array([u[k, 0] - 9.8 * np.sin(q[0]), u[k, 1] - 4.0 * np.sin(q[0] + q[1])])
        x.append(np.concatenate([q + 0.1 * (v + 0.5 * delta), v + delta]))
    model = SpeedIntegrationModel(space, "rbf+mpk", mpk_degree=1).fit([np.array(x)], [u], max_iter=20)
    assert model.gp_.X_.shape == (20, 8) and model.gp_.alpha_.shape[0] == 2
    policy = RBFPolicy(space, 10, [3.0, 1.0], [1.0, 1.0, 5.0, 5.0], seed=1)
    with torch.no_grad():
        policy.weights.mul_(100.0)
        inputs = policy(torch.tensor(rng.normal(0, 2, (300, 4))))
    assert inputs.shape == (300, 2)
    np.testing.assert_allclose(inputs.abs().max(0).values.numpy(), [3.0, 1.0], rtol=1e-3)
    cost = SaturatingCost(space, [np.pi, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0])
    value = estimate_cost(model, policy, RolloutSetup((0.0,) * 4, (0.1,) * 4, 5, 4, cost), _generator(0))
    value.backward()
    assert torch.isfinite(value) and policy.weights.grad.abs().sum() > 0
