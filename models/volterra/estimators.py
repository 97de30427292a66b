"""GP estimators of Volterra series (§6.3-6.4): the kernels PK (6.18), IPK (6.23),
MPK (6.25) and SED-MPK (6.30) on the lagged inputs, trained by marginal likelihood."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from robogp.models.gp import ExactGP
from robogp.models.kernels import IPK, MPK, PK, SEDMPK, Constant, Kernel
from robogp.models.volterra.systems import lagged_inputs

KERNELS = ("PK", "IPK", "MPK", "SEDMPK")


def volterra_kernel(kind: str, memory: int, order: int, input_power: float = 1.0) -> Kernel:
    """The order-r kernel `kind` on m + 1 lags, initialised so that each term is O(1)
    for inputs of mean square `input_power`."""
    d = memory + 1
    unit = 1.0 / (d * input_power)  # makes uᵀ diag(unit) u ≈ 1
    if kind == "PK":                # Σ_i (uᵀ Σ_i u')^i + ρ0
        terms = [PK(d, i, weights=unit) for i in range(1, order + 1)]
    elif kind == "IPK":             # ρ (1 + uᵀ Σ u')^r
        return IPK(d, order, weights=unit, variance=2.0 ** -order)
    elif kind == "MPK":             # Σ_i Π_p uᵀ Σ_p^(i) u' + ρ0
        terms = [MPK(d, i, increments=unit / i) for i in range(1, order + 1)]
    elif kind == "SEDMPK":          # Σ_i ρ_i (uᵀ Σ^(i) u')^i + ρ0, α and β shared within an order
        beta = 0.05
        typical = input_power * np.exp(-2.0 * beta * np.arange(d)).sum()
        terms = [SEDMPK(d, i, alpha=0.5, beta=beta, variance=typical ** -i) for i in range(1, order + 1)]
    else:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kind!r}")
    kernel = terms[0]
    for term in terms[1:]:
        kernel = kernel + term
    return kernel + Constant(0.1)


@dataclass
class VolterraModel:
    """A fitted Volterra GP: `predict(u)` gives ẑ for a new input sequence (u = 0 before it)."""

    gp: ExactGP
    memory: int
    output_scale: float

    def predict(self, u: np.ndarray) -> np.ndarray:
        """Posterior mean of the output (T,) for the input sequence u (T,)."""
        return self.output_scale * self.gp.predict(lagged_inputs(u, self.memory), return_var=False)


def fit_volterra(u: ArrayLike, y: ArrayLike, memory: int, order: int, kernel: str = "MPK", seed: int = 0,
                 restarts: int = 0, max_iter: int = 200, noise_std: float = 0.3,
                 warm_start: int | None = None, fine_iter: int = 15) -> VolterraModel:
    """Fits a GP Volterra model of `order` r and `memory` m to input u (T,) and output y (T,).

    y is divided by its standard deviation for training (the model rescales back);
    `noise_std` is the initial noise in those units. Hyperparameters by L-BFGS-B on the
    marginal likelihood (`max_iter` iterations), with `restarts` seeded by `seed`. With
    `warm_start` = n < T, they are first trained on the first n samples, then refined on
    all T for `fine_iter` iterations: the same optimum class at a fraction of the O(T³)
    cost per iteration.
    """
    regressors = lagged_inputs(u, memory)
    y = np.asarray(y, dtype=np.float64)
    if y.shape != (regressors.shape[0],):
        raise ValueError(f"y must be 1-D with the length of u ({regressors.shape[0]}), got shape {y.shape}")
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    scale = float(np.std(y)) or 1.0
    prior = volterra_kernel(kernel, int(memory), int(order), float(np.mean(regressors[:, 0] ** 2)) or 1.0)
    targets = y / scale
    if warm_start is not None and warm_start < len(y):
        coarse = ExactGP(prior, noise_std=noise_std).fit(regressors[:warm_start], targets[:warm_start],
                                                         restarts=restarts, seed=seed, max_iter=max_iter)
        gp = ExactGP(coarse.kernels_[0], noise_std=float(coarse.noise_std_[0])).fit(
            regressors, targets, max_iter=fine_iter)
    else:
        gp = ExactGP(prior, noise_std=noise_std).fit(regressors, targets, restarts=restarts,
                                                     seed=seed, max_iter=max_iter)
    return VolterraModel(gp=gp, memory=int(memory), output_scale=scale)
