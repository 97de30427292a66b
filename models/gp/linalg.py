"""Cholesky factorisation with growing jitter, and the GP solves built on it.

On the CPU, from LAPACK_MIN_SIZE rows, the factorisation and the inverse from it call
LAPACK's potrf and potri through scipy, in place on one copy and on torch's number of
threads: torch's `cholesky_inverse` takes about twice as long as potri.
"""

from __future__ import annotations

import functools
import math
from contextlib import AbstractContextManager

import numpy as np
import scipy.linalg.lapack as lapack
import torch
from threadpoolctl import ThreadpoolController
from torch.autograd.function import FunctionCtx

JITTER_START = 1e-10  # relative to the mean of the diagonal
JITTER_MAX = 1e-4
JITTER_GROWTH = 10.0
LAPACK_MIN_SIZE = 512  # rows from which a factorisation is worth the thread-limit call


class NotPositiveDefiniteError(ValueError):
    """The Gram matrix stayed non positive definite after the largest jitter."""


def robust_cholesky(matrix: torch.Tensor, diagonal: torch.Tensor | None = None) -> tuple[torch.Tensor, float]:
    """L with L Lᵀ = matrix + diag(diagonal) + jitter·I, for matrix (..., N, N) and diagonal
    broadcast to (..., N) (None: nothing added); returns (L, relative jitter used). The
    matrix is left as it was; each attempt factorises one copy of it in place.

    Tries no jitter first, then JITTER_START·mean(diag), growing ×10 up to JITTER_MAX;
    raises NotPositiveDefiniteError past that.
    """
    def shifted(extra: torch.Tensor | None) -> torch.Tensor:
        work = matrix.contiguous().clone()
        if diagonal is not None:
            work.diagonal(dim1=-2, dim2=-1).add_(diagonal)
        if extra is not None:
            work.diagonal(dim1=-2, dim2=-1).add_(extra[..., None])
        return work

    factor, info = _factorise(shifted(None))
    if not info.any():
        return factor, 0.0
    diagonal_values = matrix.diagonal(dim1=-2, dim2=-1) + (0.0 if diagonal is None else diagonal)
    scale = diagonal_values.mean(-1).abs().clamp_min(1e-300)
    jitter = JITTER_START
    while jitter <= JITTER_MAX:
        factor, info = _factorise(shifted(jitter * scale))
        if not info.any():
            return factor, jitter
        jitter *= JITTER_GROWTH
    raise NotPositiveDefiniteError(
        f"the kernel matrix is not positive definite even with a jitter of {JITTER_MAX:g} × its "
        "mean diagonal; try a larger noise_std, rescaled inputs, or a kernel with fewer degeneracies")


def _uses_lapack(matrix: torch.Tensor) -> bool:
    """Whether `matrix` (..., N, N) takes the scipy LAPACK path: a CPU float32/float64
    array of at least LAPACK_MIN_SIZE rows that no gradient flows through."""
    return matrix.device.type == "cpu" and matrix.dtype in (torch.float32, torch.float64) \
        and matrix.shape[-1] >= LAPACK_MIN_SIZE and not (torch.is_grad_enabled() and matrix.requires_grad)


@functools.cache
def _blas_controller() -> ThreadpoolController:
    return ThreadpoolController()


def _lapack_threads() -> AbstractContextManager:
    """A context that runs scipy's BLAS on torch's current number of threads."""
    return _blas_controller().limit(limits=torch.get_num_threads(), user_api="blas")


def _square_matrices(tensor: torch.Tensor) -> list[np.ndarray]:
    """The (N, N) matrices of a C-contiguous tensor (..., N, N), as numpy views of their
    transposes: Fortran-ordered, so that LAPACK works on them in place."""
    flat = tensor.reshape(-1, *tensor.shape[-2:])
    return [matrix.numpy().T for matrix in flat]


