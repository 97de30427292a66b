"""The Geometrically Inspired Polynomial kernel (3.11) and its input map (3.8).

Under the rigid-body model every joint torque is a polynomial in
x̄ = [q_c, q_s, q_p, q̇_v, q̈] (Proposition 3.3.1): q_c, q_s the cosines and sines of the
revolute joints, q_p the prismatic positions, q̇_v the n(n+1)/2 products q̇_i q̇_j (i ≤ j).
GIP is the product of inhomogeneous MPKs (3.10): one of degree 2 on [cos q_b, sin q_b]
for each revolute joint b, one of degree 2 on q_b for each prismatic joint, and one of
degree 1 on [q̈, q̇_v]. Shapes: q, qd, qdd (N, n) → x̄ (N, 2 N_r + N_p + n(n+1)/2 + n).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from robogp.models.arrays import DEFAULT_DTYPE, Array, TensorLike
from robogp.models.dynamics.gip_gram import GIPProduct
from robogp.models.kernels import MPK, Kernel

JOINT_TYPES = ("revolute", "prismatic")


def check_joint_types(joint_types: Sequence[str]) -> tuple[str, ...]:
    """The joint types as a tuple; ValueError unless each is "revolute" or "prismatic"."""
    types = tuple(joint_types)
    if not types or any(kind not in JOINT_TYPES for kind in types):
        raise ValueError(f"joint_types: expected a non-empty list of {JOINT_TYPES}, got {list(types)}")
    return types


def velocity_products(qd: torch.Tensor) -> torch.Tensor:
    """q̇_v: the products q̇_i q̇_j for i ≤ j, row by row (N, n(n+1)/2)."""
    rows, cols = torch.triu_indices(qd.shape[1], qd.shape[1])
    return qd[:, rows] * qd[:, cols]


def gip_features(q: TensorLike, qd: TensorLike, qdd: TensorLike,
                 joint_types: Sequence[str]) -> Array:
    """x̄ of (3.8): [cos q_r, sin q_r, q_p, q̇_v, q̈] for q, q̇, q̈ (N, n) [rad or m, per s,
    per s²]; torch (kept differentiable) or numpy (computed in numpy), answered in the
    kind of q."""
    types = check_joint_types(joint_types)
    revolute = [i for i, kind in enumerate(types) if kind == "revolute"]
    prismatic = [i for i, kind in enumerate(types) if kind == "prismatic"]
    if not isinstance(q, torch.Tensor):
        position, velocity, acceleration = (np.asarray(v, dtype=np.float64) for v in (q, qd, qdd))
        rows, cols = np.triu_indices(velocity.shape[1])
        angles = position[:, revolute]
        return np.concatenate([np.cos(angles), np.sin(angles), position[:, prismatic],
                               velocity[:, rows] * velocity[:, cols], acceleration], axis=1)
    position, velocity, acceleration = (torch.as_tensor(v, dtype=DEFAULT_DTYPE) for v in (q, qd, qdd))
    angles = position[:, revolute]
    return torch.cat([torch.cos(angles), torch.sin(angles), position[:, prismatic],
                      velocity_products(velocity), acceleration], dim=1)


def gip_kernel(joint_types: Sequence[str], position_increments: TensorLike = 0.5,
               dynamics_increments: TensorLike = 1.0) -> Kernel:
    """The GIP kernel (3.11) on the columns of `gip_features` for these joint types, as a
    `GIPProduct` (the fast Gram matrix of a `Product` of MPKs).

    position_increments: initial a_p of the degree-2 MPKs; dynamics_increments: of the
    degree-1 MPK on [q̈, q̇_v] (constant weight first, as in `MPK`).
    """
    types = check_joint_types(joint_types)
    n = len(types)
    n_r = sum(kind == "revolute" for kind in types)
    n_p = n - n_r
    factors = [MPK(2, 2, position_increments, inhomogeneous=True, active=[b, n_r + b])
               for b in range(n_r)]
    factors += [MPK(1, 2, position_increments, inhomogeneous=True, active=[2 * n_r + b])
                for b in range(n_p)]
    start = 2 * n_r + n_p
    width = n * (n + 1) // 2 + n
    factors.append(MPK(width, 1, dynamics_increments, inhomogeneous=True,
                       active=list(range(start, start + width))))
    return GIPProduct(*factors)


def gip_feature_count(joint_types: Sequence[str]) -> int:
    """γ = 2 N_r + N_p + n(n+1)/2 + n, the width of x̄."""
    types = check_joint_types(joint_types)
    n = len(types)
    return n + sum(kind == "revolute" for kind in types) + n * (n + 1) // 2 + n
