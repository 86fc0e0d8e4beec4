"""Chessboard detection whose time is bounded by design: the search, and :func:`detect_board`.

Plain ``cv2.findChessboardCorners`` on a full 1080p frame takes tens of milliseconds when the
board is there but up to tens of seconds on clutter (random noise, textured ground): its
quad-linking step grows with the number of dark blobs. It is not used here. This module holds
the time-budgeted search (region of interest, scale, contrast gate, retries, budget); the
X-corners are found by :mod:`pipeline.vision.xcorners`, and ordered into the board's grid and
refined by :mod:`pipeline.vision.grid`. Per frame:

1. **Region of interest.** With a prior (a predicted camera pose and K) the board's predicted
   image footprint (its inner corners projected through the prior, grown by a margin) is the
   only region searched, at a scale that makes the predicted squares about
   ``target_square_px`` wide. A confident prior whose footprint misses the image ends the frame
   at once (``out_of_view``). Without a prior the whole frame is searched, downscaled to at most
   ``search_width_px`` wide.
2. **Cheap rejection** on that small image, in time linear in its pixels: a contrast gate
   (``low_contrast``), then X-corner candidates (:mod:`pipeline.vision.xcorners`: peaks of
   the Hessian saddle response ``Ixy² - Ixx Iyy``, non-maximum-suppressed) verified by a ring
   test (the ChESS score of Bennett & Lasenby 2014: the 16 samples on a circle must alternate
   dark-bright-dark-bright with point symmetry and high amplitude). Fewer verified X-corners
   in one spatial cluster than ``min_xcorners_frac`` of the inner corners ⇒ ``no_board``.
3. **Grid assembly** from the verified X-corners themselves
   (:func:`pipeline.vision.grid.assemble_grid`: hull → quadrilateral → homography from grid
   indices → match every predicted corner), then ``cv2.cornerSubPix`` at full resolution.
   ``cv2.findChessboardCorners``, whose quad linking is what explodes on clutter, is not used:
   on the benchmark frames, and on 70 rendered calibration views, every board it finds is also
   assembled here.
4. **Time budget**: the optional stages, the whole-frame retry after a prior's region held no
   board-like cluster, and a last look at half the working resolution when the frame still
   has no board (heavy blur smears X-corners past the ring; a saturated background adds
   stray ones), start only if less than half of ``budget_ms`` is spent (for the last look,
   which costs a quarter of the first: less than all of it); otherwise the frame ends with
   ``budget``. A dim or
   under-exposed region (contrast under ``3 min_contrast``, above ``min_contrast / 5``) is
   stretched to full scale before the X-corner search, and on an over-exposed one (its whites
   a plateau at the top level, spread over the edges, so that an X-corner's centre is brighter
   than its ring) the ring test weighs ChESS's mean term half as much;
   a corner whose refinement ran off the
   grid (a hard shadow edge through it) is put back on the others' homography. The budget
   counts **work, not time**: each search adds the cost of what it touched (working pixels
   filtered, candidates ringed, cluster members ordered, pixels smoothed and corners
   refined) at :data:`WORK_MS`'s rates, the thread-CPU milliseconds they cost on the
   machine they were fitted on. So which stages run is a
   property of the frame, the same bytes on any machine under any load (a clock, even a
   thread's CPU clock, made a loaded machine lose marginal frames). ``detect_ms`` reports
   wall time, ``detect_cpu_ms`` the thread's CPU time, ``work_ms`` the modelled cost. Every
   stage is linear in the (bounded) working image or in the (at most 400) candidates, so the
   bound holds by construction, with the budget as a backstop.

The corners are returned in a canonical chirality: index ``k = j * 7 + i`` with the row index
``i`` and column index ``j`` running like :func:`pipeline.board.board_corners_W` (seen from
the front of the board). The board is symmetric under a 180° rotation, so a detection cannot
tell ``k`` from ``34 - k``; :mod:`pipeline.vision.pnp` resolves that with the prior or a rule.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from pipeline.camera import project
from pipeline.config import VisionConfig
from pipeline.geometry import FloatArray
from pipeline.vision.edges import edges_reach_px, grid_frame, refine_on_edges
from pipeline.vision.grid import (
    assemble_grid,
    canonical_chirality,
    inside_frame,
    repair_outliers,
    smoothed_region,
    subpix,
    subpix_reach_px,
)
from pipeline.vision.xcorners import largest_cluster, xcorner_candidates

#: a region with less contrast than ``min_contrast`` / this is ``low_contrast``; between the
#: two, its range is stretched to full scale before the X-corner search (dim, under-exposed)
LOW_CONTRAST_STRETCH = 5.0
#: the coarser retry of a frame without a board runs only if its working image stays this wide
COARSE_MIN_WIDTH_PX = 160
#: the budget's cost model (module docstring, step 4): thread-CPU ms per unit of each work,
#: fitted by ``python -m bench detect_work`` (docs/vision.md) on this project's 2-core VM; the
#: corner's rate then raised by the mid-level crossings' measured cost (2026-12-25: +0.9 ms a
#: 35-corner frame, paired with the centroid's on the same rendered frames)
WORK_MS = {
    "search": 0.512,  # one search's fixed costs [ms each]
    "work_mpx": 10.9,  # working pixels: downscale, contrast, saddle response, peaks [ms per Mpx]
    "candidate": 0.0140,  # verified X-corners: ring test, clustering [ms each]
    "cluster": 0.00827,  # cluster members the grid assembly orders [ms each]
    "region_mpx": 3.63,  # full-resolution pixels smoothed around the corners [ms per Mpx]
    "corner": 0.148,  # corners refined (cornerSubPix, then the edges' crossings) [ms each]
}


@dataclass(frozen=True)
class Prior:
    """Where the board is expected: a predicted camera pose and the intrinsics of the frame."""

    T_W_C: FloatArray  # (4, 4) predicted camera pose
    K: FloatArray  # (3, 3) intrinsics [px]
    confident: bool = True  # allows ``out_of_view`` without searching


@dataclass(frozen=True)
class Detection:
    """Result of :func:`detect_board` on one frame."""

    found: bool
    reason: str  # one of pipeline.vision.poses.REASONS
    detect_ms: float  # wall time spent in detection [ms]
    detect_cpu_ms: float  # CPU time of the calling thread [ms]
    corners_px: FloatArray | None = None  # (N, 2) full-resolution pixels, canonical chirality
    roi_px: tuple[int, int, int, int] | None = None  # searched region (x0, y0, x1, y1)
    scale: float = 1.0  # full-resolution pixels per working pixel
    n_xcorners: int = 0  # verified X-corners in the cluster
    stages_ms: dict[str, float] = field(default_factory=dict)
    work: dict[str, float] = field(default_factory=dict)  # WORK_MS's units, summed

    @property
    def work_ms(self) -> float:
        """The modelled cost the budget counts [ms] (:func:`work_ms`)."""
        return work_ms(self.work)


def work_ms(work: dict[str, float]) -> float:
    """The cost of ``work`` (units of :data:`WORK_MS`) at its rates [ms]."""
    return sum(WORK_MS[k] * v for k, v in work.items())


def to_gray(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 grey image of a grey, BGR or BGRA ``image`` (16-bit scaled to 8-bit)."""
    img = image
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        img = cv2.cvtColor(img, code)
    return img


