"""The benchmark systems of §6.5 and the lagged-input regressors of a Volterra series.

Signals are 1-D numpy arrays over time steps k = 0..T-1; the input is 0 before k = 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import lfilter

WIENER_NUMERATOR = (0.0, 10.0)             # 10 q⁻¹
WIENER_DENOMINATOR = (1.0, -1.8036, 0.8338)  # A(q) = 1 − 1.8036 q⁻¹ + 0.8338 q⁻²


def lagged_inputs(u: np.ndarray, memory: int) -> np.ndarray:
    """u_k = [u_k, u_{k-1}, ..., u_{k-m}] for every k: (T, m + 1), zeros before the start."""
    u = _check_signal(u, "u")
    if int(memory) != memory or memory < 0:
        raise ValueError(f"memory must be a non-negative integer, got {memory!r}")
    padded = np.concatenate([np.zeros(int(memory)), u])
    windows = np.lib.stride_tricks.sliding_window_view(padded, int(memory) + 1)
    return windows[:, ::-1].copy()


# (6.36) as (coefficient, lags of the monomial): 0.75 u_{k-2}³ is (0.75, (2, 2, 2)).
SPINELLI_TERMS = ((1.0, (0,)), (0.6, (1,)), (0.35, (2,)), (0.9, (3,)), (0.35, (4,)), (0.2, (5,)),
                  (0.2, (6,)), (-0.25, (3, 3)), (0.25, (0, 1)), (-1.0, (1, 2)), (0.5, (0, 0)),
                  (0.5, (0, 2)), (0.5, (1, 3)), (0.75, (2, 2, 2)))


def spinelli_monomials(u: np.ndarray) -> np.ndarray:
    """The 14 monomials of (6.36), one column each in SPINELLI_TERMS' order: (T, 14)."""
    lag = lagged_inputs(u, 6)  # lag[:, j] = u_{k-j}
    return np.column_stack([np.prod(lag[:, list(lags)], axis=1) for _, lags in SPINELLI_TERMS])


def spinelli_system(u: np.ndarray) -> np.ndarray:
    """The noiseless output z of (6.36): a Volterra series of order 3 and memory 6."""
    return spinelli_monomials(u) @ np.array([coefficient for coefficient, _ in SPINELLI_TERMS])


def wiener_system(u: np.ndarray, order: int) -> np.ndarray:
    """The noiseless output of (6.38): z_k = Σ_{i=1..r} x_k^i with x = (10 q⁻¹ / A(q)) u."""
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    x = lfilter(WIENER_NUMERATOR, WIENER_DENOMINATOR, _check_signal(u, "u"))
    return sum(x ** i for i in range(1, int(order) + 1))


def fit_percent(z: np.ndarray, z_hat: np.ndarray) -> float:
    """Fit% = 100 (1 − ‖z − ẑ‖₁ / ‖z − z̄‖₁) of an estimate ẑ of the noiseless output z."""
    z, z_hat = _check_signal(z, "z"), _check_signal(z_hat, "z_hat")
    if z.shape != z_hat.shape:
        raise ValueError(f"z and z_hat must have the same length, got {z.size} and {z_hat.size}")
    return float(100.0 * (1.0 - np.abs(z - z_hat).sum() / np.abs(z - z.mean()).sum()))


def _check_signal(signal: ArrayLike, name: str) -> np.ndarray:
    array = np.asarray(signal, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} holds NaN or inf values")
    return array
