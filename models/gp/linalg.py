"""Cholesky factorisation with growing jitter, and the GP solves built on it."""

from __future__ import annotations

import math

import torch

JITTER_START = 1e-10  # relative to the mean of the diagonal
JITTER_MAX = 1e-4
JITTER_GROWTH = 10.0


class NotPositiveDefiniteError(ValueError):
    """The Gram matrix stayed non positive definite after the largest jitter."""


def robust_cholesky(matrix: torch.Tensor) -> tuple[torch.Tensor, float]:
    """L with L Lᵀ = matrix + jitter·I, for (..., N, N); returns (L, relative jitter used).

    Tries no jitter first, then JITTER_START·mean(diag), growing ×10 up to JITTER_MAX;
    raises NotPositiveDefiniteError past that.
    """
    factor, info = torch.linalg.cholesky_ex(matrix)
    if not info.any():
        return factor, 0.0
    scale = matrix.diagonal(dim1=-2, dim2=-1).mean(-1).abs().clamp_min(1e-300)
    identity = torch.eye(matrix.shape[-1], dtype=matrix.dtype, device=matrix.device)
    jitter = JITTER_START
    while jitter <= JITTER_MAX:
        shifted = matrix + (jitter * scale)[..., None, None] * identity
        factor, info = torch.linalg.cholesky_ex(shifted)
        if not info.any():
            return factor, jitter
        jitter *= JITTER_GROWTH
    raise NotPositiveDefiniteError(
        f"the kernel matrix is not positive definite even with a jitter of {JITTER_MAX:g} × its "
        "mean diagonal; try a larger noise_std, rescaled inputs, or a kernel with fewer degeneracies")


def cholesky_solve(factor: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
    """(L Lᵀ)⁻¹ rhs for factor L (..., N, N) and rhs (..., N) or (..., N, K)."""
    if rhs.ndim == factor.ndim - 1:
        return torch.cholesky_solve(rhs[..., None], factor).squeeze(-1)
    return torch.cholesky_solve(rhs, factor)


class _GaussianNegativeLogLikelihood(torch.autograd.Function):
    """½ rᵀ K⁻¹ r + ½ log|K| + ½ N log 2π summed over the batch, for K (P, N, N), r (P, N).

    Backward by the closed form ∂/∂K = ½ (K⁻¹ − α αᵀ), ∂/∂r = α with α = K⁻¹ r
    (R&W eq. 5.9): one Cholesky inverse instead of differentiating through the
    factorisation, about three times cheaper at N = 1000.
    """

    @staticmethod
    def forward(ctx, gram, residual):
        factor, _ = robust_cholesky(gram)
        alpha = cholesky_solve(factor, residual)
        ctx.save_for_backward(factor, alpha)
        n = gram.shape[-1]
        return (0.5 * (residual * alpha).sum() + torch.log(factor.diagonal(dim1=-2, dim2=-1)).sum()
                + 0.5 * n * gram.shape[0] * math.log(2.0 * math.pi))

    @staticmethod
    def backward(ctx, grad_output):
        factor, alpha = ctx.saved_tensors
        grad_gram = grad_residual = None
        if ctx.needs_input_grad[0]:
            grad_gram = 0.5 * grad_output * (torch.cholesky_inverse(factor) - alpha[..., :, None] * alpha[..., None, :])
        if ctx.needs_input_grad[1]:
            grad_residual = grad_output * alpha
        return grad_gram, grad_residual


def gaussian_negative_log_likelihood(gram: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """−log N(residual; 0, gram) summed over the batch: gram (P, N, N), residual (P, N)."""
    return _GaussianNegativeLogLikelihood.apply(gram, residual)
