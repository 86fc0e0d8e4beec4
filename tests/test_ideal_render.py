"""The ideal reference image: exact geometry, and the corner refiner's pixel-locking it exposes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics
from pipeline.imaging import srgb_encode
from pipeline.vision.corner_error import pattern_scale, project_corners
from pipeline.vision.detect import detect_board
from pipeline.vision.grid import refine_corners
from pipeline.vision.ideal import SUPPORT, filter_weights, ideal_frame, lattice
from pipeline.vision.synthetic import look_at_T_W_C

#: (camera position [m], roll [rad], corner RMS bound [px]): the hover of the fast-preset scale
#: bias (27.1 px squares, image axes along the board's), a lower one, and an oblique view 2.2 m
#: away and 13° off the board's normal, where the refiner's blurred window is no longer
#: point-symmetric about the corner (perspective): 0.015 px there
VIEWS = [([0.0, 0.0, 2.95], 0.0, 0.01), ([0.0, 0.0, 2.9125], 0.0, 0.01),
         ([0.4, -0.3, 2.2], 0.3, 0.02)]  # fmt: skip
#: the detector's corners (each the crossing of its two edges) on every view [px RMS]:
#: 0.0115, 0.0046, 0.0026 (2026-12-25), where cornerSubPix alone is 0.0043, 0.0030, 0.0144;
#: on rendered and noisy frames the crossings are the more precise (docs/vision.md "Corners")
DETECTOR_BOUND_PX = 0.0125


def encoded(cfg, position, roll, name="fast", pixel_filter=("blackman_harris", 1.5)):
    """The ideal frame (8-bit sRGB) and the true corners; Blackman-Harris 1.5 px unless named
    (a box filter's sharp edges pixel-lock the refiner: the test below)."""
    preset = dataclasses.replace(
        cfg.preset(name), pixel_filter=pixel_filter[0], pixel_filter_width_px=pixel_filter[1]
    )
    K = intrinsics(cfg.camera, preset.width_px, preset.height_px).K
    T = look_at_T_W_C(position, [0.0, 0.0, 0.0], roll)
    L = ideal_frame(K, T, cfg.board, cfg.world, preset)
    truth = project_corners(K, np.zeros(5), T, board_corners_W(cfg.board))
    return np.round(srgb_encode(L) * 255).astype(np.uint8), truth


def test_filters_are_cycles_and_the_lattice_fills_the_cell() -> None:
    x = np.linspace(-3, 3, 601)
    for kind, width in (("box", 1.0), ("gaussian", 1.5), ("blackman_harris", 1.5)):
        w = filter_weights(kind, width, x)
        half = SUPPORT[kind] * width / 2
        assert np.all(w[np.abs(x) > half + 1e-9] == 0) and np.all(w[np.abs(x) < half - 0.02] > 0)
        assert np.allclose(w, w[::-1]) and w[300] == w.max()
    pts = lattice(256)
    assert np.all(np.abs(pts) < 0.5) and np.allclose(pts.mean(axis=0), 0.0, atol=0.01)
    assert len(np.unique(np.round(pts[:, 1] * 256).astype(int))) > 200  # no two rows alike


@pytest.mark.parametrize("position, roll, bound_px", VIEWS)
def test_ideal_corners_coincide_with_the_projected_truth(cfg, position, roll, bound_px) -> None:
    img, truth = encoded(cfg, position, roll)
    found = refine_corners(img, truth + 0.4, 5, cfg.vision.subpix_blur_px)
    err = np.linalg.norm(found - truth, axis=1)
    assert np.sqrt(np.mean(err**2)) < bound_px, err.max()
    assert abs(pattern_scale(found, truth) - 1.0) < 5e-5
    det = detect_board(img, cfg.board.inner_corners, board_corners_W(cfg.board), cfg.vision)
    assert det.corners_px is not None
    nearest = np.min(np.linalg.norm(det.corners_px[:, None] - truth[None], axis=2), axis=0)
    assert np.sqrt(np.mean(nearest**2)) < DETECTOR_BOUND_PX


def test_the_raw_refiner_pixel_locks_into_a_scale_error_at_27_px_squares(cfg) -> None:
    """Without the refiner's blur the 2.95 m hover reads 0.05 % small (docs/known-issues.md)."""
    img, truth = encoded(cfg, *VIEWS[0][:2])
    raw = refine_corners(img, truth + 0.4, 5, 0.0)
    assert pattern_scale(raw, truth) - 1.0 < -3e-4
    assert np.sqrt(np.mean(np.linalg.norm(raw - truth, axis=1) ** 2)) > 0.02


def test_a_box_filter_leaves_a_pixel_locking_floor_at_27_px_squares(cfg) -> None:
    """The 2.95 m hover through a 1 px box filter: corners 0.02-0.06 px off even with the
    refiner's blur, the pattern 0.005-0.08 % large (results/2026-12-17-sampling-and-sky.md)."""
    img, truth = encoded(cfg, *VIEWS[0][:2], pixel_filter=("box", 1.0))
    found = refine_corners(img, truth + 0.4, 5, cfg.vision.subpix_blur_px)
    assert 0.02 < np.sqrt(np.mean(np.linalg.norm(found - truth, axis=1) ** 2)) < 0.06
    assert 5e-5 < pattern_scale(found, truth) - 1.0 < 8e-4
