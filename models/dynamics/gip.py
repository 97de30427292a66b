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

from robogp.models.arrays import DEFAULT_DTYPE
from robogp.models.dynamics.gip_gram import GIPProduct
from robogp.models.gp import ExactGP
from robogp.models.kernels import MPK, Kernel, Linear, Product, Sum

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


def gip_features(q, qd, qdd, joint_types: Sequence[str]):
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


def gip_kernel(joint_types: Sequence[str], position_increments=0.5,
               dynamics_increments=1.0) -> Kernel:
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


class GIPMean:
    """The posterior mean Σ_n α_n k(x, x_n) of a fitted zero-mean ExactGP with a GIP
    kernel (`gip_kernel`, optionally plus a `Linear` term on other columns), for one
    query at a time in numpy, with no autograd.

    A factor of degree p on columns c is Π_s (w_s · [1, x_c] ⊙ [1, x_n,c]); expanded, it
    is linear in the monomials of degree ≤ p of [1, x_n,c] (6 for a revolute joint, 3
    for a prismatic one, 1 + width for q̈, q̇_v), whose values at the training rows are
    precomputed, so a query is a few small coefficient products per factor group, then
    a matrix product (P, M) × (M, N) and an in-place product of (P, N) arrays per
    factor: O(N P Σ_f M_f). The linear term's weights Σ_f Φ_fᵀ α are precomputed: O(F P).
    """

    def __init__(self, gp: ExactGP):
        parts = [_gip_parts(kernel) for kernel in gp.kernels_]                   # one per output
        X = gp.X_.detach().cpu().numpy()
        self._alpha = np.ascontiguousarray(gp.alpha_.detach().cpu().numpy())      # (P, N)
        groups: dict[tuple[int, int], list[int]] = {}
        for f, factor in enumerate(parts[0][0].kernels):
            groups.setdefault((factor.degree, len(factor.active)), []).append(f)
        self._groups = [_factor_group([[product.kernels[f] for product, _ in parts] for f in members], X)
                        for members in groups.values()]
        self._linear = None
        if parts[0][1] is not None:
            columns = list(parts[0][1].active)
            variances = np.stack([linear.variances.detach().cpu().numpy() for _, linear in parts])
            self._linear = (columns, variances * (self._alpha @ X[:, columns]))  # (P, F)

    @property
    def multiply_adds(self) -> int:
        """Multiply-adds of one query's products, P N Σ_f M_f: what no implementation of
        per-output kernels can skip (the linear term's F P aside)."""
        outputs = self._alpha.shape[0]
        return outputs * sum(monomials.size for _, _, monomials, _ in self._groups)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The mean (P,) at one input row x (D,)."""
        product = self._alpha.copy()
        for columns, symmetrise, monomials, weights in self._groups:
            count, _, outputs, width = weights.shape
            inputs = np.empty((count, width))
            inputs[:, 0] = 1.0
            inputs[:, 1:] = x[columns]
            scaled = weights * inputs[:, None, None, :]                          # (F, p, P, d+1)
            if symmetrise is None:
                coefficients = scaled[:, 0]
            else:                                  # (a·z)(b·z) on the monomials z_k z_l, k ≤ l
                outer = scaled[:, 0, :, :, None] * scaled[:, 1, :, None, :]
                coefficients = outer.reshape(count, outputs, width * width) @ symmetrise
            for f in range(count):
                product *= coefficients[f] @ monomials[f]                        # (P, N)
        mean = product.sum(axis=1)
        if self._linear is not None:
            columns, weights = self._linear
            mean += weights @ x[columns]
        return mean


def _gip_parts(kernel: Kernel) -> tuple[Product, Linear | None]:
    """The GIP product and the optional additive Linear term of a GIP estimator's kernel."""
    if isinstance(kernel, Product):
        return kernel, None
    if isinstance(kernel, Sum) and len(kernel.kernels) == 2 and isinstance(kernel.kernels[0], Product) \
            and isinstance(kernel.kernels[1], Linear) and kernel.kernels[1].feature_map is None:
        return kernel.kernels[0], kernel.kernels[1]
    raise ValueError(f"GIPMean: expected a GIP Product of MPKs, optionally + a Linear kernel, "
                     f"got {type(kernel).__name__}")


def _factor_group(factors: list[list[MPK]], X: np.ndarray):
    """Columns (F, d), the symmetrising matrix ((d+1)², M) that sums the products of
    coefficients onto the monomials of degree 2 (None for degree 1), training monomials
    (F, M, N) and weights (F, p, P, d + 1) of F factors of one degree and width, each
    given as its P per-output copies."""
    degree, width = factors[0][0].degree, len(factors[0][0].active) + 1
    if degree not in (1, 2) or not factors[0][0].inhomogeneous:
        raise ValueError(f"GIPMean: expected inhomogeneous MPKs of degree 1 or 2, got degree "
                         f"{degree}, inhomogeneous={factors[0][0].inhomogeneous}")
    columns = np.array([list(copies[0].active) for copies in factors])
    inputs = np.concatenate([np.ones((len(factors), X.shape[0], 1)),
                             X[:, columns].transpose(1, 0, 2)], axis=2)          # (F, N, d+1)
    weights = np.stack([np.stack([k.factor_weights.detach().cpu().numpy() for k in copies], axis=1)
                        for copies in factors])
    if degree == 1:
        return columns, None, np.ascontiguousarray(inputs.transpose(0, 2, 1)), weights
    rows, cols = np.triu_indices(width)
    symmetrise = np.zeros((width * width, rows.size))
    symmetrise[rows * width + cols, np.arange(rows.size)] = 1.0
    symmetrise[cols * width + rows, np.arange(rows.size)] = 1.0
    monomials = inputs[..., rows] * inputs[..., cols]
    return columns, symmetrise, np.ascontiguousarray(monomials.transpose(0, 2, 1)), weights
