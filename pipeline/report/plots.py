"""Evaluation figures (matplotlib, Agg backend), each written atomically as a PNG.

- :func:`axis_errors_figure` (:func:`plot_axis_errors` writes it): X, Y, Z absolute position
  error against time (paper Figs. 9-11), every method in each axis' panel on a logarithmic
  scale, so a method within millimetres stays readable beside one drifting by 100 m.
- :func:`top_view_figure` (:func:`plot_top_view` writes it): true and estimated paths seen from
  above, with the board's outline, in the view of the truth and the board.
- :func:`contact_sheet_figure` (:func:`contact_sheet` writes it): a grid of frames with the
  board corners projected from the true pose and from the vision pose (and detected corners
  where the detector gives them); every frame fills its cell, a frame without a board is marked.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import ticker  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pipeline.files.atomic import atomic_path  # noqa: E402
from pipeline.geometry import FloatArray  # noqa: E402

COLORS = {
    "conventional": "tab:red",
    "hybrid": "tab:blue",
    "ekf": "tab:green",
    "gps_ekf": "tab:orange",
}

#: length units of an error axis, largest first: (name, factor from metres, smallest peak [m])
LENGTH_UNITS = (("m", 1.0, 1.0), ("cm", 1e2, 1e-2), ("mm", 1e3, 0.0))


def save_figure(fig: Figure, path: Path) -> None:
    """Save ``fig`` at ``path`` atomically and close it: PNG, or JPEG (quality 90) for a path
    ending ``.jpg`` (photographs: a tenth of the PNG's size)."""
    jpeg = Path(path).suffix.lower() in (".jpg", ".jpeg")
    kwargs = {"quality": 90} if jpeg else {"compress_level": 1}
    try:
        with atomic_path(Path(path)) as tmp:
            fig.savefig(tmp, format="jpeg" if jpeg else "png", dpi=110, pil_kwargs=kwargs)
    finally:
        plt.close(fig)


def length_unit(length_m: float) -> tuple[str, float]:
    """The unit to write the length ``length_m`` [m] in: (name, factor from metres).

    Metres from 1 m up, centimetres from 1 cm, millimetres below (and for a NaN: metres).
    """
    if not np.isfinite(length_m):
        return "m", 1.0
    return next((name, f) for name, f, floor in LENGTH_UNITS if abs(length_m) >= floor)


def format_length(length_m: float, _pos: object = None) -> str:
    """``length_m`` [m] in its :func:`length_unit` ("2 mm", "10 cm", "100 m"): a tick label."""
    unit, f = length_unit(length_m)
    return f"{f * length_m:.3g} {unit}"


def error_floor(err_abs: FloatArray) -> float:
    """The lower end [m] of a log axis of the absolute errors ``err_abs`` (any shape).

    A decade under a tenth of the median non-zero error of the least-erring method: every
    method's band is drawn, the dips of an error crossing zero run off the bottom.
    """
    pos = err_abs[np.isfinite(err_abs) & (err_abs > 0)]
    if not len(pos):
        return 1e-3
    return float(10.0 ** np.floor(np.log10(0.1 * np.median(pos))))


def axis_errors_figure(
    t_s: FloatArray, p_true_W: FloatArray, p_est_W: Mapping[str, FloatArray], title: str
) -> Figure:
    """Absolute position error ``|p_est - p_true|`` per axis against time (paper Figs. 9-11).

    A panel per axis (X, Y, Z), every method in each, on one logarithmic scale labelled in
    mm/cm/m, so an estimate within millimetres reads beside one drifting by 100 m; the scale's
    lower end is :func:`error_floor` of the least-erring method, and the legend gives each
    method's 3-D position RMS.

    Parameters
    ----------
    t_s : (N,)
        Sample times [s].
    p_true_W : (N, 3)
        True positions [m].
    p_est_W : {method: (N, 3)}
        Estimates [m] on the same N samples as ``t_s`` and ``p_true_W``.
    title : str
        The figure's title (the run and its conditions).

    Returns
    -------
    Figure
        Not yet saved (:func:`plot_axis_errors` saves it).
    """
    err = {
        m: np.abs(np.asarray(p, dtype=float) - np.asarray(p_true_W, dtype=float))
        for m, p in p_est_W.items()
    }
    rms = {
        m: float(np.sqrt(np.nanmean(np.sum(e**2, axis=1)))) if np.isfinite(e).any() else np.nan
        for m, e in err.items()
    }
    # the most accurate on top: a millimetre band is not buried under a sawtooth of centimetres
    by_error = sorted(err, key=lambda m: -rms[m] if np.isfinite(rms[m]) else -np.inf)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, sharey=True, layout="constrained")
    for ax, i, name in zip(axes, range(3), "XYZ"):
        for method, e in err.items():
            ax.plot(
                t_s, e[:, i], lw=0.8, color=COLORS.get(method),
                label=f"{method} (RMS {format_length(rms[method])})",
                zorder=2 + by_error.index(method) / len(err),
            )  # fmt: skip
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(ticker.LogLocator(numticks=12))
        ax.yaxis.set_major_formatter(ticker.FuncFormatter(format_length))
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_ylabel(f"|{name} error|")
        ax.grid(alpha=0.3)
        ax.grid(alpha=0.12, which="minor", axis="y")
    if err:
        floors = [error_floor(e) for e in err.values()]
        peak = max(float(np.nanmax(e)) if np.isfinite(e).any() else 0.0 for e in err.values())
        axes[0].set_ylim(min(floors), max(2.0 * peak, 10.0 * min(floors)))
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4,
                   fontsize=8, frameon=False)  # fmt: skip
    else:
        axes[1].text(0.5, 0.5, "no estimate on every ground-truth sample", ha="center",
                     va="center", transform=axes[1].transAxes)  # fmt: skip
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=9)
    return fig


