"""The RBF kernel (1.3): k(x, x') = λ exp(-½ (x - x')ᵀ Σ⁻¹ (x - x')).

Σ is either diagonal, Σ = diag(ℓ²) with one lengthscale ℓ_d per input (ARD), or full,
Σ = L Lᵀ with L lower triangular and a positive diagonal (§1.3). Shapes: x1 (N, d),
x2 (M, d) → (N, M); ``diag=True`` → (N,).
"""

from __future__ import annotations

from typing import Any, Sequence

import torch
from torch import nn

from robogp.models.arrays import DEFAULT_DTYPE, TensorLike
from robogp.models.kernels.base import Kernel, positive, raw_parameter


class RBF(Kernel):
    """Squared-exponential kernel on `input_dim` columns; ``covariance="diagonal" | "cholesky"``."""

    def __init__(self, input_dim: int, lengthscales: TensorLike = 1.0, variance: TensorLike = 1.0,
                 covariance: str = "diagonal", active: Sequence[int] | None = None):
        super().__init__(active)
        if covariance not in ("diagonal", "cholesky"):
            raise ValueError(f"covariance must be 'diagonal' or 'cholesky', got {covariance!r}")
        self.input_dim = int(input_dim)
        self.covariance = covariance
        self.raw_variance = raw_parameter(variance, (), "variance")
        self.raw_lengthscales = raw_parameter(lengthscales, (self.input_dim,), "lengthscales")
        if covariance == "cholesky":  # strictly lower part of L; its diagonal is the lengthscales
            self.offdiagonal = nn.Parameter(torch.zeros(self.input_dim * (self.input_dim - 1) // 2,
                                                        dtype=DEFAULT_DTYPE))

    @property
    def variance(self) -> torch.Tensor:
        return positive(self.raw_variance)

    @property
    def lengthscales(self) -> torch.Tensor:
        return positive(self.raw_lengthscales)

    def cholesky_factor(self) -> torch.Tensor:
        """L (d, d) with Σ = L Lᵀ; diagonal (the lengthscales) when covariance is diagonal."""
        factor = torch.diag(self.lengthscales)
        if self.covariance == "cholesky":
            rows, cols = torch.tril_indices(self.input_dim, self.input_dim, offset=-1)
            factor = factor.index_put((rows, cols), self.offdiagonal)
        return factor

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        if diag:
            return self.variance.expand(x1.shape[0])
        z1, z2 = self._whiten(x1), self._whiten(x2)
        squared = (z1 ** 2).sum(-1)[:, None] + (z2 ** 2).sum(-1)[None, :] - 2.0 * z1 @ z2.T
        return self.variance * torch.exp(-0.5 * squared.clamp_min(0.0))

    def _whiten(self, x: torch.Tensor) -> torch.Tensor:
        """L⁻¹ x for each row, so that ‖z - z'‖² = (x - x')ᵀ Σ⁻¹ (x - x')."""
        if self.covariance == "diagonal":
            return x / self.lengthscales
        return torch.linalg.solve_triangular(self.cholesky_factor(), x.T, upper=False).T

    def _spec_args(self) -> dict[str, Any]:
        return {"input_dim": self.input_dim, "covariance": self.covariance}
