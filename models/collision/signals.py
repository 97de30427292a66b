"""The signals a current model of chapter 4 reads, and the features built from them.

`MonitorSignals` holds N samples of an n-joint robot: q, qd, qdd (N, n) [rad, rad/s,
rad/s²], position_error e_q = q_d − q and velocity_error ė_q = q̇_d − q̇ (N, n) [rad,
rad/s], commanded_current i_c (N, n) [A]. From them: the augmented input x̄ (4.8)
[q, q̇, q̈, e_q, ė_q, i_c] (N, 6n); the drive and kinetic-friction features of joint j,
[q̈_j, sign(q̇_j), q̇_j] (the rotor inertia K_r² J_m of (4.4) and F_k, F_v of (4.6)),
the sign taken as 0 below the velocity resolution VELOCITY_RESOLUTION (a stuck joint's
simulated velocity is a ±1e-12 rad/s jitter whose sign means nothing);
and the quasi-static gate a_j = 1 when |q̇_j| < σ_v, else 0 (§4.5.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import ArrayLike

from robogp.models.datasets import Dataset

VELOCITY_RESOLUTION = 1e-4      # rad/s
SIGNAL_NAMES = ("q", "qd", "qdd", "position_error", "velocity_error", "commanded_current")


@dataclass(frozen=True)
class MonitorSignals:
    """N samples of the six signals of (4.8), each float64 (N, n); see the module docstring."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    position_error: np.ndarray
    velocity_error: np.ndarray
    commanded_current: np.ndarray

    def __post_init__(self) -> None:
        shape = np.shape(self.q)
        if len(shape) != 2 or shape[0] == 0:
            raise ValueError(f"MonitorSignals.q: expected shape (N, n) with N ≥ 1, got {shape}")
        for name in SIGNAL_NAMES:
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"MonitorSignals.{name}: expected shape {shape} like q, "
                                 f"got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"MonitorSignals.{name}: expected finite values, got "
                                 f"{int((~np.isfinite(value)).sum())} NaN or inf entries")
            object.__setattr__(self, name, value)

    @classmethod
    def from_dataset(cls, dataset: Dataset) -> MonitorSignals:
        """The signals of a `robogp.models.datasets.Dataset` (or anything with those fields)."""
        return cls(*(getattr(dataset, name) for name in SIGNAL_NAMES))

    @classmethod
    def from_vector(cls, x: np.ndarray, num_joints: int) -> "MonitorSignals":
        """One sample from the 6n vector [q, q̇, q̈, e_q, ė_q, i_c] (the layout of x̄)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.shape != (6 * num_joints,):
            raise ValueError(f"expected {6 * num_joints} values [q, qd, qdd, e_q, ė_q, i_c] "
                             f"for {num_joints} joints, got {x.size}")
        return cls(*x.reshape(6, 1, num_joints))

    @property
    def num_samples(self) -> int:
        return self.q.shape[0]

    @property
    def num_joints(self) -> int:
        return self.q.shape[1]

    def rows(self, index: slice | ArrayLike) -> MonitorSignals:
        """The samples `index` selects (a slice, a boolean mask or indices)."""
        return MonitorSignals(*(np.atleast_2d(getattr(self, name)[index]) for name in SIGNAL_NAMES))

    def augmented(self) -> np.ndarray:
        """x̄ of (4.8): [q, q̇, q̈, e_q, ė_q, i_c] (N, 6n)."""
        return np.hstack([getattr(self, name) for name in SIGNAL_NAMES])

    def check_joints(self, num_joints: int, who: str) -> None:
        if self.num_joints != num_joints:
            raise ValueError(f"{who}: expected signals of {num_joints} joints, got {self.num_joints}")


def concatenate(parts: list[MonitorSignals]) -> MonitorSignals:
    """The samples of `parts` one after the other."""
    return MonitorSignals(*(np.concatenate([getattr(p, name) for p in parts]) for name in SIGNAL_NAMES))


def drive_friction_features(qd_j: ArrayLike, qdd_j: ArrayLike, deadband: float = VELOCITY_RESOLUTION) -> np.ndarray:
    """[q̈_j, sign(q̇_j), q̇_j] (N, 3) for one joint's q̇_j, q̈_j (N,) [rad/s, rad/s²];
    the sign is 0 where |q̇_j| < deadband [rad/s]."""
    qd_j = np.asarray(qd_j, dtype=np.float64)
    sign = np.where(np.abs(qd_j) < deadband, 0.0, np.sign(qd_j))
    return np.stack([np.asarray(qdd_j, dtype=np.float64), sign, qd_j], axis=1)


def quasi_static(qd: ArrayLike, sigma_v: float) -> np.ndarray:
    """The gate a (same shape as qd): True where |q̇| < σ_v [rad/s]."""
    check_sigma_v(sigma_v)
    return np.abs(np.asarray(qd, dtype=np.float64)) < sigma_v


def check_sigma_v(sigma_v: float) -> float:
    if not (np.isfinite(sigma_v) and sigma_v > 0):
        raise ValueError(f"sigma_v: expected a velocity threshold > 0 rad/s, got {sigma_v!r}")
    return float(sigma_v)


class QuasiStaticGate:
    """a(x̄) of §4.5.2 as a torch function for `VerticalRescaling`: 1 where |x̄[:, column]|
    < σ_v, else 0; `column` is q̇_j's column in x̄ (n + j)."""

    def __init__(self, column: int, sigma_v: float):
        self.column, self.sigma_v = int(column), check_sigma_v(sigma_v)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return (x[:, self.column].abs() < self.sigma_v).to(x.dtype)

