"""The posterior mean of a fitted GIP estimator for one query, compiled (numba).

A GIP kernel is a product of inhomogeneous MPK factors, and a factor of degree p on
columns c is a product of p weighted inner products, k_f(x, x_n) = Π_s (w_s · z ⊙ z_n),
z = [1, x_c]. At a query x every such form is affine in the training row,
b_s + Σ_j u_sj x_n,c_j with (b_s, u_s) = w_s ⊙ z, so one output's mean is
Σ_n α_n Π_s (b_s + u_s · x_n,c): per training row and output, a multiply-add a column
of each form and a multiply a form (64 for the 6 revolute joints' 12 forms on
[cos q, sin q] and the 27 columns of [q̇_v, q̈]). `posterior_mean` walks the training
rows in blocks that stay in cache, every output of a block in turn, with loops the
compiler turns into vector multiply-adds.
"""

from __future__ import annotations

import numba
import numpy as np

from robogp.models.gp import ExactGP
from robogp.models.kernels import MPK, Kernel, Linear, Product, Sum

BLOCK_ROWS = 1024   # training rows a block: its columns (about 39 × 8 KiB) stay in L2


class GIPMean:
    """The posterior mean Σ_n α_n k(x, x_n) of a fitted zero-mean ExactGP with a GIP
    kernel (`gip_kernel`, optionally plus a `Linear` term on other columns), one query at
    a time, in numpy and compiled loops, with no autograd.

    The training columns of the F factors are kept transposed (C, N), a factor's padded
    by `_kernel_width`; the forms' weights (P, S, 1 + W) per output, S = Σ_f degree_f,
    W the widest factor. The linear term's weights Σ_f Φ_fᵀ α are precomputed: O(F P) a
    query.
    """

    def __init__(self, gp: ExactGP):
        parts = [_gip_parts(kernel) for kernel in gp.kernels_]                   # one per output
        X = gp.X_.detach().cpu().numpy()
        self._alpha = np.ascontiguousarray(gp.alpha_.detach().cpu().numpy())      # (P, N)
        factors = [list(copies) for copies in zip(*(product.kernels for product, _ in parts))]
        for copies in factors:
            _check_factor(copies[0])
        columns = [list(copies[0].active) for copies in factors]
        self._degrees = np.array([copies[0].degree for copies in factors], dtype=np.int64)
        self._widths = np.array([_kernel_width(len(c), k) for c, k in zip(columns, self._degrees)],
                                dtype=np.int64)
        self._starts = np.concatenate([[0], np.cumsum(self._widths)[:-1]]).astype(np.int64)
        self._columns = np.zeros((self._widths.sum(), X.shape[0]))               # (C, N)
        for cols, start in zip(columns, self._starts):
            self._columns[start:start + len(cols)] = X[:, cols].T
        self._weights, self._gather = _form_weights(factors, columns, self._widths.max(), X.shape[1])
        self._form_costs = sum(k * (len(c) + 1) for c, k in zip(columns, self._degrees))
        self._linear = None
        if parts[0][1] is not None:
            linear_columns = list(parts[0][1].active)
            variances = np.stack([linear.variances.detach().cpu().numpy() for _, linear in parts])
            self._linear = (linear_columns, variances * (self._alpha @ X[:, linear_columns]))  # (P, F)

    @property
    def multiply_adds(self) -> int:
        """Multiply-adds of one query, P N Σ_s (width_s + 1): what no evaluation of
        per-output kernels can skip (the linear term's F P aside)."""
        outputs, rows = self._alpha.shape
        return outputs * rows * int(self._form_costs)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The mean (P,) at one input row x (D,)."""
        padded = np.concatenate([[1.0], x, [0.0]])
        coefficients = self._weights * padded[self._gather]                      # (P, S, 1 + W)
        mean = posterior_mean(self._alpha, self._columns, self._starts, self._widths, self._degrees,
                              coefficients, BLOCK_ROWS)
        if self._linear is not None:
            columns, weights = self._linear
            mean += weights @ x[columns]
        return mean


def _gip_parts(kernel: Kernel) -> tuple[Product, Linear | None]:
    """The GIP product and the optional additive Linear term of a GIP estimator's kernel."""
    if isinstance(kernel, Product):
        return kernel, None
    if isinstance(kernel, Sum) and len(kernel.kernels) == 2 and isinstance(kernel.kernels[0], Product) \
            and isinstance(kernel.kernels[1], Linear) and kernel.kernels[1].feature_map is None:
        return kernel.kernels[0], kernel.kernels[1]
    raise ValueError(f"GIPMean: expected a GIP Product of MPKs, optionally + a Linear kernel, "
                     f"got {type(kernel).__name__}")


