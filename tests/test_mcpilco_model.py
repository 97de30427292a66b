"""MC-PILCO model pieces: the cost's closed form, trial metrics, the batched GP posterior,
and the speed-integration model (5.9) on data whose transition is known."""

import math

import numpy as np
import pytest
import torch

from robogp.models.gp import ExactGP
from robogp.models.kernels import MPK, RBF
from robogp.models.mcpilco import SpeedIntegrationModel, model_inputs, swing_up_cost, trial_metrics
from robogp.models.mcpilco.dynamics import MIN_NOISE_STD, FusedPosterior, training_set

PERIOD = 0.1
# Δq̇ = A x̃ with x̃ = [q1, q̇1, q̇2, cos q2, sin q2, u]: a transition the model can learn exactly.
A = np.array([[0.0, -0.02, 0.0, 0.0, 0.3, 0.15],
              [0.0, 0.03, -0.01, 0.0, -2.0, -0.2]])


def _known_trials(count=3, steps=30, seed=0):
    """Trials of the linear-in-features velocity change, positions integrated by (5.9)."""
    rng = np.random.default_rng(seed)
    states, forces = [], []
    for _ in range(count):
        x = [rng.normal(0, 0.3, 4)]
        u = rng.uniform(-10, 10, steps)
        for k in range(steps):
            q, v = x[-1][:2], x[-1][2:]
            delta = A @ model_inputs(torch.tensor(x[-1]), torch.tensor(u[k])).numpy()
            x.append(np.concatenate([q + PERIOD * (v + 0.5 * delta), v + delta]))
        states.append(np.array(x))
        forces.append(u)
    return states, forces


def test_cost_matches_its_closed_form_at_known_states():
    states = torch.tensor([[0.0, math.pi, 0, 0], [0.0, -math.pi, 3, 1], [0.0, 0.0, 0, 0],
                           [1.5, math.pi, 0, 0], [0.3, 2.0, 0, 0]], dtype=torch.float64)
    expected = [0.0, 0.0, 1 - math.exp(-math.pi ** 2), 1 - math.exp(-1.0),
                1 - math.exp(-(0.3 / 1.5) ** 2 - (2.0 - math.pi) ** 2)]
    np.testing.assert_allclose(swing_up_cost(states).numpy(), expected, atol=1e-15)


def test_trial_metrics_count_the_last_second_upright_within_ten_degrees():
    q2 = np.concatenate([np.zeros(20), np.full(11, math.pi - math.radians(9))])
    states = np.zeros((31, 4))
    states[:, 1], states[:, 0] = q2, 0.2
    metrics = trial_metrics(states, PERIOD)
    assert metrics.success and metrics.time_up == pytest.approx(1.1)
    assert metrics.cart_distance == pytest.approx(0.2)
    states[25, 1] = -math.pi + math.radians(11)                # one sample out of tolerance
    assert not trial_metrics(states, PERIOD).success
    states[25, 1] = -math.pi - math.radians(5)                 # −π is upright too
    assert trial_metrics(states, PERIOD).success
    with pytest.raises(ValueError, match=r"\(T\+1, 4\)"):
        trial_metrics(np.zeros((31, 3)), PERIOD)


def test_gp_posterior_equals_predict_and_differentiates_inputs_only():
    rng = np.random.default_rng(1)
    X, Y = rng.uniform(-1, 1, (25, 3)), rng.normal(size=(25, 2))
    gp = ExactGP(RBF(3) + MPK(3, 2, increments=0.1, inhomogeneous=True)).fit(X, Y, max_iter=20)
    for parameter in gp.hyper_.parameters():
        parameter.grad = None                                  # training left its gradients
    xq = torch.tensor(rng.uniform(-1.5, 1.5, (7, 3)), requires_grad=True)
    mean, var = gp.posterior(xq)
    ref_mean, ref_var = gp.predict(xq.detach().numpy())
    np.testing.assert_allclose(mean.detach().numpy(), ref_mean, atol=1e-10)
    np.testing.assert_allclose(var.detach().numpy(), ref_var, atol=1e-10)
    mean[:, 1].sum().backward()
    np.testing.assert_allclose(xq.grad.numpy(), gp.mean_gradient(xq.detach().numpy())[:, 1], atol=1e-10)
    assert all(p.grad is None for p in gp.hyper_.parameters())


