"""Exact GP regression: ``ExactGP(kernel, noise_std=0.1, device=None)``."""

from robogp.models.gp.exact import ExactGP
from robogp.models.gp.linalg import NotPositiveDefiniteError

__all__ = ["ExactGP", "NotPositiveDefiniteError"]
