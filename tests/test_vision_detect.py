"""Bounded-time detection on synthetic frames: corners land on the truth, clutter is rejected."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics, project
from pipeline.config import Config
from pipeline.geometry import transform
from pipeline.vision import synthetic as syn
from pipeline.vision.detect import Prior, detect_board
from pipeline.vision.grid import assemble_grid, canonical_chirality

W, H = 640, 360


@pytest.fixture(scope="module")
def K(cfg: Config) -> np.ndarray:
    return intrinsics(cfg.camera, W, H).K


@pytest.fixture(scope="module")
def views(cfg: Config, K: np.ndarray) -> list[np.ndarray]:
    return syn.sample_views(
        K, cfg.board, W, H, 8, np.random.default_rng(0), distance_m=(1.5, 4.5),
        tilt_deg=(0.0, 35.0), roll_deg=180.0, target_jitter_m=0.4, margin_px=4.0,
    )  # fmt: skip


def _order_error(found: np.ndarray, truth: np.ndarray) -> float:
    """Largest corner error [px] for the better of the two 180°-symmetric orders."""
    return min(np.abs(found - truth).max(), np.abs(found[::-1] - truth).max())


@pytest.mark.parametrize("ground", ["fractal", "tiles", "noise", "blank"])
def test_corners_land_on_projected_truth(
    cfg: Config, K: np.ndarray, views: list, ground: str
) -> None:
    rng = np.random.default_rng(1)
    corners_W = board_corners_W(cfg.board)
    for T_W_C in views:
        f = syn.synthetic_frame(K, T_W_C, cfg.board, W, H, rng, ground=ground)
        det = detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision)
        assert det.found, det.reason
        assert det.corners_px is not None
        assert _order_error(det.corners_px, f.corners_px) < 0.25
        # Canonical chirality: one of the two orders matches, never a mirrored one.
        assert np.abs(det.corners_px - f.corners_px).max() < 0.25 or (
            np.abs(det.corners_px[::-1] - f.corners_px).max() < 0.25
        )


def test_mean_corner_error_is_subpixel(cfg: Config, K: np.ndarray, views: list) -> None:
    rng = np.random.default_rng(2)
    corners_W = board_corners_W(cfg.board)
    errs = []
    for T_W_C in views:
        f = syn.synthetic_frame(K, T_W_C, cfg.board, W, H, rng, noise_std=0.0)
        det = detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision)
        assert det.corners_px is not None
        d = (
            det.corners_px
            if np.abs(det.corners_px - f.corners_px).max() < 1
            else det.corners_px[::-1]
        )
        errs.append(d - f.corners_px)
    e = np.concatenate(errs)
    assert np.abs(e.mean(axis=0)).max() < 0.03
    assert np.sqrt(np.mean(np.sum(e**2, axis=1))) < 0.1


@pytest.mark.parametrize(
    ("ground", "reason"),
    [
        ("noise", "no_board"),
        ("fractal", "no_board"),
        ("tiles", "no_board"),
        ("blank", "no_board"),  # 25 grey levels of shading: stretched, then no X-corners
    ],
)
def test_frames_without_board_are_rejected_fast(cfg: Config, ground: str, reason: str) -> None:
    """1080p frames without the board: rejected with a reason, in milliseconds of CPU time
    (plain findChessboardCorners spends ~25 s on 1080p noise)."""
    rng = np.random.default_rng(3)
    img = syn.draw_frame(np.eye(3), None, cfg.board, 1920, 1080, rng, ground=ground)
    t0 = time.thread_time()
    det = detect_board(img, cfg.board.inner_corners, board_corners_W(cfg.board), cfg.vision)
    cpu_ms = (time.thread_time() - t0) * 1e3
    assert not det.found and det.reason == reason
    assert cpu_ms < 40.0


def test_prior_searches_the_predicted_region(cfg: Config, K: np.ndarray, views: list) -> None:
    rng = np.random.default_rng(4)
    corners_W = board_corners_W(cfg.board)
    f = syn.synthetic_frame(K, views[0], cfg.board, W, H, rng)
    det = detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision, Prior(views[0], K))
    assert det.found and det.roi_px is not None
    x0, y0, x1, y1 = det.roi_px
    assert (x1 - x0) * (y1 - y0) < W * H or det.roi_px == (0, 0, W, H)
    uv = project(K, views[0], corners_W)
    assert np.all((uv[:, 0] >= x0) & (uv[:, 0] < x1) & (uv[:, 1] >= y0) & (uv[:, 1] < y1))
    assert _order_error(det.corners_px, f.corners_px) < 0.25


def test_prior_out_of_view(cfg: Config, K: np.ndarray) -> None:
    """A confident prior that puts the board outside the frame ends the search at once."""
    T_far = syn.look_at_T_W_C([20.0, 0.0, 3.0], [20.0, 0.0, 0.0], 0.0)
    img = np.zeros((H, W), np.uint8)
    det = detect_board(img, (7, 5), board_corners_W(cfg.board), cfg.vision, Prior(T_far, K))
    assert det.reason == "out_of_view"
    behind = transform(np.diag([1.0, 1.0, 1.0]), [0.0, 0.0, 3.0])  # looks up, away from the board
    det = detect_board(img, (7, 5), board_corners_W(cfg.board), cfg.vision, Prior(behind, K))
    assert det.reason == "out_of_view"


def test_wrong_prior_falls_back_to_full_search(cfg: Config, K: np.ndarray, views: list) -> None:
    rng = np.random.default_rng(5)
    f = syn.synthetic_frame(K, views[1], cfg.board, W, H, rng)
    off = syn.look_at_T_W_C([0.9, 0.6, 3.0], [0.9, 0.6, 0.0], 0.0)  # board predicted elsewhere
    vision = dataclasses.replace(cfg.vision, budget_ms=1e4)  # logic, not timing, under test
    det = detect_board(f.image, (7, 5), board_corners_W(cfg.board), vision, Prior(off, K, False))
    assert det.found, det.reason


def test_the_budget_counts_work_not_the_clock(cfg: Config, K: np.ndarray, views: list,
                                              monkeypatch) -> None:  # fmt: skip
    """Which stages run is the frame's: under a clock 100 times slower (a loaded machine) the
    wrong prior's frame is still searched again and found, to the same bits; the work it
    counted (at WORK_MS's rates) is the same, and a budget below that work stops the retry
    whatever the clock says."""
    from pipeline.vision import detect as D

    f = syn.synthetic_frame(K, views[1], cfg.board, W, H, np.random.default_rng(5))
    off = Prior(syn.look_at_T_W_C([0.9, 0.6, 3.0], [0.9, 0.6, 0.0], 0.0), K, False)
    corners_W = board_corners_W(cfg.board)
    first = detect_board(f.image, (7, 5), corners_W, cfg.vision, off)
    assert first.found and first.work["search"] == 2.0, (first.reason, first.work)
    assert first.work_ms == pytest.approx(sum(D.WORK_MS[k] * v for k, v in first.work.items()))
    # two searches and the refinement, which no budget stops: 10.1 ms of work (2026-12-25)
    assert 0.5 * cfg.vision.budget_ms < first.work_ms < 1.5 * cfg.vision.budget_ms
    ticks = iter(np.arange(0.0, 1e3, 0.05))  # each look at the thread's clock: 50 ms later
    monkeypatch.setattr(D.time, "thread_time", lambda: next(ticks))
    slow = detect_board(f.image, (7, 5), corners_W, cfg.vision, off)
    assert slow.found and slow.detect_cpu_ms > 2 * cfg.vision.budget_ms
    np.testing.assert_array_equal(slow.corners_px, first.corners_px)
    assert slow.work == first.work
    # the retry starts while the work is under half the budget: w1, the first look's, decides
    w1 = detect_board(f.image, (7, 5), corners_W, dataclasses.replace(cfg.vision, budget_ms=0.0),
                      off).work_ms  # fmt: skip
    for budget, retried in ((1.99 * w1, False), (2.01 * w1, True)):
        det = detect_board(f.image, (7, 5), corners_W,
                           dataclasses.replace(cfg.vision, budget_ms=budget), off)  # fmt: skip
        assert det.found == retried and det.work["search"] == 1.0 + retried, (budget, det.work)
        assert det.reason == ("ok" if retried else "budget")


def test_colour_and_16_bit_frames(cfg: Config, K: np.ndarray, views: list) -> None:
    rng = np.random.default_rng(6)
    f = syn.synthetic_frame(K, views[2], cfg.board, W, H, rng)
    bgr = np.repeat(f.image[:, :, None], 3, axis=2)
    for img in (bgr, f.image.astype(np.uint16) * 257):
        det = detect_board(img, (7, 5), board_corners_W(cfg.board), cfg.vision)
        assert det.found, det.reason


def test_canonical_chirality_undoes_a_mirror() -> None:
    i, j = np.meshgrid(np.arange(7), np.arange(5))
    grid = np.column_stack([100 + 10.0 * i.ravel(), 100 - 10.0 * j.ravel()])  # +j goes up
    assert np.array_equal(canonical_chirality(grid, (7, 5)), grid)
    mirrored = grid.reshape(5, 7, 2)[::-1].reshape(-1, 2)
    assert np.array_equal(canonical_chirality(mirrored, (7, 5)), grid)


def test_grid_assembly_ignores_duplicates_and_stray_corners() -> None:
    i, j = np.meshgrid(np.arange(7), np.arange(5))
    H = np.array([[20.0, 3.0, 100.0], [-2.0, 18.0, 80.0], [0.002, 0.001, 1.0]])
    g = np.column_stack([i.ravel(), j.ravel(), np.ones(35)]) @ H.T
    grid = g[:, :2] / g[:, 2:]
    strong = np.column_stack([grid, np.full(35, 5.0)])
    extra = np.array(
        [
            [grid[0, 0] + 1.5, grid[0, 1], 4.0],  # duplicate peak beside a corner
            [grid[6, 0] + 20.0, grid[6, 1] - 2.0, 1.3],  # stray ones beyond the grid
            [grid[13, 0] + 20.0, grid[13, 1] + 1.0, 1.4],
        ]
    )
    pts = np.vstack([strong, extra])
    pts = pts[np.argsort(-pts[:, 2], kind="stable")]
    got = assemble_grid(pts, 19.0, (7, 5), 28)
    assert got is not None
    rows = got.reshape(5, 7, 2)
    symmetries = [rows, rows[::-1, ::-1], rows[::-1], rows[:, ::-1]]  # of the 7 x 5 grid
    assert min(np.abs(o.reshape(-1, 2) - grid).max() for o in symmetries) < 1e-6


def _perspective_grid(H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 7 x 5 grid's indices i, j (5, 7) and its corners (35, 2) through homography H."""
    i, j = np.meshgrid(np.arange(7), np.arange(5))
    g = np.column_stack([i.ravel(), j.ravel(), np.ones(35)]) @ H.T
    return i, j, g[:, :2] / g[:, 2:]


def _is_grid(got: np.ndarray | None, grid: np.ndarray) -> bool:
    """``got`` is ``grid`` up to the board's symmetries (to 1e-6 px)."""
    if got is None:
        return False
    rows = got.reshape(5, 7, 2)
    symmetries = [rows, rows[::-1, ::-1], rows[::-1], rows[:, ::-1]]
    return min(np.abs(o.reshape(-1, 2) - grid).max() for o in symmetries) < 1e-6


def test_a_grid_with_a_shadowed_corner_is_assembled_by_its_lattice() -> None:
    """The vehicle's shadow over the board's corner hides the outer X-corner and two beside it
    along each side (7 of 35 missing: the hull has no four corners to find); walking the
    lattice from the middle indexes the rest, diagonals bridging the gap, and the homography
    puts the hidden ones back. Without a whole outer row the span is not the pattern's:
    refused (a 6 x 5 grid is not the 7 x 5 board seen one index off)."""
    H = np.array([[20.0, 3.0, 100.0], [-2.0, 18.0, 80.0], [0.002, 0.001, 1.0]])
    i, j, grid = _perspective_grid(H)
    hidden = (i.ravel() >= 4) & (j.ravel() <= 1) | (i.ravel() == 6) & (j.ravel() == 2)
    pts = np.column_stack([grid[~hidden], np.full(int((~hidden).sum()), 5.0)])
    assert hidden.sum() == 7 and len(pts) == 28
    assert _is_grid(assemble_grid(pts, 19.0, (7, 5), 28), grid)
    no_last_column = np.column_stack([grid[i.ravel() < 6], np.full(30, 5.0)])
    assert assemble_grid(no_last_column, 19.0, (7, 5), 28) is None
    # points on one line (a grid seen edge-on): no lattice, no exception
    line = np.column_stack([100 + 19.0 * np.arange(35), np.full(35, 50.0), np.full(35, 5.0)])
    assert assemble_grid(line, 19.0, (7, 5), 28) is None


def test_a_last_column_held_by_one_diagonal_corner_is_assembled() -> None:
    """The sun-85° hover's frame 1.1 s: the vehicle's shadow along the board's last column and
    its second row hides 8 X-corners, and the last column keeps one, (6, 1), whose only
    neighbour is the diagonal (5, 0). Dropped as a stray (fewer than two neighbours), the rest
    spans 6 columns and no board was found; the lattice walk tried again with it finds the
    7 x 5 grid, while the grid without that corner is still refused."""
    i, j, grid = _perspective_grid(np.array([[20.0, 1.0, 160.0], [-1.0, 20.0, 90.0],
                                             [0.0005, 0.0003, 1.0]]))  # fmt: skip
    ij = list(zip(i.ravel().tolist(), j.ravel().tolist(), strict=True))
    hidden = np.array([(a == 6 and b != 1) or (a in (4, 5) and b == 1) or (a == 5 and b in (2, 3))
                       for a, b in ij])  # fmt: skip
    pts = np.column_stack([grid[~hidden], np.full(int((~hidden).sum()), 5.0)])
    assert hidden.sum() == 8 and len(pts) == 27
    assert _is_grid(assemble_grid(pts, 20.0, (7, 5), 27), grid)
    alone = np.array([a == 6 and b == 1 for a, b in ij])[~hidden]
    assert assemble_grid(pts[~alone], 20.0, (7, 5), 26) is None


def test_a_flat_frame_is_low_contrast(cfg: Config) -> None:
    img = np.full((1080, 1920), 120, np.uint8)
    img[:, 960:] += 5  # 5 grey levels: under min_contrast / 5, nothing to stretch
    det = detect_board(img, cfg.board.inner_corners, board_corners_W(cfg.board), cfg.vision)
    assert not det.found and det.reason == "low_contrast"


@pytest.mark.slow
def test_a_board_running_off_the_frame_never_breaks_detection(cfg: Config, K: np.ndarray) -> None:
    """The board slid across the frame's left edge, 1.5 px a frame, from whole to a third out:
    every frame ends in a detection whose corners all lie on the frame and on the truth, or in
    a refusal (``out_of_view`` once the grid would be completed past the edge); never an
    exception (a grid completed from 80 % of its X-corners used to hand the refiner corners
    outside the image: cv2.error in a `make paper` random start)."""
    corners_W = board_corners_W(cfg.board)
    for roll_rad in (0.0, 0.35):  # a column leaves first; rotated, a corner of the grid does
        reasons = []
        for k, x_m in enumerate(np.arange(0.52, 0.72, 0.004)):  # left column: u = +21 … −50 px
            T = syn.look_at_T_W_C([x_m, 0.0, 2.2], [x_m, 0.0, 0.0], roll_rad)
            f = syn.synthetic_frame(K, T, cfg.board, W, H, np.random.default_rng(k), ground="tiles")
            det = detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision)
            reasons.append(det.reason)
            if det.found:
                assert np.all((det.corners_px >= 0) & (det.corners_px < [W - 1, H - 1]))
                assert _order_error(det.corners_px, f.corners_px) < 0.5, (roll_rad, x_m)
        assert reasons[0] == "ok" and reasons[-1] != "ok", reasons


