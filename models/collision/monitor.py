"""One step of the current-based collision monitor (thesis §4.3): s = i − î against σ_CD."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robogp.models.collision.detection import Thresholds
from robogp.models.collision.signals import MonitorSignals
from robogp.models.collision.step import StepPredictor


@dataclass(frozen=True)
class MonitorOutput:
    """estimate î (n,) [A]; signal s = i − î (n,) [A]; threshold σ_CD (n,) [A];
    contacts (n,) bool, |s_j| ≥ σ_CD,j; collision: any contact."""

    estimate: np.ndarray
    signal: np.ndarray
    threshold: np.ndarray
    contacts: np.ndarray

    @property
    def collision(self) -> bool:
        return bool(self.contacts.any())


class CurrentMonitor:
    """î from a `StepPredictor`, σ_CD from `Thresholds` (its variance mode needs a
    predictor built with variances)."""

    def __init__(self, predictor: StepPredictor, thresholds: Thresholds):
        if thresholds.num_joints != predictor.num_joints:
            raise ValueError(f"thresholds: expected {predictor.num_joints} joints like the model, "
                             f"got {thresholds.num_joints}")
        if thresholds.mode == "variance" and not predictor.with_variance:
            raise ValueError("variance thresholds need StepPredictor(..., with_variance=True)")
        self.predictor, self.thresholds = predictor, thresholds
        self.num_joints = predictor.num_joints

    def __call__(self, sample: MonitorSignals | np.ndarray, current) -> MonitorOutput:
        """The monitor at one sample — MonitorSignals of one sample, or its vector
        [q, q̇, q̈, e_q, ė_q, i_c] (6n,) — and its measured current (n,) [A]."""
        n = self.num_joints
        x = sample.augmented() if isinstance(sample, MonitorSignals) else np.asarray(sample, dtype=np.float64)
        if x.shape not in ((6 * n,), (1, 6 * n)) or not np.isfinite(x).all():
            raise ValueError(f"sample: expected one sample of {6 * n} finite values "
                             f"[q, qd, qdd, e_q, ė_q, i_c], got shape {x.shape}")
        x = x.reshape(-1)
        current = np.asarray(current, dtype=np.float64).reshape(-1)
        if current.shape != (n,) or not np.isfinite(current).all():
            raise ValueError(f"current: expected {n} finite values [A], got {current}")
        estimate = self.predictor.mean_at(x)
        variance = (self.predictor.variance(MonitorSignals.from_vector(x, n))[0]
                    if self.thresholds.mode == "variance" else None)
        threshold = self.thresholds.at(variance)
        signal = current - estimate
        return MonitorOutput(estimate, signal, threshold, np.abs(signal) >= threshold)
