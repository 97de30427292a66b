"""The inner-product chain K = Π_f (A_f ∘ v_f) B_fᵀ and its weight gradients, compiled
(numba) for CPU arrays.

The factors' monomials sit side by side, A (N, M) and Bᵀ (M, N'), factor f on the
columns offsets[f] .. offsets[f + 1]. Every entry of K costs M multiply-adds and F − 1
multiplies, evaluated for a block of columns of one row at a time while that block of
Bᵀ stays in cache (`BLOCK`, passed in by the callers), with no N × N' intermediate: the torch chain's matrix
products of width M_f = 3..28 and its passes over N × N' arrays are bound by memory.
The gradient Σ_ij G_ij ∂K_ij/∂v_fm = Σ_ij G_ij Π_{g≠f} k_g(i, j) A_im B_jm walks the
factors back with a running G ∘ Π_{g>f} k_g, as the torch chain does.
"""

from __future__ import annotations

import numba
import numpy as np

BLOCK = 512   # columns of K a pass: that block of Bᵀ (M × 4 KiB) stays in L2


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def chain_gram(left: np.ndarray, right_t: np.ndarray, offsets: np.ndarray, weights: np.ndarray, symmetric: bool,
               block: int, out: np.ndarray) -> None:
    """out (N, N') = Π_f (A_f ∘ v_f) B_fᵀ, `block` columns a pass; symmetric (Bᵀ is
    Aᵀ): the lower triangle, then mirrored."""
    rows, columns = left.shape[0], right_t.shape[1]
    scaled = np.empty(left.shape[1])
    product, form = np.empty(block), np.empty(block)
    for first in range(0, columns, block):
        for i in range(first if symmetric else 0, rows):
            last = min(first + block, i + 1 if symmetric else columns)
            _scale(scaled, left[i], weights)
            for f in range(offsets.shape[0] - 1):
                _factor(product, form, right_t, offsets[f], offsets[f + 1], first, last, scaled, f == 0)
            out[i, first:last] = product[:last - first]
    if symmetric:
        _mirror_lower(out)


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def chain_weight_gradients(left: np.ndarray, right_t: np.ndarray, offsets: np.ndarray, weights: np.ndarray,
                           grad: np.ndarray, symmetric: bool, block: int) -> np.ndarray:
    """Σ_ij G_ij ∂K_ij/∂v_m (M,) for K = `chain_gram`, G = grad (N, N'); symmetric: over
    the lower triangle with G_ij + G_ji below the diagonal (K_ij = K_ji)."""
    rows, columns = left.shape[0], right_t.shape[1]
    count = offsets.shape[0] - 1
    scaled = np.empty(left.shape[1])
    gradients = np.zeros(left.shape[1])
    factors, prefixes = np.empty((count, block)), np.empty((count, block))
    carry, product, scratch = np.empty(block), np.empty(block), np.empty(block)
    for first in range(0, columns, block):
        for i in range(first if symmetric else 0, rows):
            last = min(first + block, i + 1 if symmetric else columns)
            size = last - first
            _scale(scaled, left[i], weights)
            for f in range(count):
                _factor(factors[f], scratch, right_t, offsets[f], offsets[f + 1], first, last, scaled, True)
            if count > 1:
                prefixes[1, :size] = factors[0, :size]                   # Π_{g<f} k_g
            for f in range(2, count):
                for j in range(size):
                    prefixes[f, j] = prefixes[f - 1, j] * factors[f - 1, j]
            carry[:size] = grad[i, first:last]
            if symmetric:
                for j in range(size):
                    if first + j < i:
                        carry[j] += grad[first + j, i]
            for f in range(count - 1, -1, -1):
                if f > 0:
                    for j in range(size):
                        product[j] = carry[j] * prefixes[f, j]
                else:
                    product[:size] = carry[:size]
                _accumulate(gradients, left[i], product, right_t, offsets[f], offsets[f + 1], first, last)
                if f > 0:
                    _multiply(carry, factors[f], size)
    return gradients


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _scale(scaled: np.ndarray, a: np.ndarray, weights: np.ndarray) -> None:
    for m in range(a.shape[0]):
        scaled[m] = a[m] * weights[m]


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _multiply(product: np.ndarray, factor: np.ndarray, size: int) -> None:
    for j in range(size):
        product[j] *= factor[j]


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _factor(product: np.ndarray, scratch: np.ndarray, right_t: np.ndarray, start: int, stop: int, first: int,
            last: int, scaled: np.ndarray, assign: bool) -> None:
    """k_j = Σ_{m=start..stop} scaled[m] Bᵀ[m, first + j] for j < last − first, four
    rows of Bᵀ a pass (stop − start a multiple of 4): product = k (assign) or
    product *= k, with the partial sums of a multiply in scratch."""
    size = last - first
    partial = product if assign else scratch
    for m in range(start, stop, 4):
        b0, b1 = right_t[m, first:last], right_t[m + 1, first:last]
        b2, b3 = right_t[m + 2, first:last], right_t[m + 3, first:last]
        u0, u1, u2, u3 = scaled[m], scaled[m + 1], scaled[m + 2], scaled[m + 3]
        if m + 4 < stop or assign:                                   # into the partial sums
            if m == start:
                for j in range(size):
                    partial[j] = u0 * b0[j] + u1 * b1[j] + u2 * b2[j] + u3 * b3[j]
            else:
                for j in range(size):
                    partial[j] += u0 * b0[j] + u1 * b1[j] + u2 * b2[j] + u3 * b3[j]
        elif m == start:                                             # a multiply in one pass
            for j in range(size):
                product[j] *= u0 * b0[j] + u1 * b1[j] + u2 * b2[j] + u3 * b3[j]
        else:                                                        # a multiply's last pass
            for j in range(size):
                product[j] *= scratch[j] + u0 * b0[j] + u1 * b1[j] + u2 * b2[j] + u3 * b3[j]


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _accumulate(gradients: np.ndarray, a: np.ndarray, product: np.ndarray, right_t: np.ndarray, start: int,
                stop: int, first: int, last: int) -> None:
    """gradients[m] += a[m] Σ_j product[j] Bᵀ[m, first + j] for m = start..stop (a
    multiple of 4 apart), four rows a pass."""
    size = last - first
    for m in range(start, stop, 4):
        b0, b1 = right_t[m, first:last], right_t[m + 1, first:last]
        b2, b3 = right_t[m + 2, first:last], right_t[m + 3, first:last]
        t0 = t1 = t2 = t3 = 0.0
        for j in range(size):
            p = product[j]
            t0 += p * b0[j]
            t1 += p * b1[j]
            t2 += p * b2[j]
            t3 += p * b3[j]
        gradients[m] += a[m] * t0
        gradients[m + 1] += a[m + 1] * t1
        gradients[m + 2] += a[m + 2] * t2
        gradients[m + 3] += a[m + 3] * t3


@numba.njit(boundscheck=False, cache=True)
def _mirror_lower(matrix: np.ndarray, tile: int = 32) -> None:
    """The lower triangle of a square array copied onto its upper one, by tiles."""
    n = matrix.shape[0]
    for top in range(0, n, tile):
        for start in range(0, top + 1, tile):
            for i in range(top, min(top + tile, n)):
                for j in range(start, min(start + tile, i)):
                    matrix[j, i] = matrix[i, j]
