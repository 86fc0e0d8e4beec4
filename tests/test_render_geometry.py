"""End to end: detected chessboard corners land on the projected ground-truth corners."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.camera import project
from pipeline.config import load_config
from pipeline.files.renderplan import plan_render
from tests.renderutil import (
    MESH_BOARD,
    board_truth_px,
    detect_corners,
    looking_at_board,
    match_orderings,
    pose_run,
)

pytestmark = [pytest.mark.bpy, pytest.mark.slow]

#: Oblique views (roll, pitch, yaw [deg], distance [m], optical-axis target on the board [m]).
VIEWS = [
    ((20.0, -15.0, 30.0), 2.3, (0.02, -0.03, 0.0)),
    ((-10.0, 25.0, -60.0), 2.3, (0.0, 0.0, 0.0)),
]


def test_detected_corners_match_ground_truth_to_a_fraction_of_a_pixel(tmp_path: Path) -> None:
    """320 x 180 frames at 16 samples: mean offset < 0.05 px per axis, RMS < 0.15 px.

    The ``test`` preset's 4 samples leave enough edge noise for ~0.15 px RMS scatter of the
    refined corners; 16 samples (set here, recorded in the run's config) bring it to ~0.06 px.
    """
    from blender.render import render_run

    cfg = load_config(overrides={"render": {"presets": {"test": {"samples": 16}}}})
    run = pose_run(tmp_path / "run", cfg, [looking_at_board(cfg, e, d, t) for e, d, t in VIEWS])
    render_run(run, "test", progress=False)
    plan = plan_render(run, "test")
    pattern = cfg.board.inner_corners
    errors = []
    for frame in plan.frames:
        detected = detect_corners(frame.png, pattern)
        assert detected is not None, f"no board found in {frame.png}"
        truth = board_truth_px(cfg, plan.intrinsics.K, frame.T_W_C)
        errors.append(err := match_orderings(detected, truth, pattern))
        assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.15
        _check_board_orientation(frame.png, plan.intrinsics.K, frame.T_W_C, cfg.board.square_m)
    all_err = np.concatenate(errors)
    assert np.all(np.abs(all_err.mean(axis=0)) < 0.05), all_err.mean(axis=0)
    assert np.sqrt(np.mean(np.sum(all_err**2, axis=1))) < 0.15


def _check_board_orientation(png: Path, K: np.ndarray, T_W_C: np.ndarray, square_m: float) -> None:
    """The square at the -x_W, -y_W corner is black, its +x_W neighbour white (not mirrored)."""
    gray = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).astype(float)
    cfg = load_config()
    x0 = -cfg.board.squares_x * square_m / 2 + square_m / 2
    y0 = -cfg.board.squares_y * square_m / 2 + square_m / 2
    centres = np.array([[x0, y0, 0.0], [x0 + square_m, y0, 0.0]])
    (ub, vb), (uw, vw) = np.round(project(K, T_W_C, centres)).astype(int)
    assert gray[vb, ub] < 80 < 160 < gray[vw, uw]


def _corner_errors_and_frames(
    run_dir: Path, keys: dict, seed: int, views: list
) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Render ``views`` with the ``test`` preset changed by ``keys`` at Cycles seed ``seed``: the
    detected corners' errors against the projected truth (all frames), the grey frames and
    each frame's mask of the printed squares (the inner corners' hull: no ground in it)."""
    from blender.render import render_run

    cfg = load_config(overrides={"render": {"presets": {"test": keys}}})
    run = pose_run(run_dir, cfg, [looking_at_board(cfg, e, d, t) for e, d, t in views], seed)
    render_run(run, "test", progress=False)
    plan = plan_render(run, "test")
    errs, grays, masks = [], [], []
    for frame in plan.frames:
        detected = detect_corners(frame.png, cfg.board.inner_corners)
        assert detected is not None, f"no board found in {frame.png}"
        truth = board_truth_px(cfg, plan.intrinsics.K, frame.T_W_C)
        errs.append(match_orderings(detected, truth, cfg.board.inner_corners))
        grays.append(cv2.imread(str(frame.png), cv2.IMREAD_GRAYSCALE).astype(float))
        hull = cv2.convexHull(np.round(truth).astype(np.int32))
        masks.append(cv2.fillConvexPoly(np.zeros(grays[-1].shape, np.uint8), hull, 1) > 0)
    return np.concatenate(errs), grays, masks


def test_one_sample_draws_the_board_image_as_a_game_engine_does(tmp_path: Path) -> None:
    """`paper`'s way of drawing (1 sample, the board an image under Cubic filtering) at
    320 x 180 (24 texels a square, 17 px squares): Cycles' one sample of a pixel goes through
    its centre whatever the seed (two Cycles seeds differ on the board's edges by no more than
    on a flat print: the physical sky's noise, no coverage noise), and the corners land on the
    projected truth to < 0.02 px mean per axis and < 0.08 px RMS on oblique views (the mesh
    board at 16 samples: ≈ 0.06 px), where the mesh board at 1 sample is aliased to 0.16 px."""

    def corners(keys: dict, seed: int) -> tuple[np.ndarray, list[np.ndarray]]:
        name = f"run-{keys['board_texels_per_square']}-{seed}"
        return _corner_errors_and_frames(tmp_path / name, keys, seed, VIEWS)[:2]

    def rms(err: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))

    image = {"samples": 1, "board_texels_per_square": 24, "texture_interpolation": "Cubic"}
    assert MESH_BOARD["board_texels_per_square"] != image["board_texels_per_square"]
    err, frames = corners(image, 0)
    assert np.all(np.abs(err.mean(axis=0)) < 0.02) and rms(err) < 0.08, (err.mean(axis=0), rms(err))
    _, other_seed = corners(image, 1)
    for a, b in zip(frames, other_seed):
        gy, gx = np.gradient(a)
        edges = np.hypot(gx, gy) > 20.0
        flat = np.abs(a - b)[~edges].mean()
        assert 0.5 < flat and np.abs(a - b)[edges].mean() < 1.5 * flat  # other noise, same kind
    mesh_err, _ = corners({"samples": 1, **MESH_BOARD}, 0)
    assert rms(mesh_err) > 2.0 * rms(err), (rms(mesh_err), rms(err))