def predicted_roi(
    prior: Prior, corners_W: FloatArray, width_px: int, height_px: int, margin_frac: float
) -> tuple[tuple[int, int, int, int] | None, float]:
    """Predicted search region and square size from a prior.

    Returns
    -------
    roi : (x0, y0, x1, y1) [px] clipped to the image (exclusive end), or None if the grown
        footprint misses the image or the board is behind the camera.
    square_px : predicted distance between neighbouring corners [px] (0 if unknown).
    """
    uv = project(prior.K, prior.T_W_C, corners_W)
    if not np.all(np.isfinite(uv)):
        return None, 0.0
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    n = len(corners_W)
    # Mean spacing between consecutive corners of a row approximates one square.
    steps = np.linalg.norm(np.diff(uv, axis=0), axis=1)
    square_px = float(np.median(steps[steps < 3 * np.median(steps)])) if n > 1 else 0.0
    grow = margin_frac * float(np.max(hi - lo)) + 2.0 * square_px
    x0, y0 = int(np.floor(lo[0] - grow)), int(np.floor(lo[1] - grow))
    x1, y1 = int(np.ceil(hi[0] + grow)) + 1, int(np.ceil(hi[1] + grow)) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width_px), min(y1, height_px)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return None, square_px
    return (x0, y0, x1, y1), square_px


