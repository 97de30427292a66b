"""Vertical rescaling (§1.3): g(x, x') = a(x) k(x, x') a(x').

`scale` maps inputs (N, D) to a(x) (N,) and sees the same columns as this kernel's
`active`; it is how the friction gate of §4.5 switches a kernel on at low speed.
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch

from robogp.models.kernels.base import Kernel


class VerticalRescaling(Kernel):
    """a(x) k(x, x') a(x') for a deterministic torch function a: (N, D) → (N,)."""

    def __init__(self, kernel: Kernel, scale: Callable[[torch.Tensor], torch.Tensor],
                 active: Sequence[int] | None = None):
        super().__init__(active)
        self.kernel = kernel
        self.scale = scale

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        a1 = self.scale(x1)
        if diag:
            return a1 ** 2 * self.kernel(x1, diag=True)
        return a1[:, None] * self.kernel(x1, x2) * self.scale(x2)[None, :]