def test_supersampling_antialiases_the_mesh_board_without_edge_noise(tmp_path: Path) -> None:
    """``supersample: 2`` at one sample (an ordered 2 x 2 grid of pixel-centre samples in every
    pixel): the mesh board's edges are antialiased the same way in every pixel, so two Cycles
    seeds differ on them by no more than on the flat print (the sky's noise), where four samples
    a pixel (the same rays, at random places in each pixel) differ on them by more than twice
    as much; and its corners land on the projected truth closer than the four samples' do."""

    def frames(keys: dict, seed: int) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
        name = f"run-{keys.get('supersample', 1)}-{keys['samples']}-{seed}"
        return _corner_errors_and_frames(tmp_path / name, {**MESH_BOARD, **keys}, seed, VIEWS[:1])

    def edge_to_flat(a: list[np.ndarray], b: list[np.ndarray], squares: list[np.ndarray]) -> float:
        ratios = []  # on the printed squares only: the ground's stones have edges of their own
        for x, y, inside in zip(a, b, squares):
            gy, gx = np.gradient(x)
            edges = np.hypot(gx, gy) > 20.0
            diff = np.abs(x - y)
            ratios.append(diff[edges & inside].mean() / diff[~edges & inside].mean())
        return float(np.mean(ratios))

    def rms(err: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))

    grid, four = {"supersample": 2, "samples": 1}, {"samples": 4}
    (grid_err, g0, squares), (_, g1, _) = frames(grid, 0), frames(grid, 1)
    (four_err, f0, _), (_, f1, _) = frames(four, 0), frames(four, 1)
    r_grid, r_four = edge_to_flat(g0, g1, squares), edge_to_flat(f0, f1, squares)
    assert r_grid < 1.5 and r_four > 2.0 * r_grid, (r_grid, r_four)  # measured 1.09, 5.1
    assert rms(grid_err) < 0.75 * rms(four_err), (rms(grid_err), rms(four_err))  # 0.081, 0.156
