"""The Multiplicative Polynomial Kernel (6.24) with the hierarchical re-parametrisation (6.28).

Homogeneous:   k(x, x') = Π_{p=1..i} xᵀ Σ_p x'            (6.24)
Inhomogeneous: k(x, x') = Π_{p=1..i} (c_p + xᵀ Σ_p x')    (3.10)
Σ_p = diag(s_p) with s_i = a_i and s_p = s_{p+1} + a_p for p = i-1..1, every a_p > 0
(6.28), which orders the factors and removes the permutation symmetry of (6.24). The
inhomogeneous kernel is the homogeneous one on [1, x]: c_p is the weight of the constant
feature and follows the same hierarchy. Shapes: x1 (N, d), x2 (M, d) → (N, M); ``diag``
→ (N,).
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from robogp.models.arrays import TensorLike
from robogp.models.kernels.base import Kernel, positive, raw_parameter
from robogp.models.kernels.polynomial import _check_degree, weighted_inner


class MPK(Kernel):
    """MPK of `degree` i on `input_dim` columns; `increments` are the a_p (i, d [+1])."""

    def __init__(self, input_dim: int, degree: int, increments: TensorLike = 1.0,
                 inhomogeneous: bool = False,
                 active: Sequence[int] | None = None):
        super().__init__(active)
        self.input_dim, self.degree = int(input_dim), _check_degree(degree)
        self.inhomogeneous = bool(inhomogeneous)
        width = self.input_dim + self.inhomogeneous
        self.raw_increments = raw_parameter(increments, (self.degree, width), "increments")

    @property
    def increments(self) -> torch.Tensor:
        """a_p (i, d'), d' = d (+1 for the constant feature, first column, when inhomogeneous)."""
        return positive(self.raw_increments)

    @property
    def factor_weights(self) -> torch.Tensor:
        """The diagonals s_p of Σ_p (i, d'), by the backward cumulative sum (6.28)."""
        return torch.flip(torch.cumsum(torch.flip(self.increments, [0]), 0), [0])

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        if self.inhomogeneous:
            x1 = _with_constant_feature(x1)
            x2 = x1 if diag else _with_constant_feature(x2)
        result = None
        for weights in self.factor_weights:
            factor = weighted_inner(x1, x2, weights, diag)
            result = factor if result is None else result * factor
        return result

    def _spec_args(self) -> dict[str, Any]:
        return {"input_dim": self.input_dim, "degree": self.degree, "inhomogeneous": self.inhomogeneous}


def _with_constant_feature(x: torch.Tensor) -> torch.Tensor:
    return torch.cat([torch.ones_like(x[:, :1]), x], dim=1)
