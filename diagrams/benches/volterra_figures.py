"""Box plots of the Volterra bench: Fig. 6.1 (Setups 1-2) and Fig. 6.3/6.4 (Wiener)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402


def plot_setups(metrics: dict, path: Path) -> Path:
    """Fit% of PK, IPK and MPK in Setup 1 and Setup 2 (Fig. 6.1)."""
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.8), sharey=False)
    for axis, setup in zip(axes, (1, 2)):
        fits = metrics["groups"].get(f"setup{setup}", {}).get("fit", {})
        _box(axis, fits, f"Setup {setup}")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def plot_wiener(metrics: dict, path: Path) -> Path:
    """Fit% of MPK and SED-MPK per order and SNR on the Wiener system (Fig. 6.3, 6.4)."""
    names = sorted(name for name in metrics["groups"] if name.startswith("wiener"))
    figure, axes = plt.subplots(1, max(len(names), 1), figsize=(2.6 * max(len(names), 1), 3.8), squeeze=False)
    for axis, name in zip(axes[0], names):
        group = metrics["groups"][name]
        _box(axis, group["fit"], name.replace("wiener_", "").replace("_", " ") + f" ({group['runs']} runs)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _box(axis: Axes, fits: dict, title: str) -> None:
    if fits:
        axis.boxplot(list(fits.values()), tick_labels=list(fits.keys()))
    axis.set_title(title, fontsize=9)
    axis.set_ylabel("Fit %")
    axis.grid(alpha=0.3)
