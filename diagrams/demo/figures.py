"""The robot demo's figures (PNG): monitoring and reaction around the push, joint tracking, FK per target."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from robogp.diagrams.collision_scenario import Push  # noqa: E402


def plot_monitoring(logs: dict, push: Push, observer_thresholds: np.ndarray, path: Path,
                    margin: float = 2.0) -> Path:
    """Within `margin` [s] of the push window (shaded): FC's |s_j| / σ_CD,j, the momentum
    observer's |r_j / K_eq,j| / σ_MO,j (`observer_thresholds` (n,) [A]) of each joint (the
    thresholds are the lines at 1), FC's flag alone and the held collision flag."""
    time_s = logs["monitoring_signal"].sample_times()
    near = (time_s >= push.start - margin) & (time_s <= push.end + margin) & (time_s > time_s[0])
    ratio = np.abs(logs["monitoring_signal"].data()[:, near]) / logs["threshold"].data()[:, near]
    observer = np.abs(logs["observer_residual"].data()[:, near]) / np.asarray(observer_thresholds)[:, None]
    fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True, height_ratios=[3, 3, 1.4])
    for j, (row, residual) in enumerate(zip(ratio, observer)):
        top.plot(time_s[near], row, lw=1, label=f"joint {j + 1}")
        middle.plot(time_s[near], residual, lw=1)
    top.axhline(1.0, color="k", ls="--", lw=1, label="threshold")
    middle.axhline(1.0, color="k", ls="--", lw=1)
    bottom.step(time_s[near], logs["current_collision"].data()[0, near], where="post", color="C7", label="FC alone")
    bottom.step(time_s[near], logs["collision"].data()[0, near], where="post", color="C3", label="held flag")
    for axis in (top, middle, bottom):
        axis.axvspan(push.start, push.end, color="0.85", label="push" if axis is top else None)
    top.set_ylabel("FC |i − î| / σ_CD")
    middle.set_ylabel("observer |r / K_eq| / σ_MO")
    top.legend(fontsize=7, ncol=4)
    bottom.legend(fontsize=7, loc="upper right")
    bottom.set_ylabel("collision")
    bottom.set_xlabel("time [s]")
    top.set_title(f"Collision monitor around a {np.linalg.norm(push.peak_force):.0f} N push on {push.body}")
    return _save(fig, path)


def plot_reaction(logs: dict, push: Push, resume_s: float, path: Path, margin: float = 1.0) -> Path:
    """Within `margin` [s] of the push window (shaded) and the resume command: each
    joint's q − q_hold [mrad or mm] (q_hold: where the reflex began) and the reaction's
    state (1: reflex, 0: task), the resume command marked."""
    time_s = logs["reacting"].sample_times()
    near = (time_s >= push.start - margin) & (time_s <= resume_s + margin)
    n = logs["hold_position"].data().shape[0]
    reacting = logs["reacting"].data()[0]
    began = np.flatnonzero((reacting > 0.5) & (time_s >= push.start))
    hold = logs["hold_position"].data()[:, began[0]] if began.size else logs["state"].data()[:n, near][:, 0]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, height_ratios=[3, 1])
    for j, row in enumerate(logs["state"].data()[:n, near]):
        top.plot(time_s[near], 1e3 * (row - hold[j]), lw=1, label=f"joint {j + 1}")
    bottom.step(time_s[near], reacting[near], where="post", color="C3")
    for axis in (top, bottom):
        axis.axvspan(push.start, push.end, color="0.85", label="push" if axis is top else None)
        axis.axvline(resume_s, color="k", ls=":", lw=1, label="resume command" if axis is top else None)
    top.set_ylabel("q − q_hold [mrad or mm]")
    top.legend(fontsize=7, ncol=4)
    bottom.set_ylabel("reflex")
    bottom.set_xlabel("time [s]")
    top.set_title("CollisionReaction: the reflex on the push, the task back on resume")
    return _save(fig, path)


def plot_tracking(logs: dict, phases: dict, path: Path) -> Path:
    """The joint position errors q_r − q [rad] over the run, phase starts marked."""
    time_s = logs["state"].sample_times()
    n = logs["state"].data().shape[0] // 2
    error = logs["reference"].data()[:n] - logs["state"].data()[:n]
    fig, axis = plt.subplots(figsize=(8, 4))
    for j, row in enumerate(error):
        axis.plot(time_s, 1e3 * row, lw=0.8, label=f"joint {j + 1}")
    for name, start in phases.items():
        axis.axvline(start, color="k", lw=0.8, ls=":")
        axis.text(start, axis.get_ylim()[1], f" {name}", va="top", fontsize=8)
    axis.set_xlabel("time [s]")
    axis.set_ylabel("q_r − q [mrad or mm]")
    axis.set_title("Joint tracking under GIP feed-forward + PD")
    axis.legend(fontsize=7, ncol=n)
    return _save(fig, path)


def plot_fk_errors(reach: list[dict], path: Path) -> Path:
    """Per target: the position error [mm] at the start, when reached, and of the GP FK
    model at the reached configuration."""
    norms = {key: [1e3 * np.linalg.norm(run[key][:3]) for run in reach]
             for key in ("start_error", "error", "fk_error")}
    labels = {"start_error": "start", "error": "reached", "fk_error": "FK model at reached q"}
    fig, axis = plt.subplots(figsize=(6, 4))
    positions = np.arange(len(reach))
    for k, (key, values) in enumerate(norms.items()):
        axis.bar(positions + 0.27 * (k - 1), values, 0.27, label=labels[key])
    axis.set_yscale("log")
    axis.set_xticks(positions, [f"target {k + 1}" for k in positions])
    axis.set_ylabel("position error [mm]")
    axis.set_title("Kinematic controller on the learned FK")
    axis.legend(fontsize=8)
    return _save(fig, path)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
