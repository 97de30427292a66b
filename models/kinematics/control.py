"""The kinematic controller of thesis §2.5.4 on a learned forward-kinematics model.

(2.24): q_des ← q_des − ν ∇_q e_p, e_p = ‖p* − p̂(q_des)‖ with p = [x, y, z, γ, β, α]
[m, rad], angle differences wrapped to [−π, π). A step that would increase e_p is not
taken and ν is halved instead, so the iteration settles rather than oscillating about
the minimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from robogp.models.arrays import DEFAULT_DTYPE

from .poses import rotation_to_ypr


@dataclass(frozen=True)
class ControllerConfig:
    """step: ν of (2.24) [rad² per unit of e_p]; tolerance: stop when e_p is below it [m, rad];
    min_step: stop when ν has been halved below it; max_iterations: of `solve_joint_positions`."""

    step: float = 0.05
    tolerance: float = 1e-3
    min_step: float = 1e-6
    max_iterations: int = 500


def pose_vector_of(X) -> np.ndarray:
    """[x, y, z, γ, β, α] (6,) [m, rad] of a pose X (4, 4)."""
    X = np.asarray(X, dtype=np.float64)
    if X.shape != (4, 4) or not np.isfinite(X).all():
        raise ValueError(f"target pose: expected a finite (4, 4) transform, got shape {X.shape}")
    return np.concatenate([X[:3, 3], rotation_to_ypr(X[:3, :3])])


def pose_error(fk, q: np.ndarray, p_target: np.ndarray) -> tuple[float, np.ndarray]:
    """e_p [m, rad] at q (J,) and its gradient ∇_q e_p (J,) through the model `fk`."""
    q_t = torch.as_tensor(q, dtype=DEFAULT_DTYPE)[None].requires_grad_(True)
    with torch.enable_grad():
        difference = torch.as_tensor(p_target, dtype=DEFAULT_DTYPE) - fk.pose_vector(q_t)[0]
        difference = torch.cat([difference[:3], torch.remainder(difference[3:] + np.pi, 2 * np.pi) - np.pi])
        error = torch.linalg.vector_norm(difference)
        (gradient,) = torch.autograd.grad(error, q_t)
    return float(error.detach()), gradient[0].numpy()


def kinematic_step(fk, q: np.ndarray, p_target: np.ndarray, step: float) -> tuple[np.ndarray, float, float]:
    """One update of (2.24) from q (J,): the new q, its e_p and the step to use next."""
    error, gradient = pose_error(fk, q, p_target)
    candidate = q - step * gradient
    candidate_error, _ = pose_error(fk, candidate, p_target)
    if candidate_error > error:
        return q, error, step / 2
    return candidate, candidate_error, step


def solve_joint_positions(fk, q_start, X_target, config: ControllerConfig = ControllerConfig()):
    """Iterates (2.24) from q_start (J,) towards the pose X_target (4, 4) of the modelled marker.

    Returns (q (J,), e_p, iterations) at the tolerance, the minimum step or the iteration cap.
    """
    q = np.asarray(q_start, dtype=np.float64).copy()
    p_target, step = pose_vector_of(X_target), config.step
    error, gradient = pose_error(fk, q, p_target)
    for iteration in range(config.max_iterations):
        if error < config.tolerance or step < config.min_step:
            return q, error, iteration
        candidate = q - step * gradient
        candidate_error, candidate_gradient = pose_error(fk, candidate, p_target)
        if candidate_error > error:
            step /= 2
        else:
            q, error, gradient = candidate, candidate_error, candidate_gradient
    return q, error, config.max_iterations
