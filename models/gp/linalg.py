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
    """½ rᵀ K⁻¹ r + ½ log|K| + ½ N log 2π summed over the batch, K = gram + diag(noise_var),
    for gram (P, N, N), noise_var (P,) or None, r (P, N).

    Backward by the closed form ∂/∂K = ½ (K⁻¹ − α αᵀ), ∂/∂r = α with α = K⁻¹ r
    (R&W eq. 5.9), ∂/∂σ² = tr ∂/∂K: one Cholesky inverse, updated in place, instead of
    differentiating through the factorisation (several N³ and N × N temporaries).
    """

    @staticmethod
    def forward(ctx, gram, noise_var, residual):
        matrix = gram.clone()
        if noise_var is not None:
            matrix.diagonal(dim1=-2, dim2=-1).add_(noise_var[:, None])
        factor, _ = robust_cholesky(matrix)
        del matrix
        alpha = cholesky_solve(factor, residual)
        ctx.save_for_backward(factor, alpha)
        n = gram.shape[-1]
        return (0.5 * (residual * alpha).sum() + torch.log(factor.diagonal(dim1=-2, dim2=-1)).sum()
                + 0.5 * n * gram.shape[0] * math.log(2.0 * math.pi))

    @staticmethod
    def backward(ctx, grad_output):
        factor, alpha = ctx.saved_tensors
        grad_gram = grad_noise = grad_residual = None
        if ctx.needs_input_grad[0] or ctx.needs_input_grad[1]:
            grad_gram = torch.cholesky_inverse(factor)                          # K⁻¹
            grad_gram.sub_(alpha[..., :, None] * alpha[..., None, :]).mul_(0.5 * grad_output)
            if ctx.needs_input_grad[1]:
                grad_noise = grad_gram.diagonal(dim1=-2, dim2=-1).sum(-1)
        if ctx.needs_input_grad[2]:
            grad_residual = grad_output * alpha
        return (grad_gram if ctx.needs_input_grad[0] else None), grad_noise, grad_residual


def gaussian_negative_log_likelihood(gram: torch.Tensor, residual: torch.Tensor,
                                     noise_var: torch.Tensor | None = None) -> torch.Tensor:
    """−log N(residual; 0, gram + diag(noise_var)) summed over the batch: gram (P, N, N),
    residual (P, N), noise_var (P,) added to every diagonal (None: nothing added)."""
    return _GaussianNegativeLogLikelihood.apply(gram, noise_var, residual)
