"""Figures of the inverse-dynamics bench: the nMSE box plot of Fig. 3.2, the GMSE
curve of Fig. 3.3 and the UR10 nMSE bars of Fig. 3.4."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BOX_ORDER = ("FE", "PP", "SP", "GIP", "RBF", "NN")     # model-based left, data-driven right


def plot_nmse_boxes(nmse: dict[str, list[list[float]]], path: Path) -> Path:
    """nmse[estimator] = runs × joints; one panel a joint, log scale (Fig. 3.2)."""
    names = [name for name in BOX_ORDER if nmse.get(name)]
    joints = len(next(iter(nmse.values()))[0]) if names else 0
    figure, axes = plt.subplots(1, max(joints, 1), figsize=(3.0 * max(joints, 1), 3.6), squeeze=False)
    for j, axis in enumerate(axes[0][:joints]):
        axis.boxplot([[run[j] for run in nmse[name]] for name in names], tick_labels=names)
        axis.set_yscale("log")
        axis.set_title(f"joint {j + 1}", fontsize=9)
        axis.grid(alpha=0.3)
    axes[0][0].set_ylabel("nMSE")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_gmse_curve(sizes: list[int], gmse: dict[str, list[float]], path: Path,
                    prefix: dict[str, list[float]] | None = None) -> Path:
    """GMSE on the test set against the number of training samples (Fig. 3.3); `prefix`,
    the same estimators trained on the record's first samples, dashed in the same colours."""
    figure, axis = plt.subplots(figsize=(6.4, 3.6))
    for name, values in gmse.items():
        line, = axis.plot(sizes, values, marker="o", label=name)
        if prefix and name in prefix:
            axis.plot(sizes, prefix[name], linestyle="--", marker=".", color=line.get_color(),
                      label=f"{name}, first samples")
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xticks(sizes, [str(size) for size in sizes])
    axis.xaxis.set_minor_locator(plt.NullLocator())
    axis.set_xlabel("training samples")
    axis.set_ylabel("GMSE [N²·m²]")
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_joint_nmse_bars(nmse: dict[str, list[float]], path: Path) -> Path:
    """nmse[estimator] = one value a joint, grouped bars per joint, log scale (Fig. 3.4)."""
    names = list(nmse)
    joints = len(nmse[names[0]]) if names else 0
    width = 0.8 / max(len(names), 1)
    figure, axis = plt.subplots(figsize=(1.2 * max(joints, 1) + 2.0, 3.6))
    for k, name in enumerate(names):
        axis.bar([j + (k - (len(names) - 1) / 2) * width for j in range(joints)], nmse[name],
                 width=width, label=name)
    axis.set_xticks(range(joints), [f"joint {j + 1}" for j in range(joints)])
    axis.set_yscale("log")
    axis.set_ylabel("nMSE")
    axis.grid(alpha=0.3, axis="y")
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
