"""The linear kernel with a feature map (1.2), and the constant kernel.

Linear: k(x, x') = φ(x)ᵀ Σ φ(x'), Σ = diag(σ) with σ > 0, φ: (N, d) → (N, F) a torch
function (identity when None). Constant: k(x, x') = ρ0, the bias of (6.18) and (6.25).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import torch

from robogp.models.arrays import TensorLike
from robogp.models.kernels.base import Kernel, positive, raw_parameter

FeatureMap = Callable[[torch.Tensor], torch.Tensor]


class Linear(Kernel):
    """φ(x)ᵀ diag(σ) φ(x') with `num_features` positive weights σ."""

    def __init__(self, num_features: int, feature_map: FeatureMap | None = None,
                 variances: TensorLike = 1.0,
                 active: Sequence[int] | None = None):
        super().__init__(active)
        self.num_features = int(num_features)
        self.feature_map = feature_map
        self.raw_variances = raw_parameter(variances, (self.num_features,), "variances")

    @property
    def variances(self) -> torch.Tensor:
        return positive(self.raw_variances)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        phi = x if self.feature_map is None else self.feature_map(x)
        if phi.shape[-1] != self.num_features:
            raise ValueError(f"the feature map gives {phi.shape[-1]} features, "
                             f"expected num_features={self.num_features}")
        return phi

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        phi1 = self.features(x1)
        if diag:
            return (phi1 ** 2 * self.variances).sum(-1)
        return (phi1 * self.variances) @ self.features(x2).T

    def _spec_args(self) -> dict[str, Any]:
        if self.feature_map is not None:
            return super()._spec_args()
        return {"num_features": self.num_features}


class Constant(Kernel):
    """k(x, x') = ρ0 > 0 for every pair."""

    def __init__(self, value: TensorLike = 1.0, active: Sequence[int] | None = None):
        super().__init__(active)
        self.raw_value = raw_parameter(value, (), "value")

    @property
    def value(self) -> torch.Tensor:
        return positive(self.raw_value)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        shape = (x1.shape[0],) if diag else (x1.shape[0], x2.shape[0])
        return self.value.expand(shape)

    def _spec_args(self) -> dict[str, Any]:
        return {}
