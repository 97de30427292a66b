"""The kinematic controller of thesis §2.5.4 on a learned forward-kinematics model.

(2.24): q_des ← q_des − ν ∇_q e_p, e_p = ‖p* − p̂(q_des)‖ with p = [x, y, z, γ, β, α]
[m, rad], angle differences wrapped to [−π, π). A step that would increase e_p is not
taken and ν is halved instead, so the iteration settles rather than oscillating about
the minimum. Beside it, an option: the damped least-squares (Levenberg–Marquardt) step
Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ (p* − p̂(q_des)) on the model's Jacobian J = ∂p̂/∂q, scaled so
that no joint moves more than ν [rad or m] an update; (2.24) mixes metres and radians in
one norm and crawls along its valleys (on the UR10 demo it stalled at e_p ≈ 0.1 after 30
steps), the least-squares step reaches the target's basin at ν per update and then
converges quadratically.

(2.24) from a fixed start can settle in a local minimum of e_p (the thesis names them as
a limit of the controller). `solve_from_starts` runs it from the start and from the
configurations of the recorded samples whose poses lie nearest the target
(`nearest_samples`), and keeps the lowest e_p: the data the model was learned from are
initial guesses to hand.

A learned model is off by its error at the target (the camera's noise in its training
poses, mostly along the viewing ray): the iteration converges on the model, not on the
arm. With camera feedback the controller corrects the model by what the camera
measures: once the arm rests, the offset b = p_meas − p̂(q) (`measured_offset`) at the
configuration q it rests at is taken as the model's local error, and the iteration goes on
towards p* − b, so that it ends where the camera sees the target reached (to the camera's
own error there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from numpy.typing import ArrayLike

from robogp.models.arrays import DEFAULT_DTYPE

from .poses import rotation_to_ypr, wrap_angle

if TYPE_CHECKING:
    from .forward import GPForwardKinematics


@dataclass(frozen=True)
class ControllerConfig:
    """step: ν of (2.24) [rad² per unit of e_p], or with `damping` the largest joint change
    of a least-squares step [rad or m]; damping: λ [m, rad] of the damped least-squares step
    (None: the gradient step (2.24)); tolerance: stop when e_p is below it [m, rad];
    min_step: stop when ν has been halved below it; max_iterations: of `solve_joint_positions`;
    starts: how many of the model's training samples nearest a new target (`nearest_samples`)
    the controller block may start from, beside the present q (`best_start`; 0: from q);
    rest_tolerance: with camera feedback (the block given a marker), the arm counts as at
    rest when no joint has moved more than this between two updates [rad or m], and the
    camera's pose then corrects the model (module docstring); the camera's frame is paired
    with q interpolated between the two updates (5 mrad an update: the camera's tag often
    flickers out as the arm settles, so the offset is taken while it still creeps)."""

    step: float = 0.05
    damping: float | None = None
    tolerance: float = 1e-3
    min_step: float = 1e-6
    max_iterations: int = 500
    starts: int = 0
    rest_tolerance: float = 5e-3


def pose_vector_of(X: ArrayLike) -> np.ndarray:
    """[x, y, z, γ, β, α] (6,) [m, rad] of a pose X (4, 4)."""
    X = np.asarray(X, dtype=np.float64)
    if X.shape != (4, 4) or not np.isfinite(X).all():
        raise ValueError(f"target pose: expected a finite (4, 4) transform, got shape {X.shape}")
    return np.concatenate([X[:3, 3], rotation_to_ypr(X[:3, :3])])


def pose_error(fk: GPForwardKinematics, q: np.ndarray, p_target: np.ndarray) -> tuple[float, np.ndarray]:
    """e_p [m, rad] at q (J,) and its gradient ∇_q e_p (J,) through the model `fk`."""
    q_t = torch.as_tensor(q, dtype=DEFAULT_DTYPE)[None].requires_grad_(True)
    with torch.enable_grad():
        difference = torch.as_tensor(p_target, dtype=DEFAULT_DTYPE) - fk.pose_vector(q_t)[0]
        difference = torch.cat([difference[:3], torch.remainder(difference[3:] + np.pi, 2 * np.pi) - np.pi])
        error = torch.linalg.vector_norm(difference)
        (gradient,) = torch.autograd.grad(error, q_t)
    return float(error.detach()), gradient[0].numpy()


def pose_residual(fk: GPForwardKinematics, q: np.ndarray, p_target: np.ndarray) -> np.ndarray:
    """p* − p̂(q) (6,) [m, rad] through the model `fk`, angle differences wrapped to [−π, π)."""
    with torch.no_grad():
        pose = fk.pose_vector(torch.as_tensor(q, dtype=DEFAULT_DTYPE)[None])[0].numpy()
    difference = np.asarray(p_target, dtype=np.float64) - pose
    return np.concatenate([difference[:3], np.remainder(difference[3:] + np.pi, 2 * np.pi) - np.pi])


def measured_offset(fk: GPForwardKinematics, q: np.ndarray, X_measured: np.ndarray) -> np.ndarray:
    """b = p_meas − p̂(q) (6,) [m, rad]: the camera's pose X_measured (4, 4) of the modelled
    marker at q (J,) against the model's, angle differences wrapped to [−π, π)."""
    return pose_residual(fk, q, pose_vector_of(X_measured))


