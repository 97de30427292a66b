"""Polynomial kernels: the homogeneous PK (6.17) and the inhomogeneous IPK (6.23).

PK of degree i:  k(x, x') = (xᵀ Σ x')^i, Σ = diag(σ), σ > 0. The order-r Volterra
kernel (6.18) is Σ_{i=1..r} PK_i + Constant, each PK_i with its own Σ.
IPK of degree r: k(x, x') = ρ (1 + xᵀ Σ x')^r; ρ = 1 is (6.23), ρ > 0 lets the output
scale be learned. Shapes: x1 (N, d), x2 (M, d) → (N, M); ``diag=True`` → (N,).
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from robogp.models.arrays import TensorLike
from robogp.models.kernels.base import Kernel, positive, raw_parameter


def weighted_inner(x1: torch.Tensor, x2: torch.Tensor, weights: torch.Tensor, diag: bool) -> torch.Tensor:
    """x1ᵀ diag(weights) x2 for every pair (N, M), or for each row with itself (N,)."""
    if diag:
        return (x1 ** 2 * weights).sum(-1)
    return (x1 * weights) @ x2.T


class PK(Kernel):
    """Homogeneous polynomial kernel (xᵀ diag(σ) x')^degree on `input_dim` columns."""

    def __init__(self, input_dim: int, degree: int, weights: TensorLike = 1.0,
                 active: Sequence[int] | None = None):
        super().__init__(active)
        self.input_dim, self.degree = int(input_dim), _check_degree(degree)
        self.raw_weights = raw_parameter(weights, (self.input_dim,), "weights")

    @property
    def weights(self) -> torch.Tensor:
        return positive(self.raw_weights)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        return weighted_inner(x1, x2, self.weights, diag) ** self.degree

    def _spec_args(self) -> dict[str, Any]:
        return {"input_dim": self.input_dim, "degree": self.degree}


class IPK(Kernel):
    """Inhomogeneous polynomial kernel ρ (1 + xᵀ diag(σ) x')^degree."""

    def __init__(self, input_dim: int, degree: int, weights: TensorLike = 1.0, variance: TensorLike = 1.0,
                 active: Sequence[int] | None = None):
        super().__init__(active)
        self.input_dim, self.degree = int(input_dim), _check_degree(degree)
        self.raw_weights = raw_parameter(weights, (self.input_dim,), "weights")
        self.raw_variance = raw_parameter(variance, (), "variance")

    @property
    def weights(self) -> torch.Tensor:
        return positive(self.raw_weights)

    @property
    def variance(self) -> torch.Tensor:
        return positive(self.raw_variance)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        return self.variance * (1.0 + weighted_inner(x1, x2, self.weights, diag)) ** self.degree

    def _spec_args(self) -> dict[str, Any]:
        return {"input_dim": self.input_dim, "degree": self.degree}


def _check_degree(degree: int) -> int:
    if int(degree) != degree or degree < 1:
        raise ValueError(f"degree must be a positive integer, got {degree!r}")
    return int(degree)
