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
running G ∘ Π_{g>f} k_g, so ∂/∂v_f = Σ_i Φ_if ∘ ((G ∘ Π_{g≠f} k_g) Φ'_f)_i.
"""

from __future__ import annotations

import torch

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


def _block_rows(shape) -> int:
    """Rows of a block of K (N, N'): BLOCK_ENTRIES / N', at least one, at most N."""
    return max(1, min(shape[0], BLOCK_ENTRIES // max(1, shape[1])))


def _chain_forward(left, right, weights) -> torch.Tensor:
    """Π_f (left_f ∘ weights_f) right_fᵀ (N, N'), `_block_rows` rows at a time."""
    scaled = [a * v for a, v in zip(left, weights)]
    result = left[0].new_empty(left[0].shape[0], right[0].shape[0])
    step = _block_rows(result.shape)
    scratch = left[0].new_empty(step, result.shape[1])
    for start in range(0, result.shape[0], step):
        rows = slice(start, start + step)
        block = result[rows]
        torch.matmul(scaled[0][rows], right[0].T, out=block)
        for a, b in zip(scaled[1:], right[1:]):
            factor = scratch[:block.shape[0]]
            block.mul_(torch.matmul(a[rows], b.T, out=factor))
    return result


def _chain_weight_gradients(left, right, weights, grad) -> list[torch.Tensor]:
    """Σ_ij G_ij ∂K_ij/∂v_f for every f, K = `_chain_forward`, G = grad (N, N'), by blocks
    of `_block_rows`: the factors and their prefix products are recomputed per block."""
    count = len(left)
    scaled = [a * v for a, v in zip(left, weights)]
    grads = [torch.zeros_like(v) for v in weights]
    step = _block_rows(grad.shape)
    shape = (step, grad.shape[1])
    factors = [grad.new_empty(shape) for _ in range(count)]
    prefixes = factors[:1] + [grad.new_empty(shape) for _ in range(count - 2)]   # Π_{g≤f} k_g
    running, others = grad.new_empty(shape), grad.new_empty(shape)
    for start in range(0, grad.shape[0], step):
        rows = slice(start, start + step)
        size = grad[rows].shape[0]
        k = [torch.matmul(a[rows], b.T, out=buffer[:size]) for a, b, buffer in zip(scaled, right, factors)]
        for f in range(1, count - 1):
            torch.mul(prefixes[f - 1][:size], k[f], out=prefixes[f][:size])
        carry = running[:size].copy_(grad[rows])                               # G ∘ Π_{g>f} k_g
        for f in reversed(range(count)):
            product = torch.mul(prefixes[f - 1][:size], carry, out=others[:size]) if f > 0 else carry
            grads[f] += ((product @ right[f]) * left[f][rows]).sum(0)
            if f > 0:
                carry.mul_(k[f])
    return grads


class _InnerProductChain(torch.autograd.Function):
    """K = Π_f (A_f ∘ v_f) B_fᵀ for A_f (N, M_f), B_f (N', M_f), v_f (M_f,); gradients for
    the v_f only (the A_f, B_f must not require grad). Arguments: F, then A_1..A_F,
    B_1..B_F, v_1..v_F. Saves no N × N' array: backward recomputes the factors by blocks."""

    @staticmethod
    def forward(ctx, count, *tensors):
        left, right, weights = tensors[:count], tensors[count:2 * count], tensors[2 * count:]
        ctx.count = count
        ctx.save_for_backward(*tensors)
        return _chain_forward(left, right, weights)

    @staticmethod
    def backward(ctx, grad):
        count, saved = ctx.count, ctx.saved_tensors
        grads = _chain_weight_gradients(saved[:count], saved[count:2 * count], saved[2 * count:], grad)
        return (None, *([None] * 2 * count), *grads)


def inner_product_chain(left: list[torch.Tensor], right: list[torch.Tensor],
                        weights: list[torch.Tensor]) -> torch.Tensor:
    """Π_f (left_f ∘ weights_f) right_fᵀ (N, N'); only `weights` may require grad."""
    if torch.is_grad_enabled() and any(v.requires_grad for v in weights):
        return _InnerProductChain.apply(len(weights), *left, *right, *weights)
    return _chain_forward(left, right, weights)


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

    def forward(self, x1, x2, diag=False):
        if diag or x1.requires_grad or x2.requires_grad:
            return super().forward(x1, x2, diag)
        left, weights = zip(*(monomial_expansion(k, x1) for k in self.kernels))
        right = left if x2 is x1 else [monomial_expansion(k, x2)[0] for k in self.kernels]
        return inner_product_chain(list(left), list(right), list(weights))

    def spec(self):
        return {**super().spec(), "type": "GIPProduct"}
