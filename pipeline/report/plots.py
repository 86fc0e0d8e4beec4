"""Evaluation figures (matplotlib, Agg backend), each written atomically as a PNG.

- :func:`plot_axis_errors`: X, Y, Z position error against time per method (paper Figs. 9-11).
- :func:`plot_top_view`: true and estimated paths seen from above, with the board's outline.
- :func:`contact_sheet`: a grid of frames with the board corners projected from the true pose
  and from the vision pose (and detected corners where the detector gives them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pipeline.files.atomic import atomic_path  # noqa: E402
from pipeline.geometry import FloatArray  # noqa: E402

COLORS = {
    "conventional": "tab:red",
    "hybrid": "tab:blue",
    "ekf": "tab:green",
    "gps_ekf": "tab:orange",
}


def save_figure(fig: Figure, path: Path) -> None:
    """Save ``fig`` as PNG at ``path`` atomically and close it."""
    try:
        with atomic_path(Path(path)) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
    finally:
        plt.close(fig)


def plot_axis_errors(
    path: Path, t_s: FloatArray, p_true_W: FloatArray, p_est_W: Mapping[str, FloatArray], title: str
) -> None:
    """Position error ``p_est - p_true`` [m] per axis against time [s] (paper Figs. 9-11).

    Parameters
    ----------
    p_est_W : {method: (N, 3)}
        Estimates on the same N samples as ``t_s`` and ``p_true_W``.
    """
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, i, name in zip(axes, range(3), "XYZ"):
        for method, p in p_est_W.items():
            ax.plot(t_s, p[:, i] - p_true_W[:, i], lw=0.9, label=method, color=COLORS.get(method))
        ax.set_ylabel(f"{name} error [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", ncol=len(p_est_W), fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    save_figure(fig, path)


def plot_top_view(
    path: Path,
    p_true_W: FloatArray,
    p_est_W: Mapping[str, FloatArray],
    board_outline_W: FloatArray,
    title: str,
) -> None:
    """x-y paths [m] of the truth and each estimate, with the board sheet's outline."""
    fig, ax = plt.subplots(figsize=(7, 7))
    outline = np.vstack([board_outline_W, board_outline_W[:1]])
    ax.fill(outline[:, 0], outline[:, 1], color="0.85", label="board")
    ax.plot(p_true_W[:, 0], p_true_W[:, 1], "k-", lw=1.5, label="truth")
    for method, p in p_est_W.items():
        ax.plot(p[:, 0], p[:, 1], lw=0.9, label=method, color=COLORS.get(method))
    ax.set_xlabel("x_W [m]")
    ax.set_ylabel("y_W [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path)


@dataclass(frozen=True)
class SheetFrame:
    """One tile of the contact sheet."""

    image: np.ndarray  # (H, W) or (H, W, 3) uint8
    label: str
    corners_true_px: FloatArray | None  # (K, 2) projected from the true pose
    corners_vision_px: FloatArray | None  # (K, 2) projected from the vision pose
    corners_detected_px: FloatArray | None  # (K, 2) as detected


def contact_sheet(path: Path, frames: Sequence[SheetFrame], title: str) -> None:
    """Grid of frames with true (green +), vision-pose (red x) and detected (blue o) corners."""
    n = len(frames)
    cols = min(4, max(1, n))
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, f in zip(axes.ravel(), frames):
        ax.imshow(f.image, cmap="gray" if f.image.ndim == 2 else None)
        for pts, style in (
            (f.corners_true_px, dict(marker="+", color="lime", s=18)),
            (f.corners_vision_px, dict(marker="x", color="red", s=14)),
            (f.corners_detected_px, dict(marker="o", facecolors="none", edgecolors="cyan", s=14)),
        ):
            if pts is not None and len(pts):
                ax.scatter(pts[:, 0], pts[:, 1], linewidths=0.8, **style)  # type: ignore[arg-type]
        ax.set_title(f.label, fontsize=8)
    fig.suptitle(title + "  (green +: truth, red x: vision pose, cyan o: detected)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
