"""The posterior mean of a fitted GIP estimator for one query, compiled (numba).

A GIP kernel is a product of inhomogeneous MPK factors, and a factor of degree p on
columns c is a product of p weighted inner products, k_f(x, x_n) = Π_s (w_s · z ⊙ z_n),
z = [1, x_c]. At a query x every such form is affine in the training row,
b_s + Σ_j u_sj x_n,c_j with (b_s, u_s) = w_s ⊙ z, so one output's mean is
Σ_n α_n Π_s (b_s + u_s · x_n,c): per training row and output, a multiply-add a column
of each form and a multiply a form (64 for the 6 revolute joints' 12 forms on
[cos q, sin q] and the 27 columns of [q̇_v, q̈]). `posterior_mean` walks the training
rows in blocks that stay in cache, three outputs at a time (each column read once for
the three), with loops the compiler turns into vector multiply-adds. `query_mean` does
the whole query in one compiled call, into buffers made once.
"""

from __future__ import annotations

import numba
import numpy as np

from robogp.models.gp import ExactGP
from robogp.models.kernels import MPK, Kernel, Linear, Product, Sum

BLOCK_ROWS = 1024   # training rows a block: its columns (about 39 × 8 KiB) stay in L2
GROUP = 3           # outputs a pass over a block (the kernels below are written for 3)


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
        self._linear_columns, self._linear_weights = np.zeros(0, dtype=np.int64), np.zeros((self._alpha.shape[0], 0))
        if parts[0][1] is not None:
            self._linear_columns = np.array(parts[0][1].active, dtype=np.int64)
            variances = np.stack([linear.variances.detach().cpu().numpy() for _, linear in parts])
            self._linear_weights = variances * (self._alpha @ X[:, self._linear_columns])   # (P, F)
        self._padded = np.zeros(X.shape[1] + 2)
        self._padded[0] = 1.0
        self._coefficients = np.zeros_like(self._weights)

    @property
    def multiply_adds(self) -> int:
        """Multiply-adds of one query, P N Σ_s (width_s + 1): what no evaluation of
        per-output kernels can skip (the linear term's F P aside)."""
        outputs, rows = self._alpha.shape
        return outputs * rows * int(self._form_costs)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The mean (P,) at one input row x (D,), float64."""
        if x.shape != (self._padded.size - 2,):
            raise ValueError(f"x: expected one row of {self._padded.size - 2} features, got shape {x.shape}")
        return query_mean(x, self._padded, self._weights, self._gather, self._coefficients, self._alpha,
                          self._columns, self._starts, self._widths, self._degrees, self._linear_columns,
                          self._linear_weights, BLOCK_ROWS)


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


def _form_weights(factors: list[list[MPK]], columns: list[list[int]], widest: int,
                  width: int) -> tuple[np.ndarray, np.ndarray]:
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
def query_mean(x: np.ndarray, padded: np.ndarray, weights: np.ndarray, gather: np.ndarray, coefficients: np.ndarray,
               alpha: np.ndarray, columns: np.ndarray, starts: np.ndarray, widths: np.ndarray, degrees: np.ndarray,
               linear_columns: np.ndarray, linear_weights: np.ndarray, block: int) -> np.ndarray:
    """`GIPMean` at x (D,): the forms' coefficients weights ⊙ [1, x, 0][gather] (into the
    buffers padded (D + 2,), coefficients (P, S, 1 + W)), `posterior_mean`, plus the
    linear term linear_weights (P, F) · x[linear_columns]."""
    padded[1:1 + x.shape[0]] = x
    for p in range(weights.shape[0]):
        for s in range(weights.shape[1]):
            for c in range(weights.shape[2]):
                coefficients[p, s, c] = weights[p, s, c] * padded[gather[s, c]]
    mean = posterior_mean(alpha, columns, starts, widths, degrees, coefficients, block)
    for p in range(mean.shape[0]):
        for f in range(linear_columns.shape[0]):
            mean[p] += linear_weights[p, f] * x[linear_columns[f]]
    return mean


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def posterior_mean(alpha: np.ndarray, columns: np.ndarray, starts: np.ndarray, widths: np.ndarray, degrees: np.ndarray,
                   coefficients: np.ndarray, block: int) -> np.ndarray:
    """Σ_n α_pn Π_s (b_ps + Σ_j u_psj X[c_s + j, n]) for every output p (P,).

    alpha (P, N); columns X (C, N); factor f on rows starts[f] .. + widths[f], with
    degrees[f] forms; coefficients (P, S, 1 + W): each form's b then u, S = Σ degrees.
    Outputs GROUP at a time (past P: zero products), so that a block's columns are read
    once for GROUP outputs.
    """
    outputs, rows = alpha.shape
    mean = np.zeros(outputs)
    product = np.empty((GROUP, block))
    form = np.empty((GROUP, block))
    for first in range(0, rows, block):
        last = min(first + block, rows)
        size = last - first
        for p in range(0, outputs, GROUP):
            for g in range(GROUP):
                if p + g < outputs:
                    product[g, :size] = alpha[p + g, first:last]
                else:
                    product[g, :size] = 0.0
            group = coefficients[p:p + GROUP]
            s = 0
            for f in range(starts.shape[0]):
                row, width = starts[f], widths[f]
                if degrees[f] == 2 and width <= 2:                     # a joint: fused
                    _multiply_quadratic(product, columns, row, width, first, last, group, s)
                else:
                    for t in range(degrees[f]):
                        _affine(form, columns, row, width, first, last, group, s + t)
                        p0, p1, p2, f0, f1, f2 = product[0], product[1], product[2], form[0], form[1], form[2]
                        for n in range(size):
                            p0[n] *= f0[n]
                            p1[n] *= f1[n]
                            p2[n] *= f2[n]
                s += degrees[f]
            for g in range(GROUP):
                if p + g < outputs:
                    mean[p + g] += np.sum(product[g, :size])
    return mean


@numba.njit(fastmath=True, boundscheck=False, cache=True, inline="always")
def _group_forms(group: np.ndarray, s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Form s of the GROUP outputs in group (≤ GROUP, S, 1 + W), the last repeated past its end."""
    count = group.shape[0]
    return group[0, s], group[min(1, count - 1), s], group[min(2, count - 1), s]


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _multiply_quadratic(product: np.ndarray, columns: np.ndarray, row: int, width: int, first: int, last: int,
                        group: np.ndarray, s: int) -> None:
    """product[g, n] *= (a_0 + a · x_n) (b_0 + b · x_n) for each output g of the group, its
    forms a = s and b = s + 1, x_n the one or two rows of columns from `row`, at
    n = first .. last."""
    a, d, h = _group_forms(group, s)
    b, e, k = _group_forms(group, s + 1)
    p0, p1, p2 = product[0], product[1], product[2]
    x0 = columns[row, first:last]
    a0, a1, b0, b1, d0, d1, e0, e1, h0, h1, k0, k1 = a[0], a[1], b[0], b[1], d[0], d[1], e[0], e[1], \
        h[0], h[1], k[0], k[1]
    if width == 2:
        x1 = columns[row + 1, first:last]
        a2, b2, d2, e2, h2, k2 = a[2], b[2], d[2], e[2], h[2], k[2]
        for n in range(last - first):
            u, v = x0[n], x1[n]
            p0[n] *= (a0 + a1 * u + a2 * v) * (b0 + b1 * u + b2 * v)
            p1[n] *= (d0 + d1 * u + d2 * v) * (e0 + e1 * u + e2 * v)
            p2[n] *= (h0 + h1 * u + h2 * v) * (k0 + k1 * u + k2 * v)
    else:
        for n in range(last - first):
            u = x0[n]
            p0[n] *= (a0 + a1 * u) * (b0 + b1 * u)
            p1[n] *= (d0 + d1 * u) * (e0 + e1 * u)
            p2[n] *= (h0 + h1 * u) * (k0 + k1 * u)


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def _affine(form: np.ndarray, columns: np.ndarray, row: int, width: int, first: int, last: int, group: np.ndarray,
            s: int) -> None:
    """form[g, n] = c_0 + Σ_j c_{1+j} x_jn for form s of each output g of the group, over the
    `width` (a multiple of 4) rows of columns from `row`, at n = first .. last: four rows
    a pass."""
    a, b, d = _group_forms(group, s)
    f0, f1, f2 = form[0], form[1], form[2]
    for j in range(0, width, 4):
        x0, x1 = columns[row + j, first:last], columns[row + j + 1, first:last]
        x2, x3 = columns[row + j + 2, first:last], columns[row + j + 3, first:last]
        a0, a1, a2, a3 = a[1 + j], a[2 + j], a[3 + j], a[4 + j]
        b0, b1, b2, b3 = b[1 + j], b[2 + j], b[3 + j], b[4 + j]
        d0, d1, d2, d3 = d[1 + j], d[2 + j], d[3 + j], d[4 + j]
        if j == 0:
            ac, bc, dc = a[0], b[0], d[0]
            for n in range(last - first):
                u0, u1, u2, u3 = x0[n], x1[n], x2[n], x3[n]
                f0[n] = ac + a0 * u0 + a1 * u1 + a2 * u2 + a3 * u3
                f1[n] = bc + b0 * u0 + b1 * u1 + b2 * u2 + b3 * u3
                f2[n] = dc + d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
        else:
            for n in range(last - first):
                u0, u1, u2, u3 = x0[n], x1[n], x2[n], x3[n]
                f0[n] += a0 * u0 + a1 * u1 + a2 * u2 + a3 * u3
                f1[n] += b0 * u0 + b1 * u1 + b2 * u2 + b3 * u3
                f2[n] += d0 * u0 + d1 * u1 + d2 * u2 + d3 * u3
