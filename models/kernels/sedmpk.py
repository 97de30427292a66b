"""The Smooth Exponentially Decaying MPK, SED-MPK (6.29)-(6.30).

k(u, u') = ρ Π_{p=1..i} uᵀ Σ_p u',  Σ_p(j, l) = exp(-α_p |j - l|) exp(-β_p (j + l)),
for lag indices j, l = 0..m (the thesis writes 1-based |i-1+j-1|). Σ_p is positive
definite: a first-order (Ornstein-Uhlenbeck) correlation rescaled by exp(-β_p j) on both
sides. With ``shared=True`` every factor has the same α, β (the case (6.35) that the
thesis runs); otherwise α_p and β_p follow the hierarchy of (6.28). ρ is the ρ_i of
(6.30). Shapes: u1 (N, m+1), u2 (M, m+1) → (N, M); ``diag`` → (N,).
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from robogp.models.arrays import TensorLike
from robogp.models.kernels.base import Kernel, positive, raw_parameter
from robogp.models.kernels.polynomial import _check_degree


class SEDMPK(Kernel):
    """SED-MPK of `degree` i on `input_dim` = m + 1 lag columns."""

    def __init__(self, input_dim: int, degree: int, alpha: TensorLike = 0.5, beta: TensorLike = 0.05,
                 variance: TensorLike = 1.0,
                 shared: bool = True, active: Sequence[int] | None = None):
        super().__init__(active)
        self.input_dim, self.degree = int(input_dim), _check_degree(degree)
        self.shared = bool(shared)
        factors = 1 if self.shared else self.degree
        self.raw_alpha = raw_parameter(alpha, (factors,), "alpha")
        self.raw_beta = raw_parameter(beta, (factors,), "beta")
        self.raw_variance = raw_parameter(variance, (), "variance")

    @property
    def variance(self) -> torch.Tensor:
        return positive(self.raw_variance)

    def decay_rates(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(α_p, β_p), each (factors,), by the backward cumulative sum of (6.28)."""
        def cumulative(raw: torch.Tensor) -> torch.Tensor:
            return torch.flip(torch.cumsum(torch.flip(positive(raw), [0]), 0), [0])
        return cumulative(self.raw_alpha), cumulative(self.raw_beta)

    def lag_covariances(self) -> torch.Tensor:
        """Σ_p (factors, m+1, m+1) of (6.29b)."""
        lags = torch.arange(self.input_dim, dtype=self.raw_alpha.dtype, device=self.raw_alpha.device)
        gap = (lags[:, None] - lags[None, :]).abs()
        total = lags[:, None] + lags[None, :]
        alpha, beta = self.decay_rates()
        return torch.exp(-alpha[:, None, None] * gap - beta[:, None, None] * total)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        covariances = self.lag_covariances()
        result = None
        for p in range(self.degree):
            sigma = covariances[0 if self.shared else p]
            factor = ((x1 @ sigma) * x1).sum(-1) if diag else (x1 @ sigma) @ x2.T
            result = factor if result is None else result * factor
        return self.variance * result

    def _spec_args(self) -> dict[str, Any]:
        return {"input_dim": self.input_dim, "degree": self.degree, "shared": self.shared}
