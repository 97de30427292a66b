"""The swing-up cost of thesis §5.5.1 and the trial metrics of Tables 5.1–5.3.

States are [q1, q2, q̇1, q̇2] (the cart-pole plant's order: positions, then velocities)
in m, rad, m/s, rad/s; q2 = 0 with the pole hanging, ±π upright.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

CART_LENGTH_SCALE = 1.5   # l1 [m]
ANGLE_LENGTH_SCALE = 1.0  # l2 [rad]
UPRIGHT_TOLERANCE = math.radians(10.0)
HOLD_TIME = 1.0           # the pole must stay up for the last HOLD_TIME seconds [s]


def swing_up_cost(states: torch.Tensor, l1: float = CART_LENGTH_SCALE,
                  l2: float = ANGLE_LENGTH_SCALE) -> torch.Tensor:
    """c = 1 − exp(−(q1/l1)² − ((|q2| − π)/l2)²) for states (..., 4) → (...,), in [0, 1)."""
    q1, q2 = states[..., 0], states[..., 1]
    return 1.0 - torch.exp(-(q1 / l1) ** 2 - ((q2.abs() - math.pi) / l2) ** 2)


def expected_cost(states: torch.Tensor, l1: float = CART_LENGTH_SCALE,
                  l2: float = ANGLE_LENGTH_SCALE) -> torch.Tensor:
    """Ĵ of (5.8): the particle mean of the cost summed over time, for states (T+1, M, 4)."""
    return swing_up_cost(states, l1, l2).mean(-1).sum()


def upright_error(q2: np.ndarray) -> np.ndarray:
    """|q2 − (π + 2πk)| to the nearest upright angle [rad], in [0, π]."""
    return np.abs(np.mod(np.asarray(q2, dtype=np.float64), 2.0 * math.pi) - math.pi)


@dataclass(frozen=True)
class TrialMetrics:
    """success: upright within 10° for the last 1 s; time_up [s]: time spent within 10°;
    cart_distance [m]: the mean |q1| over the trial."""

    success: bool
    time_up: float
    cart_distance: float


def trial_metrics(states: np.ndarray, period: float) -> TrialMetrics:
    """The metrics of one trial's true states (T+1, 4) sampled every `period` seconds."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 4:
        raise ValueError(f"states: expected shape (T+1, 4), got {states.shape}")
    up = upright_error(states[:, 1]) <= UPRIGHT_TOLERANCE
    last = int(round(HOLD_TIME / period)) + 1       # samples covering the last HOLD_TIME
    return TrialMetrics(success=bool(up[-last:].all()), time_up=float(up[1:].sum() * period),
                        cart_distance=float(np.abs(states[:, 0]).mean()))