def test_an_over_exposed_board_whose_whites_spread_is_found(
    cfg: Config, K: np.ndarray, views: list, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A soft frame three times over-exposed, clipped (a mono camera at a colour camera's
    # aperture, configs/sweep-camera-look.yaml): the whites spread over the edges, so an
    # X-corner's centre is brighter than its ring. Plain OpenCV finds every such board; so do
    # we, and to the projected truth; with ChESS's full mean weight on it we found none.
    import cv2

    from pipeline.vision import detect as D

    rng = np.random.default_rng(5)
    corners_W = board_corners_W(cfg.board)
    frames = []
    for T_W_C in views:
        img = syn.draw_frame(K, T_W_C, cfg.board, W, H, rng).astype(np.float32)
        clipped = np.clip(cv2.GaussianBlur(img, (0, 0), 1.2) * 3.0, 0, 247).astype(np.uint8)
        assert cv2.findChessboardCorners(clipped, cfg.board.inner_corners)[0]
        frames.append((clipped, project(K, T_W_C, corners_W)))
    for img, truth in frames:
        det = detect_board(img, cfg.board.inner_corners, corners_W, cfg.vision)
        assert det.found and _order_error(det.corners_px, truth) < 1.0, det.reason
    monkeypatch.setattr(D, "CLIPPED_MEAN_WEIGHT", 16.0)
    found = [
        detect_board(i, cfg.board.inner_corners, corners_W, cfg.vision).found for i, _ in frames
    ]
    assert sum(found) < len(frames) // 2