def downscale(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average ``image`` down to ``size`` = (width, height).

    Halves with OpenCV's fast 2x area path while the remaining factor is at least 2, then one
    area resize to the exact size. Area averaging maps pixel edges linearly, so a working
    pixel centre ``x_w`` is the full-resolution point ``(x_w + 0.5) * W / w - 0.5``.
    """
    img = image
    while img.shape[1] >= 2 * size[0] and img.shape[0] >= 2 * size[1]:
        img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    if (img.shape[1], img.shape[0]) != size:
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    return img


def _contrast(work: np.ndarray) -> float:
    """Spread between the 2nd and 98th percentiles of a uint8 image [grey levels]."""
    hist = cv2.calcHist([work], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(hist.sum(), 1.0)
    return float(np.searchsorted(cdf, 0.98) - np.searchsorted(cdf, 0.02))


#: ChESS's mean-term weight on a clipped frame (16 elsewhere)
CLIPPED_MEAN_WEIGHT = 8.0
#: the share of the working pixels at the image's top level above which it is clipped
CLIPPED_FRACTION = 0.02


def _clipped(work: np.ndarray) -> bool:
    """The bright end of ``work`` is clipped: at least :data:`CLIPPED_FRACTION` of its pixels
    sit at its top grey level (an over-exposed print is a plateau; an exposed one is noisy)."""
    top = int(work.max())
    return top >= 128 and np.count_nonzero(work >= top) >= CLIPPED_FRACTION * work.size


def _search(
    gray: np.ndarray,
    roi: tuple[int, int, int, int],
    scale: float,
    pattern: tuple[int, int],
    cfg: VisionConfig,
    clock: _Clock,
    stages: dict[str, float],
) -> tuple[str, FloatArray | None, int]:
    """Search ``roi`` of ``gray`` at ``scale`` full px per working px: (reason, corners, n_x)."""
    x0, y0, x1, y1 = roi
    # Trim the region to a multiple of 2^k (k exact halvings) so OpenCV's fast 2x area path
    # applies; the region carries a margin of two squares, so a few pixels do not matter.
    m = 2 ** int(np.floor(np.log2(max(scale, 1.0))))
    x1, y1 = x0 + (x1 - x0) // m * m, y0 + (y1 - y0) // m * m
    crop = gray[y0:y1, x0:x1]
    size = (max(8, int(round((x1 - x0) / scale))), max(8, int(round((y1 - y0) / scale))))
    work = downscale(crop, size)
    clock.add(search=1.0, work_mpx=work.size * 1e-6)
    sx, sy = (x1 - x0) / work.shape[1], (y1 - y0) / work.shape[0]
    stages["prepare"] = clock.wall_ms()
    contrast = _contrast(work)
    if contrast < cfg.min_contrast / LOW_CONTRAST_STRETCH:
        return "low_contrast", None, 0
    if contrast < 3.0 * cfg.min_contrast:  # dim, under-exposed: stretch 2-98 % to 0-255
        lo = float(np.searchsorted(np.cumsum(cv2.calcHist([work], [0], None, [256], [0, 256])
                                             .ravel()) / work.size, 0.02))  # fmt: skip
        work = cv2.convertScaleAbs(work, alpha=255.0 / contrast, beta=-lo * 255.0 / contrast)
    # a clipped frame's whites spread over the edges: its X-corners' centres are brighter than
    # their rings, and ChESS's mean term weighs less there
    weight = CLIPPED_MEAN_WEIGHT if _clipped(work) else 16.0
    candidates = xcorner_candidates(work, cfg.min_contrast, weight)
    cluster, spacing = largest_cluster(candidates)
    clock.add(candidate=len(candidates))
    stages["xcorners"] = clock.wall_ms()
    n_corners = pattern[0] * pattern[1]
    min_matched = int(np.ceil(cfg.min_xcorners_frac * n_corners))
    if len(cluster) < min_matched:
        return "no_board", None, len(cluster)
    c = assemble_grid(cluster, spacing, pattern, min_matched)
    clock.add(cluster=len(cluster))
    stages["grid"] = clock.wall_ms()
    if c is None:
        return "no_board", None, len(cluster)
    # Working pixel centres map to full-resolution ones by x_full + 0.5 = s (x_work + 0.5).
    full = np.column_stack([(c[:, 0] + 0.5) * sx - 0.5 + x0, (c[:, 1] + 0.5) * sy - 0.5 + y0])
    if not inside_frame(full, gray.shape):  # a grid completed past the frame's edge
        return "out_of_view", None, len(cluster)
    half = int(np.clip(round(0.3 * spacing * max(sx, sy)), 2, 10))
    side, blur = spacing * max(sx, sy), cfg.subpix_blur_px
    reach = subpix_reach_px(half, blur)
    if cfg.corner_refiner == "edges":  # the edges' directions: the assembled grid's homography
        normals, sides = grid_frame(full, pattern)
        reach = max(reach, edges_reach_px(sides, blur))
    region = smoothed_region(gray, full, reach, blur)  # one smoothing for both refiners
    clock.add(region_mpx=region.patch.size * 1e-6, corner=len(full))
    corners = repair_outliers(subpix(region, full, half), pattern, side)
    if cfg.corner_refiner == "edges":
        corners = refine_on_edges(region, corners, pattern, normals, sides, blur,
                                  keep_within_px=cfg.edges_tolerance_px)  # fmt: skip
        corners = repair_outliers(corners, pattern, side)
    stages["subpix"] = clock.wall_ms()
    return "ok", canonical_chirality(corners, pattern), len(cluster)


class _Clock:
    """Wall and thread-CPU time since construction [ms], and the work done (:data:`WORK_MS`)."""

    def __init__(self) -> None:
        self.wall0, self.cpu0 = time.perf_counter(), time.thread_time()
        self.work: dict[str, float] = dict.fromkeys(WORK_MS, 0.0)

    def wall_ms(self) -> float:
        return (time.perf_counter() - self.wall0) * 1e3

    def cpu_ms(self) -> float:
        return (time.thread_time() - self.cpu0) * 1e3

    def add(self, **units: float) -> None:
        for k, v in units.items():
            self.work[k] += v

    def work_ms(self) -> float:
        """The work so far at :data:`WORK_MS`'s rates [ms]: what the budget compares."""
        return work_ms(self.work)


def detect_board(
    image: np.ndarray,
    pattern: tuple[int, int],
    corners_W: FloatArray,
    cfg: VisionConfig,
    prior: Prior | None = None,
) -> Detection:
    """Find the chessboard's inner corners in ``image`` within a bounded time.

    Parameters
    ----------
    image : (H, W) or (H, W, 3|4) array
        The frame (grey or BGR[A], 8- or 16-bit).
    pattern : (nx, ny)
        Inner corners per row and per column (OpenCV's ``patternSize``), e.g. (7, 5).
    corners_W : (nx * ny, 3) [m]
        World coordinates of the inner corners (:func:`pipeline.board.board_corners_W`), used
        to predict the footprint from ``prior``.
    cfg : VisionConfig
        Budget, scales, margins and thresholds.
    prior : Prior, optional
        Predicted camera pose and K; without it the whole frame is searched.

    Returns
    -------
    Detection
        ``found`` with (nx * ny, 2) full-resolution corners [px] in canonical chirality, or the
        reason why not; ``detect_ms`` includes the colour conversion.
    """
    clock = _Clock()
    gray = to_gray(image)
    H, W = gray.shape
    stages: dict[str, float] = {}
    full_roi = (0, 0, W, H)
    full_scale = max(1.0, W / cfg.search_width_px)
    attempts: list[tuple[tuple[int, int, int, int], float]] = []
    if prior is not None:
        roi, square_px = predicted_roi(prior, corners_W, W, H, cfg.roi_margin_frac)
        if roi is None and prior.confident:
            return Detection(False, "out_of_view", clock.wall_ms(), clock.cpu_ms(),
                             stages_ms=stages, work=clock.work)  # fmt: skip
        if roi is not None:
            scale = float(np.clip(square_px / cfg.target_square_px, 1.0, full_scale))
            attempts.append((roi, scale))
    if not attempts or attempts[0][0] != full_roi:
        attempts.append((full_roi, full_scale))
    reason, corners, n_x = "no_board", None, 0
    roi, scale = attempts[0]
    for k, (roi, scale) in enumerate(attempts):
        if k > 0 and clock.work_ms() > 0.5 * cfg.budget_ms:
            reason = "budget"
            break
        reason, corners, n_x = _search(gray, roi, scale, pattern, cfg, clock, stages)
        # A board-like cluster that did not assemble would be found again by a wider search.
        if reason in ("ok", "budget") or n_x >= cfg.min_xcorners_frac * pattern[0] * pattern[1]:
            break
    coarse = 2.0 * full_scale
    if reason == "no_board" and W / coarse >= COARSE_MIN_WIDTH_PX:
        # Heavy blur smears X-corners past the ring; stray X-corners of a saturated background
        # bend the grid's hull. Both are gone at half the working resolution: one more look.
        if clock.work_ms() > cfg.budget_ms:  # it costs a quarter of the first look
            reason = "budget"
        else:
            roi, scale = full_roi, coarse
            reason, corners, n_x = _search(gray, roi, scale, pattern, cfg, clock, stages)
    return Detection(reason == "ok", reason, clock.wall_ms(), clock.cpu_ms(), corners, roi,
                     scale, n_x, stages, clock.work)  # fmt: skip