def _check_factor(factor: Kernel) -> None:
    if not isinstance(factor, MPK) or not factor.inhomogeneous or factor.active is None:
        raise ValueError(f"GIPMean: expected inhomogeneous MPK factors on given columns, got "
                         f"{type(factor).__name__}")


def _kernel_width(width: int, degree: int) -> int:
    """Rows `posterior_mean` reads for a factor: its columns for a joint's (degree 2 on
    one or two columns), else padded with zero rows to a multiple of 4."""
    return width if degree == 2 and width <= 2 else -(-width // 4) * 4


def _form_weights(factors: list[list[MPK]], columns: list[list[int]], widest: int, width: int):
    """The forms' weights (P, S, 1 + widest), zero past each form's columns, and the
    indices (S, 1 + widest) into [1, x, 0] (x of `width`) that give each form's
    z = [1, x_c] padded with zeros."""
    weights, gather = [], []
    for copies, cols in zip(factors, columns):
        for s in range(copies[0].degree):
            form = np.zeros((len(copies), 1 + widest))
            form[:, :1 + len(cols)] = [k.factor_weights[s].detach().cpu().numpy() for k in copies]
            weights.append(form)
            gather.append([0] + [1 + c for c in cols] + [1 + width] * (widest - len(cols)))
    return np.ascontiguousarray(np.stack(weights, axis=1)), np.array(gather)


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def posterior_mean(alpha, columns, starts, widths, degrees, coefficients, block):
    """Σ_n α_pn Π_s (b_ps + Σ_j u_psj X[c_s + j, n]) for every output p (P,).

    alpha (P, N); columns X (C, N); factor f on rows starts[f] .. + widths[f], with
    degrees[f] forms; coefficients (P, S, 1 + W): each form's b then u, S = Σ degrees.
    """
    outputs, rows = alpha.shape
    mean = np.zeros(outputs)
    product = np.empty(block)
    form = np.empty(block)
    for first in range(0, rows, block):
        last = min(first + block, rows)
        size = last - first
        for p in range(outputs):
            product[:size] = alpha[p, first:last]
            s = 0
            for f in range(starts.shape[0]):
                row, width = starts[f], widths[f]
                if degrees[f] == 2 and width <= 2:                     # a joint: fused
                    _multiply_quadratic(product, columns, row, width, first, last,
                                        coefficients[p, s], coefficients[p, s + 1])
                else:
                    for t in range(degrees[f]):
                        _affine(form, columns, row, width, first, last, coefficients[p, s + t])
                        for n in range(size):
                            product[n] *= form[n]
                s += degrees[f]
            mean[p] += np.sum(product[:size])
    return mean


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _multiply_quadratic(product, columns, row, width, first, last, a, b):
    """product[n] *= (a_0 + a · x_n) (b_0 + b · x_n), x_n the one or two rows of columns
    from `row`, at n = first .. last."""
    x0 = columns[row, first:last]
    a0, a1, b0, b1 = a[0], a[1], b[0], b[1]
    if width == 2:
        x1 = columns[row + 1, first:last]
        a2, b2 = a[2], b[2]
        for n in range(last - first):
            product[n] *= (a0 + a1 * x0[n] + a2 * x1[n]) * (b0 + b1 * x0[n] + b2 * x1[n])
    else:
        for n in range(last - first):
            product[n] *= (a0 + a1 * x0[n]) * (b0 + b1 * x0[n])


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _affine(form, columns, row, width, first, last, c):
    """form[n] = c_0 + Σ_j c_{1+j} x_jn over the `width` (a multiple of 4) rows of
    columns from `row`, at n = first .. last: four rows a pass."""
    for j in range(0, width, 4):
        x0, x1 = columns[row + j, first:last], columns[row + j + 1, first:last]
        x2, x3 = columns[row + j + 2, first:last], columns[row + j + 3, first:last]
        u0, u1, u2, u3 = c[1 + j], c[2 + j], c[3 + j], c[4 + j]
        if j == 0:
            c0 = c[0]
            for n in range(last - first):
                form[n] = c0 + u0 * x0[n] + u1 * x1[n] + u2 * x2[n] + u3 * x3[n]
        else:
            for n in range(last - first):
                form[n] += u0 * x0[n] + u1 * x1[n] + u2 * x2[n] + u3 * x3[n]