def least_squares_step(fk: GPForwardKinematics, q: np.ndarray, p_target: np.ndarray, damping: float,
                       max_change: float) -> np.ndarray:
    """Δq (J,) = Jᵀ (J Jᵀ + λ² I)⁻¹ (p* − p̂(q)) at q (J,), scaled down so that its largest
    entry is at most max_change [rad or m]; J (6, J) the model's Jacobian, λ = damping."""
    jacobian = fk.jacobian(np.asarray(q, dtype=np.float64)[None])[0]
    residual = pose_residual(fk, q, p_target)
    change = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping ** 2 * np.eye(6), residual)
    largest = np.abs(change).max()
    return change if largest <= max_change else change * (max_change / largest)


def kinematic_step(fk: GPForwardKinematics, q: np.ndarray, p_target: np.ndarray, step: float,
                   damping: float | None = None) -> tuple[np.ndarray, float, float]:
    """One update from q (J,): of (2.24), or with `damping` the least-squares step capped
    at `step` (module docstring); the new q, its e_p and the step to use next."""
    error, gradient = pose_error(fk, q, p_target)
    if damping is None:
        candidate = q - step * gradient
    else:
        candidate = q + least_squares_step(fk, q, p_target, damping, step)
    candidate_error, _ = pose_error(fk, candidate, p_target)
    if candidate_error > error:
        return q, error, step / 2
    return candidate, candidate_error, step


def solve_joint_positions(fk: GPForwardKinematics, q_start: ArrayLike, X_target: ArrayLike,
                          config: ControllerConfig = ControllerConfig()) -> tuple[np.ndarray, float, int]:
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


def nearest_samples(q_samples: ArrayLike, X_samples: ArrayLike, X_target: ArrayLike, count: int) -> np.ndarray:
    """The `count` rows of q_samples (N, J) whose poses X_samples (N, 4, 4) are nearest the
    pose X_target (4, 4) in the norm of e_p [m, rad], nearest first (N' ≤ count, J);
    samples with a non-finite pose (unseen markers) are skipped."""
    q_samples, X_samples = np.asarray(q_samples, dtype=np.float64), np.asarray(X_samples, dtype=np.float64)
    if q_samples.ndim != 2 or X_samples.shape != (q_samples.shape[0], 4, 4):
        raise ValueError(f"samples: expected q (N, J) and poses (N, 4, 4), got {q_samples.shape} "
                         f"and {X_samples.shape}")
    target = pose_vector_of(X_target)
    seen = np.flatnonzero(np.isfinite(X_samples).all(axis=(1, 2)))
    vectors = np.concatenate([X_samples[seen, :3, 3], rotation_to_ypr(X_samples[seen, :3, :3])], axis=1)
    difference = target - vectors
    difference[:, 3:] = wrap_angle(difference[:, 3:])
    order = np.argsort(np.linalg.norm(difference, axis=1), kind="stable")[:count]
    return q_samples[seen[order]]


def best_start(fk: GPForwardKinematics, q: ArrayLike, X_target: ArrayLike, count: int) -> np.ndarray:
    """Of q (J,) and the `count` training samples of `fk` (q_train_, poses_train_) whose
    poses lie nearest X_target (4, 4), the one of lowest e_p on the model (q first on ties)."""
    candidates = [np.asarray(q, dtype=np.float64)]
    if count > 0 and hasattr(fk, "q_train_"):
        candidates += list(nearest_samples(fk.q_train_, fk.poses_train_, X_target, count))
    target = pose_vector_of(X_target)
    errors = [pose_error(fk, candidate, target)[0] for candidate in candidates]
    return candidates[int(np.argmin(errors))].copy()


def solve_from_starts(fk: GPForwardKinematics, starts: ArrayLike, X_target: ArrayLike,
                      config: ControllerConfig = ControllerConfig()) -> tuple[np.ndarray, float, int, int]:
    """`solve_joint_positions` from each row of starts (S, J); the result of lowest e_p,
    the first on ties: (q (J,), e_p, iterations, index of its start)."""
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    if starts.shape[0] == 0:
        raise ValueError("starts: expected at least one configuration, got none")
    results = [solve_joint_positions(fk, start, X_target, config) for start in starts]
    best = min(range(len(results)), key=lambda index: results[index][1])
    return (*results[best], best)
