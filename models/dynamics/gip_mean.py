"""The posterior mean of a fitted GIP estimator for one query, compiled (numba) and BLAS.

A GIP kernel is a product of inhomogeneous MPK factors, and a factor of degree p on
columns c is a product of p weighted inner products, k_f(x, x_n) = Π_s (w_s · z ⊙ z_n),
z = [1, x_c]. At a query x every such form is affine in the training row,
b_s + Σ_j u_sj x_n,c_j with (b_s, u_s) = w_s ⊙ z, so one output's mean is
Σ_n α_n Π_s (b_s + u_s · x_n,c): per training row and output, a multiply-add a column
of each form and a multiply a form (64 for the 6 revolute joints' 12 forms on
[cos q, sin q] and the 27 columns of [q̇_v, q̈]). The forms on more than two columns
(the dynamics factor's) are one matrix product a form, U_s (P, W) times the training
columns (W, N), by BLAS; `posterior_mean` then walks the training rows in blocks that
stay in cache, output by output, multiplying α, those forms and the joints' two forms
(a factor of degree 2 on one or two columns) in loops the compiler turns into vector
multiply-adds. `GIPMean` does a query in two compiled calls and a product a wide form,
into buffers made once.
"""

from __future__ import annotations

import numba
import numpy as np

from robogp.models.gp import ExactGP
from robogp.models.kernels import MPK, Kernel, Linear, Product, Sum

BLOCK_ROWS = 512    # training rows a block: a joint's columns and the running products stay in L1