@pytest.mark.parametrize("kernel", ["rbf+mpk", "rbf"])
def test_fused_posterior_equals_the_gp_posterior_and_its_input_gradient(kernel):
    states, forces = _known_trials(count=2)
    model = SpeedIntegrationModel(kernel, mpk_degree=2, period=PERIOD).fit(states, forces, max_iter=30)
    rng = np.random.default_rng(3)
    xq = torch.tensor(np.column_stack([rng.normal(0, 1, (9, 5)), rng.uniform(-10, 10, 9)]),
                      requires_grad=True)
    fused, reference = FusedPosterior(model.gp_)(xq), model.gp_.posterior(xq)
    for ours, theirs in zip(fused, reference):
        torch.testing.assert_close(ours, theirs, rtol=1e-9, atol=1e-10)
    grads = [torch.autograd.grad((m * torch.tensor([1.0, -2.0]) + v).sum(), xq)[0]
             for m, v in (fused, reference)]
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-8, atol=1e-9)


def test_speed_integration_predicts_a_known_transition_in_one_step():
    states, forces = _known_trials()
    model = SpeedIntegrationModel("rbf+mpk", mpk_degree=1, period=PERIOD).fit(states, forces, max_iter=100)
    test_states, test_forces = _known_trials(count=1, seed=7)
    mean, var = model.predict(test_states[0][:-1], test_forces[0])
    assert mean.shape == (30, 4) and var.shape == (30, 2)
    velocity_scale = np.abs(np.diff(test_states[0][:, 2:], axis=0)).mean()
    assert np.abs(mean - test_states[0][1:]).max() < 0.02 * velocity_scale


def test_step_integrates_positions_with_the_sampled_velocity_change():
    states, forces = _known_trials(count=1)
    model = SpeedIntegrationModel("rbf", period=PERIOD).fit(states, forces, max_iter=10)
    x = torch.tensor(states[0][:5])
    u = torch.tensor(forces[0][:5])
    noise = torch.randn(5, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    mean, var = model.velocity_change(x, u)
    delta = mean + var.sqrt() * noise
    nxt = model.step(x, u, noise)
    torch.testing.assert_close(nxt[:, 2:], x[:, 2:] + delta)
    torch.testing.assert_close(nxt[:, :2], x[:, :2] + PERIOD * x[:, 2:] + 0.5 * PERIOD * delta)


def test_training_set_targets_are_velocity_changes_and_bad_shapes_are_named():
    states, forces = _known_trials(count=2, steps=10)
    inputs, targets = training_set(states, forces)
    assert inputs.shape == (20, 6) and targets.shape == (20, 2)
    np.testing.assert_allclose(targets[:10].numpy(), np.diff(states[0][:, 2:], axis=0))
    with pytest.raises(ValueError, match=r"states\[0\], forces\[0\]"):
        training_set([states[0]], [forces[0][:-1]])
    with pytest.raises(ValueError, match="NaN"):
        training_set([np.full((11, 4), np.nan)], [forces[0]])
    with pytest.raises(ValueError, match="kernel"):
        SpeedIntegrationModel("matern")
    with pytest.raises(ValueError, match="not fitted"):
        SpeedIntegrationModel().predict(states[0][:-1], forces[0])


def test_the_noise_floor_holds_on_one_short_noiseless_trial(tmp_path):
    states, forces = _known_trials(count=1)
    free = SpeedIntegrationModel("rbf", period=PERIOD, min_noise_std=0.0).fit(states, forces, max_iter=60)
    floored = SpeedIntegrationModel("rbf", period=PERIOD).fit(states, forces, max_iter=60)
    assert (free.gp_.noise_std_ < 1e-3).all()                        # the collapse the floor prevents
    assert (floored.gp_.noise_std_ >= MIN_NOISE_STD).all()
    floored.save(tmp_path / "model.pt")
    assert SpeedIntegrationModel.load(tmp_path / "model.pt", "rbf", period=PERIOD).min_noise_std == MIN_NOISE_STD
