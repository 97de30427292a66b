"""Per-joint terms that the rigid-body regressor Φ^d leaves out: the drive and joint friction.

The UR10 model of §3.4.2, K_eq i = B_eq(q) q̈ + C q̇ + g + F_v q̇ + F_c sign(q̇), adds to
(3.1) the reflected rotor inertia K_r² B_m q̈ (B_eq = B + K_r² B_m) and the kinetic
friction of (4.5)-(4.6), both linear in their coefficients and each acting on its own
joint. sign(q̇) is smoothed to tanh(q̇ / σ_v), σ_v = 10⁻² rad/s (the quasi-static
threshold of §4.4.2): a stuck joint (|q̇| ≪ σ_v) then predicts no kinetic friction
instead of ±F_c at random. Shapes: q̇, q̈ (N, n).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from robogp.models.dynamics.regressor import RigidBodyRegressor

VELOCITY_SCALE = 1e-2       # σ_v [rad/s] (m/s for a prismatic joint)
TERMS_PER_JOINT = 3         # q̈_i (rotor inertia), q̇_i (viscous), tanh(q̇_i / σ_v) (Coulomb)


def friction_features(qd: torch.Tensor, velocity_scale: float = VELOCITY_SCALE) -> torch.Tensor:
    """[q̇, tanh(q̇ / σ_v)] (N, 2n): the viscous and Coulomb features of every joint."""
    return torch.cat([qd, torch.tanh(qd / velocity_scale)], dim=1)


def with_joint_terms(phi: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor,
                     velocity_scale: float = VELOCITY_SCALE) -> torch.Tensor:
    """Φ^d (N, n, P) extended to (N, n, P + 3n): joint i's row gains [q̈_i, q̇_i,
    tanh(q̇_i / σ_v)] in columns P + 3i … P + 3i + 2 (zeros elsewhere), so that the
    parameters are [π, J_1, F_v1, F_c1, …, J_n, F_vn, F_cn]."""
    count, n = qd.shape
    terms = torch.stack([qdd, qd, torch.tanh(qd / velocity_scale)], dim=2)      # (N, n, 3)
    blocks = torch.zeros(count, n, n, TERMS_PER_JOINT, dtype=phi.dtype)
    blocks[:, torch.arange(n), torch.arange(n)] = terms
    return torch.cat([phi, blocks.reshape(count, n, n * TERMS_PER_JOINT)], dim=2)


def regressor_matrix(regressor: RigidBodyRegressor, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor,
                     joint_terms: bool = False) -> torch.Tensor:
    """Φ^d (N, n, P) of a `RigidBodyRegressor` at float64 tensors (N, n), extended by
    `with_joint_terms` when `joint_terms`."""
    phi = torch.as_tensor(regressor(q.numpy(), qd.numpy(), qdd.numpy()), dtype=q.dtype)
    return with_joint_terms(phi, qd, qdd) if joint_terms else phi