def plot_axis_errors(
    path: Path, t_s: FloatArray, p_true_W: FloatArray, p_est_W: Mapping[str, FloatArray], title: str
) -> None:
    """Write :func:`axis_errors_figure` as a PNG at ``path``."""
    save_figure(axis_errors_figure(t_s, p_true_W, p_est_W, title), path)


def top_view_figure(
    p_true_W: FloatArray,
    p_est_W: Mapping[str, FloatArray],
    board_outline_W: FloatArray,
    title: str,
) -> Figure:
    """x-y paths [m] of the truth and each estimate, with the board sheet's outline.

    The view is a square over the truth's and the board's extent (a quarter of it, at least
    0.5 m, around): an estimate drifting out of it is cut at its edge, and its legend entry says
    how far from the truth it went, so a drift of 100 m does not shrink the flight to a dot.

    Returns
    -------
    Figure
        Not yet saved (:func:`plot_top_view` saves it).
    """
    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    outline = np.vstack([board_outline_W, board_outline_W[:1]])
    ax.fill(outline[:, 0], outline[:, 1], color="0.85", label="board")
    ax.plot(p_true_W[:, 0], p_true_W[:, 1], "k-", lw=1.5, label="truth")
    seen = np.vstack([p_true_W[:, :2], board_outline_W[:, :2]])
    seen = seen[np.isfinite(seen).all(axis=1)]
    lo, hi = seen.min(axis=0), seen.max(axis=0)
    half = 0.5 * float(np.max(hi - lo)) + max(0.25 * float(np.max(hi - lo)), 0.5)
    lo, hi = 0.5 * (lo + hi) - half, 0.5 * (lo + hi) + half  # a square view: equal axes
    for method, p in p_est_W.items():
        xy = np.asarray(p, dtype=float)[:, :2]
        label = method
        out = ((xy < lo) | (xy > hi)).any(axis=1)
        if out.any():
            far = float(np.nanmax(np.linalg.norm(xy - p_true_W[:, :2], axis=1)))
            label = f"{method} (leaves the view: up to {format_length(far)} off)"
        ax.plot(xy[:, 0], xy[:, 1], lw=0.9, label=label, color=COLORS.get(method))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x_W [m]")
    ax.set_ylabel("y_W [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return fig


def plot_top_view(
    path: Path,
    p_true_W: FloatArray,
    p_est_W: Mapping[str, FloatArray],
    board_outline_W: FloatArray,
    title: str,
) -> None:
    """Write :func:`top_view_figure` as a PNG at ``path``."""
    save_figure(top_view_figure(p_true_W, p_est_W, board_outline_W, title), path)


@dataclass(frozen=True)
class SheetFrame:
    """One tile of the contact sheet."""

    image: np.ndarray  # (H, W) or (H, W, 3) uint8
    label: str
    corners_true_px: FloatArray | None  # (K, 2) projected from the true pose
    corners_vision_px: FloatArray | None  # (K, 2) projected from the vision pose
    corners_detected_px: FloatArray | None  # (K, 2) as detected
    found: bool = True  # the detect stage accepted a pose on this frame


def contact_sheet_figure(
    frames: Sequence[SheetFrame], title: str, *, legend: bool = True
) -> Figure:
    """Grid of frames with true (green +), vision-pose (red x) and detected (cyan o) corners.

    Every frame fills its cell: the axes show the image's extent whatever its corners project
    to (true corners of a board out of view fall outside the image and are not drawn), so a
    frame without a board is drawn at the size and place of any other, framed in red under a red
    "NO BOARD" title.

    Returns
    -------
    Figure
        Not yet saved (:func:`contact_sheet` saves it).
    """
    n = len(frames)
    cols = min(4, max(1, n))
    rows = int(np.ceil(n / cols))
    aspect = max((f.image.shape[0] / f.image.shape[1] for f in frames), default=0.5625)
    fig, axes = plt.subplots(
        rows, cols, figsize=(4 * cols, (4 * aspect + 0.35) * rows + 0.5), squeeze=False,
        layout="constrained",
    )  # fmt: skip
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    for ax, f in zip(axes.ravel(), frames):
        h, w = f.image.shape[:2]
        ax.imshow(f.image, cmap="gray" if f.image.ndim == 2 else None)
        for pts, style in (
            (f.corners_true_px, dict(marker="+", color="lime", s=18)),
            (f.corners_vision_px, dict(marker="x", color="red", s=14)),
            (f.corners_detected_px, dict(marker="o", facecolors="none", edgecolors="cyan", s=14)),
        ):
            if pts is not None and len(pts):
                ax.scatter(pts[:, 0], pts[:, 1], linewidths=0.8, **style)  # type: ignore[arg-type]
        ax.set_xlim(-0.5, w - 0.5)  # the image's extent, not the corners' (imshow's own)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_color("0.5" if f.found else "red")
            spine.set_linewidth(0.5 if f.found else 2.5)
        if f.found:
            ax.set_title(f.label, fontsize=8)
        else:  # the mark sits in the title, over the frame: it hides none of the image
            ax.set_title(f"NO BOARD  {f.label}", fontsize=8, color="red", fontweight="bold")
    key = "\n(green +: truth, red x: vision pose, cyan o: detected)" if legend else ""
    fig.suptitle(title + key, fontsize=9)
    return fig


def contact_sheet(
    path: Path, frames: Sequence[SheetFrame], title: str, *, legend: bool = True
) -> None:
    """Write :func:`contact_sheet_figure` as a PNG at ``path`` (``legend``: the corner marks'
    key under the title)."""
    save_figure(contact_sheet_figure(frames, title, legend=legend), path)


def plot_consistency(
    path: Path,
    curves: Mapping[str, Mapping[str, tuple[FloatArray, tuple[float, float]]]],
    dt_s: float,
    title: str,
) -> None:
    """The Monte Carlo average NEES over time, one panel per trajectory: each block's curve
    (``curves[traj][block] = (ε̄_k, χ² interval)``) with its interval as a band (log scale)."""
    fig, axes = plt.subplots(1, len(curves), figsize=(12, 4.6), squeeze=False)
    for ax, (traj, blocks) in zip(axes[0], curves.items()):
        for (block, (avg, (lo, hi))), colour in zip(blocks.items(), ("C0", "C1", "C2", "C3")):
            t = np.arange(len(avg)) * dt_s
            ax.plot(t, avg, colour, lw=1, label=block)
            ax.axhspan(lo, hi, color=colour, alpha=0.12)
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("NEES averaged over the runs")
        ax.set_title(traj)
        ax.legend(fontsize=8)
    lines = textwrap.wrap(title, 170)
    fig.suptitle("\n".join(lines), fontsize=8)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.022 * len(lines)))
    save_figure(fig, path)
