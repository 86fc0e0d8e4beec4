"""The evaluation figures as a reader needs them: every curve visible, every frame in its cell."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from pipeline.report import plots
from pipeline.report.plots import (
    SheetFrame,
    axis_errors_figure,
    contact_sheet_figure,
    top_view_figure,
)


@pytest.fixture
def drift_and_millimetres():
    """10 s at 100 Hz: ``conventional`` drifts to 100 m, ``ekf`` stays within 3 mm."""
    rng = np.random.default_rng(0)
    t = np.arange(1001) * 0.01
    truth = np.column_stack([np.sin(t), np.cos(t), 3.0 + 0.1 * t])
    drift = truth + (t[:, None] / t[-1]) ** 2 * np.array([100.0, -60.0, 20.0])
    ekf = truth + rng.normal(0.0, 1e-3, truth.shape).clip(-3e-3, 3e-3)
    return t, truth, {"conventional": drift, "ekf": ekf}


def test_millimetre_errors_stay_readable_beside_a_100_m_drift(drift_and_millimetres):
    t, truth, ests = drift_and_millimetres
    fig = axis_errors_figure(t, truth, ests, "run r")
    try:
        assert [ax.get_ylabel() for ax in fig.axes] == ["|X error|", "|Y error|", "|Z error|"]
        for ax in fig.axes:
            assert ax.get_yscale() == "log"
            lo, hi = ax.get_ylim()
            decades = np.log10(hi / lo)
            lines = {ln.get_label().split()[0]: ln.get_ydata() for ln in ax.get_lines()}
            assert set(lines) == set(ests)  # every estimator in every axis' panel
            for y in lines.values():
                y = np.asarray(y)[1:]  # the first sample's error is ~0 for both
                inside = (y >= lo) & (y <= hi)
                assert inside.mean() > 0.9  # the curve is on the axes, not off its scale
                # and it spans a visible share of the height, not a line at an edge
                assert np.log10(np.median(y) / lo) > 0.1 * decades
                assert np.log10(hi / np.median(y)) > 0.05 * decades
        (legend,) = fig.legends
        texts = [x.get_text() for x in legend.get_texts()]
        assert texts[0].startswith("conventional (RMS") and texts[0].endswith(" m)")
        assert texts[1].startswith("ekf (RMS") and texts[1].endswith(" mm)")
    finally:
        plt.close(fig)


def test_length_labels_pick_the_unit():
    assert [plots.format_length(v) for v in (100.0, 1.0, 0.05, 0.002, 1e-4)] == [
        "100 m", "1 m", "5 cm", "2 mm", "0.1 mm"
    ]  # fmt: skip


def test_the_top_view_shows_the_flight_not_the_drift(drift_and_millimetres):
    t, truth, ests = drift_and_millimetres
    board = np.array([[-0.5, -0.4, 0.0], [0.5, -0.4, 0.0], [0.5, 0.4, 0.0], [-0.5, 0.4, 0.0]])
    fig = top_view_figure(truth, ests, board, "run r")
    try:
        (ax,) = fig.axes
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        assert x0 < truth[:, 0].min() and truth[:, 0].max() < x1 and x1 - x0 < 5.0
        assert y0 < truth[:, 1].min() and truth[:, 1].max() < y1 and y1 - y0 < 5.0
        labels = [x.get_text() for x in ax.get_legend().get_texts()]
        assert labels[:2] == ["board", "truth"] and labels[3] == "ekf"  # the ekf stays in view
        assert (
            labels[2].startswith("conventional (leaves the view: up to ") and " m off" in labels[2]
        )
    finally:
        plt.close(fig)


def sheet_frames(h=90, w=160):
    """A found frame and frames without a board: corners far off the image, behind the camera."""
    img = np.full((h, w, 3), 90, np.uint8)
    gx, gy = np.meshgrid(np.linspace(50, 110, 4), np.linspace(30, 60, 3))
    inside = np.column_stack([gx.ravel(), gy.ravel()])
    far = inside + np.array([4000.0, -2500.0])  # a random start: the board far out of view
    behind = np.full_like(inside, np.nan)
    return [
        SheetFrame(img, "0.0 s: no_board", far, None, None, found=False),
        SheetFrame(img, "0.5 s: ok", inside, inside + 0.5, inside),
        SheetFrame(img, "1.0 s: out_of_view", behind, None, None, found=False),
        SheetFrame(img, "1.5 s: ok", inside, inside - 0.5, None),
        SheetFrame(img, "2.0 s: ok", inside, inside, None),
        SheetFrame(img, "2.5 s: no_board", far, None, None, found=False),
    ]


def test_a_frame_without_a_board_fills_its_cell_as_a_found_one():
    frames = sheet_frames()
    fig = contact_sheet_figure(frames, "run r")
    try:
        fig.canvas.draw()
        cells = fig.axes[: len(frames)]
        boxes = np.array([ax.get_window_extent().bounds for ax in cells])  # x0, y0, w, h
        assert np.allclose(boxes[:, 2:], boxes[1, 2:], atol=0.5)  # one size for every cell
        cols = 4
        for k, box in enumerate(boxes):  # and each at its row's height and column's place
            assert box[1] == pytest.approx(boxes[(k // cols) * cols][1], abs=0.5)
            if k >= cols:
                assert box[0] == pytest.approx(boxes[k - cols][0], abs=0.5)
        for ax, box in zip(cells, boxes):  # the image fills the cell
            (im,) = ax.get_images()
            assert np.allclose(im.get_window_extent().bounds, box, atol=1.0)
        for ax, f in zip(cells, frames):
            assert ("NO BOARD" in ax.get_title()) is (not f.found)
            assert f.label in ax.get_title()
    finally:
        plt.close(fig)
