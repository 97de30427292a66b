"""Figures of the collision bench: the RMSE bars of Fig. 4.2 and the monitoring signals
of Fig. 4.3 (pushes as grey bars)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from typing import Iterable

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ORDER = ("PP", "SP", "FC", "FCG")


def plot_rmse_bars(rmse: dict[str, dict[str, list[float]]], path: Path) -> Path:
    """rmse[estimator]["dynamic" | "quasi_static"] = per-joint RMSE [A]; dynamic on top,
    quasi-static below (Fig. 4.2)."""
    figure, axes = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True)
    joints = len(next(iter(rmse.values()))["dynamic"])
    width = 0.8 / len(ORDER)
    for axis, split, title in zip(axes, ("dynamic", "quasi_static"), ("dynamic", "quasi-static")):
        for k, name in enumerate(ORDER):
            axis.bar(np.arange(joints) + (k - (len(ORDER) - 1) / 2) * width, rmse[name][split], width, label=name)
        axis.set_ylabel("RMSE [A]")
        axis.set_title(title, fontsize=9)
        axis.grid(alpha=0.3, axis="y")
    axes[1].set_xticks(np.arange(joints), [f"joint {j + 1}" for j in range(joints)])
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_monitoring(time: np.ndarray, current: np.ndarray, estimates: dict[str, np.ndarray],
                    signals: dict[str, np.ndarray], thresholds: dict[str, np.ndarray],
                    windows: Iterable[tuple[float, float]], path: Path, joint: int = 0) -> Path:
    """Fig. 4.3 for one joint: the current with each estimate (top), then each model's
    monitoring signal with ±σ_CD; windows (start, end) [s] of the pushes as grey bars.
    thresholds[name] is (T,) or a scalar [A]."""
    names = list(signals)
    figure, axes = plt.subplots(1 + len(names), 1, figsize=(7.5, 2.0 * (1 + len(names))), sharex=True)
    axes[0].plot(time, current[:, joint], color="black", lw=0.8, label=f"i{joint + 1}")
    for name, estimate in estimates.items():
        axes[0].plot(time, estimate[:, joint], lw=0.8, label=f"î {name}")
    axes[0].set_ylabel("[A]")
    axes[0].legend(fontsize=7, ncol=4)
    for axis, name in zip(axes[1:], names):
        threshold = np.broadcast_to(thresholds[name], time.shape)
        axis.plot(time, signals[name][:, joint], lw=0.8, label=f"s {name}")
        axis.plot(time, threshold, "r--", lw=0.8, label="±σ_CD")
        axis.plot(time, -threshold, "r--", lw=0.8)
        axis.set_ylabel("[A]")
        axis.legend(fontsize=7, loc="upper right")
    for axis in axes:
        for start, end in windows:
            axis.axvspan(start, end, color="0.8", zorder=0)
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_detection_ratio(time: np.ndarray, ratios: dict[str, np.ndarray], windows: Iterable[tuple[float, float]],
                         path: Path) -> Path:
    """max_j |s_j| / σ_CD,j of each monitor against time (a collision above 1), pushes grey."""
    figure, axes = plt.subplots(len(ratios), 1, figsize=(7.5, 1.7 * len(ratios)), sharex=True,
                                squeeze=False)
    for axis, (name, ratio) in zip(axes[:, 0], ratios.items()):
        axis.plot(time, ratio, lw=0.7, label=name)
        axis.axhline(1.0, color="r", ls="--", lw=0.8)
        for start, end in windows:
            axis.axvspan(start, end, color="0.8", zorder=0)
        axis.set_ylabel("|s|/σ_CD")
        axis.legend(fontsize=7, loc="upper right")
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
