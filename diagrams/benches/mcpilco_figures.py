"""Figures of the MC-PILCO bench: Fig. 5.2 (time up and cart distance vs experience),
Fig. 5.3 (predicted particles and the real trajectory), Fig. 5.5 (RBF+MPK vs RBF)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

# Tables 5.2–5.3 of the thesis at 3, 6, 9, 12 s of experience, drawn for comparison.
THESIS_EXPERIENCE = (3.0, 6.0, 9.0, 12.0)
THESIS_MEANS = {"MC-PILCO": {"time_up": (0.13, 0.85, 1.30, 1.69), "cart_distance": (0.77, 0.57, 0.46, 0.16)},
                "PILCO": {"time_up": (0.10, 0.60, 1.10, 1.45), "cart_distance": (0.51, 0.52, 0.32, 0.19)}}


def plot_experience(metrics: dict, path: Path) -> Path:
    """Mean ± std over seeds of the time up [s] and the cart distance [m] per experience
    (Fig. 5.2), with TorchRL PILCO's where it ran, beside the thesis' means (Tables
    5.2–5.3, dashed)."""
    times = sorted(metrics["experience"], key=float)
    groups = [metrics["experience"][t] for t in times]
    x = [float(t) for t in times]
    figure, axes = plt.subplots(2, 1, figsize=(5.5, 5.5), sharex=True)
    for axis, key, label in zip(axes, ("time_up", "cart_distance"), ("time up [s]", "cart distance [m]")):
        mean = np.array([g[f"{key}_mean"] for g in groups])
        std = np.array([g[f"{key}_std"] for g in groups])
        axis.errorbar(x, mean, yerr=std, marker="o", capsize=4, label="MC-PILCO (robogp)")
        pilco = metrics.get("pilco")
        peer = pilco.get("experience", {}) if isinstance(pilco, dict) else {}  # a note string before PILCO ran
        if peer:
            peer_times = sorted(peer, key=float)
            axis.errorbar([float(t) + 0.15 for t in peer_times], [peer[t][f"{key}_mean"] for t in peer_times],
                          yerr=[peer[t][f"{key}_std"] for t in peer_times], marker="s", capsize=4,
                          color="C3", label=f"TorchRL PILCO ({pilco['seeds_ok']} seeds)")
        for (name, means), color in zip(THESIS_MEANS.items(), ("C0", "C3")):
            axis.plot(THESIS_EXPERIENCE, means[key], ls="--", marker="x", color=color, alpha=0.6,
                      label=f"{name} (thesis)")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    for xi, group in zip(x, groups):
        axes[0].annotate(f"{group['success_percent']:.0f}%", (xi, group["time_up_mean"]),
                         textcoords="offset points", xytext=(8, -12), fontsize=8)
    axes[0].set_title(f"{metrics['seeds_ok']} seeds; labels: success rate", fontsize=9)
    axes[1].set_xlabel("experience [s]")
    axes[0].legend(fontsize=8)
    return _save(figure, path)


def plot_particles(prediction: dict, period: float, path: Path) -> Path:
    """Particles of q1 and q2 predicted by the last model, dots the real trajectory (Fig. 5.3)."""
    figure, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for axis, key, label in zip(axes, ("q1", "q2"), ("q1 [m]", "q2 [rad]")):
        _particles(axis, prediction[key], prediction[f"real_{key}"], period, "C0")
        axis.set_ylabel(label)
    axes[1].set_xlabel("time [s]")
    return _save(figure, path)


def plot_model_study(study: dict, period: float, path: Path) -> Path:
    """q2 particles of RBF+MPK and of RBF alone against the real angle, and their RMSE (Fig. 5.5)."""
    figure, axes = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    for axis, (kind, colour) in zip(axes[:2], (("rbf+mpk", "C0"), ("rbf", "C1"))):
        _particles(axis, study[kind]["q2"], study[kind]["real_q2"], period, colour)
        axis.set_ylabel(f"q2 [rad], {kind}")
    for kind, colour in (("rbf+mpk", "C0"), ("rbf", "C1")):
        rmse = study[kind]["rmse"]
        axes[2].plot(period * np.arange(len(rmse)), rmse, color=colour, label=kind)
    axes[2].set_yscale("log")
    axes[2].set_ylabel("RMSE of q2 [rad]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=8)
    return _save(figure, path)


def _particles(axis: Axes, particles: ArrayLike, real: ArrayLike, period: float, colour: str) -> None:
    values = np.asarray(particles)
    t = period * np.arange(values.shape[0])
    axis.plot(t, values, color=colour, alpha=0.15, linewidth=0.8)
    axis.plot(t, real, "k.", markersize=4)
    axis.grid(alpha=0.3)


def _save(figure: Figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