class GIPMean:
    """The posterior mean Σ_n α_n k(x, x_n) of a fitted zero-mean ExactGP with a GIP
    kernel (`gip_kernel`, optionally plus a `Linear` term on other columns), one query at
    a time, in BLAS and compiled loops, with no autograd.

    The training columns of the F factors are kept transposed (C, N); the forms' weights
    (P, S, 1 + W) per output, S = Σ_f degree_f, W the widest factor. The linear term's
    weights Σ_f Φ_fᵀ α are precomputed: O(F P) a query.
    """

    def __init__(self, gp: ExactGP):
        parts = [_gip_parts(kernel) for kernel in gp.kernels_]                   # one per output
        X = gp.X_.detach().cpu().numpy()
        self._alpha = np.ascontiguousarray(gp.alpha_.detach().cpu().numpy())      # (P, N)
        factors = [list(copies) for copies in zip(*(product.kernels for product, _ in parts))]
        for copies in factors:
            _check_factor(copies[0])
        columns = [list(copies[0].active) for copies in factors]
        degrees = np.array([copies[0].degree for copies in factors], dtype=np.int64)
        widths = np.array([len(c) for c in columns], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(widths)[:-1]]).astype(np.int64)
        forms = np.concatenate([[0], np.cumsum(degrees)[:-1]]).astype(np.int64)   # each factor's first form
        self._columns = np.zeros((widths.sum(), X.shape[0]))                     # (C, N)
        for cols, start in zip(columns, starts):
            self._columns[start:start + len(cols)] = X[:, cols].T
        self._weights, self._gather = _form_weights(factors, columns, widths.max(), X.shape[1])
        self._form_costs = sum(k * (len(c) + 1) for c, k in zip(columns, degrees))
        joint = (degrees == 2) & (widths <= 2)
        self._joint_rows, self._joint_widths, self._joint_forms = starts[joint], widths[joint], forms[joint]
        wide = [(forms[f] + t, starts[f], widths[f]) for f in np.flatnonzero(~joint) for t in range(degrees[f])]
        self._wide_forms = np.array([form for form, _, _ in wide], dtype=np.int64)
        self._wide = np.zeros((len(wide), self._alpha.shape[0], X.shape[0]))    # (forms, P, N): U_s X
        self._products = [(form, width, self._columns[start:start + width], self._wide[w])
                          for w, (form, start, width) in enumerate(wide)]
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

    @property
    def num_features(self) -> int:
        """D, the width of an input row."""
        return self._padded.size - 2

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The mean (P,) at one input row x (D,), float64."""
        if x.shape != (self.num_features,):
            raise ValueError(f"x: expected one row of {self.num_features} features, got shape {x.shape}")
        coefficients = form_coefficients(x, self._padded, self._weights, self._gather, self._coefficients)
        for form, width, rows, out in self._products:
            np.matmul(coefficients[:, form, 1:1 + width], rows, out=out)
        return posterior_mean(x, self._alpha, self._columns, self._wide, self._wide_forms, coefficients,
                              self._joint_rows, self._joint_widths, self._joint_forms, self._linear_columns,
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
def form_coefficients(x: np.ndarray, padded: np.ndarray, weights: np.ndarray, gather: np.ndarray,
                      coefficients: np.ndarray) -> np.ndarray:
    """coefficients (P, S, 1 + W) = weights ⊙ [1, x, 0][gather]: each form's b then u at the
    query x (D,), through the buffer padded (D + 2,)."""
    padded[1:1 + x.shape[0]] = x
    for p in range(weights.shape[0]):
        for s in range(weights.shape[1]):
            for c in range(weights.shape[2]):
                coefficients[p, s, c] = weights[p, s, c] * padded[gather[s, c]]
    return coefficients


@numba.njit(fastmath=True, boundscheck=False, cache=True)
def posterior_mean(x: np.ndarray, alpha: np.ndarray, columns: np.ndarray, wide: np.ndarray, wide_forms: np.ndarray,
                   coefficients: np.ndarray, joint_rows: np.ndarray, joint_widths: np.ndarray, joint_forms: np.ndarray,
                   linear_columns: np.ndarray, linear_weights: np.ndarray, block: int) -> np.ndarray:
    """Σ_n α_pn Π_s (b_ps + Σ_j u_psj X[c_s + j, n]) for every output p (P,), plus the linear
    term linear_weights (P, F) · x[linear_columns].

    alpha (P, N); columns X (C, N); wide (forms, P, N): U_s X of the forms wide_forms;
    each joint f a factor of degree 2 on the joint_widths[f] (1 or 2) rows of X from
    joint_rows[f], its forms joint_forms[f] and the next; coefficients (P, S, 1 + W):
    each form's b then u.
    """
    outputs, rows = alpha.shape
    mean = np.zeros(outputs)
    product = np.empty(block)
    for first in range(0, rows, block):
        last = min(first + block, rows)
        size = last - first
        for p in range(outputs):
            weights = alpha[p, first:last]
            for n in range(size):
                product[n] = weights[n]
            for w in range(wide_forms.shape[0]):
                offset, values = coefficients[p, wide_forms[w], 0], wide[w, p, first:last]
                for n in range(size):
                    product[n] *= offset + values[n]
            for f in range(joint_rows.shape[0]):
                _multiply_joint(product, columns, joint_rows[f], joint_widths[f], first, last,
                                coefficients[p, joint_forms[f]], coefficients[p, joint_forms[f] + 1])
            total = 0.0
            for n in range(size):
                total += product[n]
            mean[p] += total
    for p in range(outputs):
        for f in range(linear_columns.shape[0]):
            mean[p] += linear_weights[p, f] * x[linear_columns[f]]
    return mean


@numba.njit(fastmath=True, boundscheck=False, cache=True, inline="always")
def _multiply_joint(product: np.ndarray, columns: np.ndarray, row: int, width: int, first: int, last: int,
                    a: np.ndarray, b: np.ndarray) -> None:
    """product[n] *= (a_0 + a · x_n) (b_0 + b · x_n), x_n the one or two rows of columns
    from `row`, at n = first .. last."""
    x0 = columns[row, first:last]
    if width == 2:
        x1 = columns[row + 1, first:last]
        a0, a1, a2, b0, b1, b2 = a[0], a[1], a[2], b[0], b[1], b[2]
        for n in range(last - first):
            u, v = x0[n], x1[n]
            product[n] *= (a0 + a1 * u + a2 * v) * (b0 + b1 * u + b2 * v)
    else:
        a0, a1, b0, b1 = a[0], a[1], b[0], b[1]
        for n in range(last - first):
            u = x0[n]
            product[n] *= (a0 + a1 * u) * (b0 + b1 * u)