def cholesky_ex(matrix: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """`torch.linalg.cholesky_ex`: (L lower with zeros above, info (...,) nonzero where
    not positive definite) for matrix (..., N, N), reading its lower triangle."""
    return _factorise(matrix.contiguous().clone()) if _uses_lapack(matrix) else torch.linalg.cholesky_ex(matrix)


def _factorise(work: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """`cholesky_ex` of a contiguous matrix (..., N, N) the caller gives up: on the LAPACK
    path the factor overwrites it."""
    if not _uses_lapack(work):
        return torch.linalg.cholesky_ex(work)
    info = torch.zeros(work.shape[:-2], dtype=torch.int32).reshape(-1)
    with _lapack_threads():
        for b, upper in enumerate(_square_matrices(work)):        # Lᵀ of the lower triangle
            potrf = lapack.get_lapack_funcs("potrf", (upper,))
            _, info[b] = potrf(upper, lower=0, overwrite_a=1, clean=1)
    return work, info.reshape(work.shape[:-2])


def cholesky_inverse(factor: torch.Tensor) -> torch.Tensor:
    """(L Lᵀ)⁻¹ (..., N, N), symmetric, for the lower Cholesky factor L (..., N, N)."""
    if not _uses_lapack(factor):
        return torch.cholesky_inverse(factor)
    inverse = factor.contiguous().clone()
    with _lapack_threads():
        for upper in _square_matrices(inverse):
            potri = lapack.get_lapack_funcs("potri", (upper,))
            _, info = potri(upper, lower=0, overwrite_c=1)
            if info != 0:
                raise ValueError(f"cholesky_inverse: LAPACK potri failed with info {info}")
            _mirror_lower(upper.T)
    return inverse


def _mirror_lower(matrix: np.ndarray, block: int = 128) -> None:
    """Copy the lower triangle of a square array onto its upper one, in place, by strips
    of `block` columns, each copied contiguous before it is transposed (a strided
    transpose at once would thrash the cache; this halves the time of the plain one)."""
    n = matrix.shape[0]
    for start in range(0, n, block):
        stop = min(n, start + block)
        matrix[start:stop, stop:] = np.ascontiguousarray(matrix[stop:, start:stop]).T
        diagonal = matrix[start:stop, start:stop]
        upper = np.triu_indices(stop - start, 1)
        diagonal[upper] = diagonal.T[upper]


def cholesky_solve(factor: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
    """(L Lᵀ)⁻¹ rhs for factor L (..., N, N) and rhs (..., N) or (..., N, K), by two
    triangular solves (torch's `cholesky_solve` is several times slower on the CPU)."""
    if rhs.ndim == factor.ndim - 1:
        return cholesky_solve(factor, rhs[..., None]).squeeze(-1)
    half = torch.linalg.solve_triangular(factor, rhs, upper=False)
    return torch.linalg.solve_triangular(factor.transpose(-1, -2), half, upper=True)


class _GaussianNegativeLogLikelihood(torch.autograd.Function):
    """½ rᵀ K⁻¹ r + ½ log|K| + ½ N log 2π summed over the batch, K = gram + diag(noise_var),
    for gram (P, N, N), noise_var (P,) or None, r (P, N).

    Backward by the closed form ∂/∂K = ½ (K⁻¹ − α αᵀ), ∂/∂r = α with α = K⁻¹ r
    (R&W eq. 5.9), ∂/∂σ² = tr ∂/∂K: one Cholesky inverse, updated in place, instead of
    differentiating through the factorisation (several N³ and N × N temporaries).
    """

    @staticmethod
    def forward(ctx: FunctionCtx, gram: torch.Tensor, noise_var: torch.Tensor | None,
                residual: torch.Tensor) -> torch.Tensor:
        factor, _ = robust_cholesky(gram, None if noise_var is None else noise_var[:, None])
        alpha = cholesky_solve(factor, residual)
        ctx.save_for_backward(factor, alpha)
        n = gram.shape[-1]
        return (0.5 * (residual * alpha).sum() + torch.log(factor.diagonal(dim1=-2, dim2=-1)).sum()
                + 0.5 * n * gram.shape[0] * math.log(2.0 * math.pi))

    @staticmethod
    def backward(ctx: FunctionCtx, grad_output: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        factor, alpha = ctx.saved_tensors
        n = factor.shape[-1]
        grad_gram = grad_noise = grad_residual = None
        if ctx.needs_input_grad[0] or ctx.needs_input_grad[1]:
            grad_gram = cholesky_inverse(factor)                                # K⁻¹
            for inverse, weights in zip(grad_gram.view(-1, n, n), alpha.reshape(-1, n)):
                inverse.addr_(weights, weights, alpha=-1.0)                      # − α αᵀ, in place
            grad_gram.mul_(0.5 * grad_output)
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
