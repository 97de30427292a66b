"""Particle rollouts of a policy on the GP model (thesis §5.4.1–5.4.2), batched over particles.

Every random draw is a standard normal from the caller's generator, scaled and shifted
(the reparameterisation trick), so the expected cost (5.8) is differentiable w.r.t. the
policy parameters through the whole horizon.
"""

from __future__ import annotations

import torch

from robogp.models.arrays import DEFAULT_DTYPE, TensorLike
from robogp.models.mcpilco.dynamics import SpeedIntegrationModel
from robogp.models.mcpilco.policy import RBFPolicy


def initial_particles(mean: TensorLike, std: TensorLike, particles: int, generator: torch.Generator,
                      device: torch.device | str | None = None) -> torch.Tensor:
    """M particles (M, 2n) from N(mean, diag(std²)), mean and std (2n); `generator` is a
    CPU generator, the particles live on `device`."""
    mean = torch.as_tensor(mean, dtype=DEFAULT_DTYPE, device=device)
    std = torch.as_tensor(std, dtype=DEFAULT_DTYPE, device=device)
    noise = torch.randn(particles, mean.shape[-1], generator=generator, dtype=DEFAULT_DTYPE)
    return mean + std * noise.to(mean.device)


def rollout(model: SpeedIntegrationModel, policy: RBFPolicy, start: torch.Tensor, horizon: int,
            generator: torch.Generator, weight_mask: torch.Tensor | None = None
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """States (H+1, M, 2n) and inputs (H, M, m) of particles from `start` (M, 2n) over
    `horizon` steps: u = π(x), then x' sampled from the GP model (5.5). The policy and
    the model share each step's features φ(x)."""
    if policy.space != model.space:
        raise ValueError(f"policy, model: expected the same state space, got {policy.space} "
                         f"and {model.space}")
    noise = torch.randn(horizon, start.shape[0], start.shape[1] // 2, generator=generator,
                        dtype=DEFAULT_DTYPE)
    noise = noise.to(start.device)
    act = policy.on_features(weight_mask)
    states, forces = [start], []
    for t in range(horizon):
        features = policy.space.features(states[-1])
        forces.append(act(features))
        states.append(model.step(states[-1], forces[-1], noise[t], features))
    return torch.stack(states), torch.stack(forces)
