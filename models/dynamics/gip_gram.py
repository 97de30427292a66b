"""The GIP Gram matrix as a product of weighted inner products, with a hand-written backward.

An inhomogeneous MPK factor of degree 1 or 2 on columns c is one weighted inner product
on monomials: degree 1, z = [1, x_c] with weights s_1; degree 2,
(z·s_1 z')(z·s_2 z') = Σ_{k≤l} v_kl (z_k z_l)(z'_k z'_l), v_kl = s_1k s_2l + s_1l s_2k
(k < l), v_kk = s_1k s_2k. GIP (3.11) is then K = Π_f (Φ_f diag(v_f) Φ'_fᵀ) over F
factors (one per joint and the dynamics one): F matrix products and F − 1 products of
N × N' arrays. Autograd through that chain keeps every factor and partial product and
allocates two arrays a product in backward; `_InnerProductChain` evaluates K by blocks of
rows (the factors of a block stay in cache) and keeps nothing of size N × N': backward
recomputes each block's factors, their prefixes Π_{g<f} k_g, and walks back with a
running G ∘ Π_{g>f} k_g, so ∂/∂v_f = Σ_i Φ_if ∘ ((G ∘ Π_{g≠f} k_g) Φ'_f)_i. The training
Gram K(X, X) is symmetric: both passes then visit only the blocks on and below the
diagonal, about half the work. On the CPU both passes run in `gip_gram_cpu`'s compiled
loops instead (about 2× faster at N = 4000); the torch chain serves other devices.
"""

from __future__ import annotations

from typing import Any, Callable, Iterator, Sequence

import numpy as np
import torch
from torch.autograd.function import FunctionCtx

from robogp.models.dynamics import gip_gram_cpu
from robogp.models.kernels import MPK, Product


def monomial_expansion(factor: MPK, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Monomials Φ (N, M) of the inhomogeneous MPK `factor` (degree 1 or 2) at the rows x
    (N, D) and their weights v (M,), differentiable in the factor's increments, such that
    factor(x1, x2) = (Φ1 ∘ v) Φ2ᵀ."""
    columns = x[:, list(factor.active)] if factor.active is not None else x
    z = torch.cat([torch.ones_like(columns[:, :1]), columns], dim=1)
    weights = factor.factor_weights
    if factor.degree == 1:
        return z, weights[0]
    rows, cols = torch.triu_indices(z.shape[1], z.shape[1], device=z.device)
    half = torch.where(rows == cols, 0.5, 1.0).to(weights)
    mixed = (weights[0, rows] * weights[1, cols] + weights[0, cols] * weights[1, rows]) * half
    return z[:, rows] * z[:, cols], mixed


BLOCK_ENTRIES = 1 << 18  # entries of K (2 MiB) evaluated at once: a factor's block stays in cache


def _block_rows(shape: tuple[int, int] | torch.Size) -> int:
    """Rows of a block of K (N, N'): BLOCK_ENTRIES / N', at least one, at most N."""
    return max(1, min(shape[0], BLOCK_ENTRIES // max(1, shape[1])))


def _blocks(shape: tuple[int, int] | torch.Size, symmetric: bool) -> Iterator[tuple[slice, int]]:
    """(rows, width) of each block of K (N, N'): `_block_rows` rows, all N' columns, or
    for a symmetric K only the columns up to the block's last row (its lower triangle)."""
    step = _block_rows(shape)
    for start in range(0, shape[0], step):
        stop = min(start + step, shape[0])
        yield slice(start, stop), (stop if symmetric else shape[1])


def _scratch(like: torch.Tensor, shape: tuple[int, int] | torch.Size) -> Callable[[int, int], torch.Tensor]:
    """A buffer of `_block_rows` × N' entries: a function (rows, width) → a contiguous
    view of that shape."""
    flat = like.new_empty(_block_rows(shape) * shape[1])
    return lambda rows, width: flat[:rows * width].view(rows, width)


def _uses_compiled(*tensors: torch.Tensor) -> bool:
    """Whether the chain runs in `gip_gram_cpu`'s compiled loops: for CPU tensors."""
    return all(t.device.type == "cpu" for t in tensors)


def _packed(left: Sequence[torch.Tensor], right: Sequence[torch.Tensor], weights: Sequence[torch.Tensor]
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The factors side by side for `gip_gram_cpu`, each padded with zero columns to a
    multiple of 4: A (N, M), Bᵀ (M, N'), offsets (F + 1,), v (M,) as numpy, and the
    indices of the unpadded columns (Σ M_f,)."""
    def pad(t: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.pad(t.detach(), (0, -t.shape[-1] % 4))
    a = torch.cat([pad(t) for t in left], dim=1).numpy()
    b_t = np.ascontiguousarray(torch.cat([pad(t) for t in right], dim=1).numpy().T)
    padded = [pad(v) for v in weights]
    offsets = np.concatenate([[0], np.cumsum([v.shape[0] for v in padded])]).astype(np.int64)
    kept = np.concatenate([start + np.arange(v.shape[0]) for start, v in zip(offsets, weights)])
    return np.ascontiguousarray(a), b_t, offsets, torch.cat(padded).numpy(), kept


def _chain_forward(left: Sequence[torch.Tensor], right: Sequence[torch.Tensor], weights: Sequence[torch.Tensor],
                   symmetric: bool = False) -> torch.Tensor:
    """Π_f (left_f ∘ weights_f) right_fᵀ (N, N'): compiled on the CPU, else
    `_block_rows` rows at a time; when symmetric (right is left), only the lower
    triangle's blocks, then mirrored."""
    if _uses_compiled(*left, *right):
        a, b_t, offsets, v, _ = _packed(left, right, weights)
        result = np.empty((a.shape[0], b_t.shape[1]), dtype=a.dtype)
        gip_gram_cpu.chain_gram(a, b_t, offsets, v, symmetric, gip_gram_cpu.BLOCK, result)
        return torch.from_numpy(result)
    scaled = [a * v for a, v in zip(left, weights)]
    result = left[0].new_empty(left[0].shape[0], right[0].shape[0])
    scratch = _scratch(result, result.shape)
    for rows, width in _blocks(result.shape, symmetric):
        block = result[rows, :width]
        size = block.shape[0]
        for f, (a, b) in enumerate(zip(scaled, right)):
            factor = torch.matmul(a[rows], b[:width].T, out=scratch(size, width))
            block.copy_(factor) if f == 0 else block.mul_(factor)
        if symmetric:
            result[:rows.start, rows] = block[:, :rows.start].T
    return result


def _chain_weight_gradients(left: Sequence[torch.Tensor], right: Sequence[torch.Tensor],
                            weights: Sequence[torch.Tensor], grad: torch.Tensor,
                            symmetric: bool = False) -> list[torch.Tensor]:
    """Σ_ij G_ij ∂K_ij/∂v_f for every f, K = `_chain_forward`, G = grad (N, N'), by blocks
    of `_block_rows`: the factors and their prefix products are recomputed per block. A
    symmetric K needs only its lower triangle, weighted by G_ij + G_ji below the diagonal
    block (K_ij = K_ji) and by G in it. Compiled on the CPU."""
    if _uses_compiled(*left, *right, grad):
        a, b_t, offsets, v, kept = _packed(left, right, weights)
        g = np.ascontiguousarray(grad.detach().numpy(), dtype=a.dtype)
        flat = torch.from_numpy(gip_gram_cpu.chain_weight_gradients(a, b_t, offsets, v, g, symmetric,
                                                                         gip_gram_cpu.BLOCK)[kept])
        return list(flat.to(weights[0].dtype).split([v.shape[0] for v in weights]))
    count = len(left)
    scaled = [a * v for a, v in zip(left, weights)]
    grads = [torch.zeros_like(v) for v in weights]
    factors = [_scratch(grad, grad.shape) for _ in range(count)]
    prefixes = [_scratch(grad, grad.shape) for _ in range(count - 2)]          # Π_{g≤f} k_g, 0 < f < F−1
    carries, others_buffer = _scratch(grad, grad.shape), _scratch(grad, grad.shape)
    for rows, width in _blocks(grad.shape, symmetric):
        size = rows.stop - rows.start
        k = [torch.matmul(a[rows], b[:width].T, out=buffer(size, width))
             for a, b, buffer in zip(scaled, right, factors)]
        prefix = [k[0]]
        for f in range(1, count - 1):
            prefix.append(torch.mul(prefix[-1], k[f], out=prefixes[f - 1](size, width)))
        carry = carries(size, width).copy_(grad[rows, :width])                  # G ∘ Π_{g>f} k_g
        if symmetric:                                # the strip copied first: 2.5× faster than .T alone
            carry[:, :rows.start] += grad[:rows.start, rows].contiguous().T
        others = others_buffer(size, width)
        for f in reversed(range(count)):
            product = torch.mul(prefix[f - 1], carry, out=others) if f > 0 else carry
            grads[f] += ((product @ right[f][:width]) * left[f][rows]).sum(0)
            if f > 0:
                carry.mul_(k[f])
    return grads


class _InnerProductChain(torch.autograd.Function):
    """K = Π_f (A_f ∘ v_f) B_fᵀ for A_f (N, M_f), B_f (N', M_f), v_f (M_f,); gradients for
    the v_f only (the A_f, B_f must not require grad). Arguments: F, symmetric (B is A),
    then A_1..A_F, B_1..B_F, v_1..v_F. Saves no N × N' array: backward recomputes the
    factors by blocks."""

    @staticmethod
    def forward(ctx: FunctionCtx, count: int, symmetric: bool, *tensors: torch.Tensor) -> torch.Tensor:
        left, right, weights = tensors[:count], tensors[count:2 * count], tensors[2 * count:]
        ctx.count, ctx.symmetric = count, symmetric
        ctx.save_for_backward(*tensors)
        return _chain_forward(left, right, weights, symmetric)

    @staticmethod
    def backward(ctx: FunctionCtx, grad: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        count, saved = ctx.count, ctx.saved_tensors
        grads = _chain_weight_gradients(saved[:count], saved[count:2 * count], saved[2 * count:], grad,
                                        ctx.symmetric)
        return (None, None, *([None] * 2 * count), *grads)


def inner_product_chain(left: list[torch.Tensor], right: list[torch.Tensor] | None,
                        weights: list[torch.Tensor]) -> torch.Tensor:
    """Π_f (left_f ∘ weights_f) right_fᵀ (N, N'); right None: the symmetric K of left with
    itself (N, N), of which half is evaluated. Only `weights` may require grad."""
    symmetric = right is None
    right = left if symmetric else right
    if torch.is_grad_enabled() and any(v.requires_grad for v in weights):
        return _InnerProductChain.apply(len(weights), symmetric, *left, *right, *weights)
    return _chain_forward(left, right, weights, symmetric)


class GIPProduct(Product):
    """The GIP product of inhomogeneous MPKs of degree 1 or 2 (`gip_kernel`), equal to
    `Product` of the same factors; the Gram matrix K(x1, x2) (N, N') is one
    `inner_product_chain` on their monomials when the inputs need no gradient (the
    general `Product` otherwise, and for ``diag``)."""

    def __init__(self, *kernels: MPK):
        if not all(isinstance(k, MPK) and k.inhomogeneous and k.degree in (1, 2) for k in kernels):
            raise ValueError("GIPProduct: expected inhomogeneous MPKs of degree 1 or 2, got "
                             f"{[type(k).__name__ for k in kernels]}")
        super().__init__(*kernels)

    def forward(self, x1: torch.Tensor, x2: torch.Tensor, diag: bool = False) -> torch.Tensor:
        if diag or x1.requires_grad or x2.requires_grad:
            return super().forward(x1, x2, diag)
        left, weights = zip(*(monomial_expansion(k, x1) for k in self.kernels))
        right = None if x2 is x1 else [monomial_expansion(k, x2)[0] for k in self.kernels]
        return inner_product_chain(list(left), right, list(weights))

    def spec(self) -> dict[str, Any]:
        return {**super().spec(), "type": "GIPProduct"}
