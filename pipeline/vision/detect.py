"""Chessboard detection whose time is bounded by design.

Plain ``cv2.findChessboardCorners`` on a full 1080p frame takes tens of milliseconds when the
board is there but up to tens of seconds on clutter (random noise, textured ground): its
quad-linking step grows with the number of dark blobs. It is not used here. Per frame:

1. **Region of interest.** With a prior (a predicted camera pose and K) the board's predicted
   image footprint (its inner corners projected through the prior, grown by a margin) is the
   only region searched, at a scale that makes the predicted squares about
   ``target_square_px`` wide. A confident prior whose footprint misses the image ends the frame
   at once (``out_of_view``). Without a prior the whole frame is searched, downscaled to at most
   ``search_width_px`` wide.
2. **Cheap rejection** on that small image, in time linear in its pixels: a contrast gate
   (``low_contrast``), then X-corner candidates (non-maximum-suppressed peaks of the Hessian
   saddle response ``Ixy² - Ixx Iyy``) verified by a ring test (the ChESS score of Bennett &
   Lasenby 2014: the 16 samples on a circle must alternate dark-bright-dark-bright with point
   symmetry and high amplitude). Fewer verified X-corners in one spatial cluster than
   ``min_xcorners_frac`` of the inner corners ⇒ ``no_board``.
3. **Grid assembly** from the verified X-corners themselves (:func:`assemble_grid`: hull →
   quadrilateral → homography from grid indices → match every predicted corner), then
   ``cv2.cornerSubPix`` at full resolution. ``cv2.findChessboardCorners``, whose quad linking
   is what explodes on clutter, is not used: on the benchmark frames, and on 70 rendered
   calibration views, every board it finds is also assembled here.
4. **Time budget**: the optional stages, the whole-frame retry after a prior's region held no
   board-like cluster, and a last look at half the working resolution when the frame still
   has no board (heavy blur smears X-corners past the ring; a saturated background adds
   stray ones), start only if less than half of ``budget_ms`` is spent (for the last look,
   which costs a quarter of the first: less than all of it); otherwise the frame ends with
   ``budget``. A dim or
   under-exposed region (contrast under ``3 min_contrast``, above ``min_contrast / 5``) is
   stretched to full scale before the X-corner search; a corner whose refinement ran off the
   grid (a hard shadow edge through it) is put back on the others' homography. The budget
   counts the calling thread's CPU time, so a loaded machine does not change which frames
   are detected; ``detect_ms`` reports wall time. Every stage is linear in the (bounded)
   working image or in the (at most 400) candidates, so the bound holds by construction,
   with the budget as a backstop.

The corners are returned in a canonical chirality: index ``k = j * 7 + i`` with the row index
``i`` and column index ``j`` running like :func:`pipeline.camera.board_corners_W` (seen from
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

_RING_RADIUS_PX = 3.0  # ChESS ring radius at the working scale [px]
_RING = np.arange(16) * (2 * np.pi / 16)
_RING_DX = np.round(_RING_RADIUS_PX * np.cos(_RING)).astype(np.intp)
_RING_DY = np.round(_RING_RADIUS_PX * np.sin(_RING)).astype(np.intp)
_SADDLE_FLOOR = 64.0  # minimum Hessian saddle response (Sobel units²) of a candidate
_MAX_CANDIDATES = 400  # strongest saddle peaks examined per frame
_CHESS_MIN = 1.2  # minimum ChESS score per unit ring amplitude of a verified X-corner
#: a region with less contrast than ``min_contrast`` / this is ``low_contrast``; between the
#: two, its range is stretched to full scale before the X-corner search (dim, under-exposed)
LOW_CONTRAST_STRETCH = 5.0
#: the coarser retry of a frame without a board runs only if its working image stays this wide
COARSE_MIN_WIDTH_PX = 160
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)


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
    detect_cpu_ms: float  # CPU time of the calling thread [ms] (what the budget counts)
    corners_px: FloatArray | None = None  # (N, 2) full-resolution pixels, canonical chirality
    roi_px: tuple[int, int, int, int] | None = None  # searched region (x0, y0, x1, y1)
    scale: float = 1.0  # full-resolution pixels per working pixel
    n_xcorners: int = 0  # verified X-corners in the cluster
    stages_ms: dict[str, float] = field(default_factory=dict)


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


def xcorner_candidates(work: np.ndarray, min_contrast: float) -> FloatArray:
    """Verified X-corner candidates (M, 3): x, y [working px] and ChESS score per unit amplitude,
    strongest first, of a small grey image.

    Peaks of the Hessian saddle response ``Ixy² - Ixx Iyy`` (5x5 non-maximum suppression, at
    most ``_MAX_CANDIDATES`` strongest), kept when the 16-sample ring around them has an
    amplitude of at least ``min_contrast`` grey levels and a ChESS score of at least
    ``_CHESS_MIN`` per unit amplitude (alternating quadrants with point symmetry).
    """
    g = cv2.GaussianBlur(work.astype(np.float32), (5, 5), 1.0)
    ixx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3)
    iyy = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3)
    ixy = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3)
    r = ixy * ixy - ixx * iyy
    peaks = ((r == cv2.dilate(r, np.ones((5, 5), np.uint8))) & (r > _SADDLE_FLOOR)).view(np.uint8)
    b = int(np.ceil(_RING_RADIUS_PX)) + 1
    peaks[:b, :] = 0
    peaks[-b:, :] = 0
    peaks[:, :b] = 0
    peaks[:, -b:] = 0
    nz = cv2.findNonZero(peaks)
    if nz is None:
        return np.zeros((0, 3))
    xs, ys = nz[:, 0, 0].astype(np.intp), nz[:, 0, 1].astype(np.intp)
    if len(ys) > _MAX_CANDIDATES:
        keep = np.argpartition(r[ys, xs], -_MAX_CANDIDATES)[-_MAX_CANDIDATES:]
        ys, xs = ys[keep], xs[keep]
    ring = g[ys[:, None] + _RING_DY[None, :], xs[:, None] + _RING_DX[None, :]]  # (M, 16)
    sum_resp = np.abs((ring[:, 0:4] + ring[:, 8:12]) - (ring[:, 4:8] + ring[:, 12:16])).sum(axis=1)
    diff_resp = np.abs(ring[:, 0:8] - ring[:, 8:16]).sum(axis=1)
    mean_resp = np.abs(ring.mean(axis=1) - g[ys, xs])
    chess = sum_resp - diff_resp - 16.0 * mean_resp
    amp = ring.max(axis=1) - ring.min(axis=1)
    score = chess / np.maximum(amp, 1e-6)
    ok = (amp >= min_contrast) & (score >= _CHESS_MIN)
    order = np.argsort(-score[ok], kind="stable")
    return np.column_stack([xs[ok], ys[ok], score[ok]])[order].astype(np.float64)


def largest_cluster(points: FloatArray, link_factor: float = 1.8) -> tuple[FloatArray, float]:
    """The largest group of ``points`` (M, 2+) chained by neighbour links, and its spacing.

    Two points are linked when closer than ``link_factor`` times the median nearest-neighbour
    distance; returns the members of the largest connected group (breadth-first search on the
    link matrix) and that median distance.
    """
    if len(points) < 2:
        return points, 0.0
    xy = points[:, :2]
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    spacing = float(np.median(d.min(axis=1)))
    linked = d < link_factor * spacing
    free = np.ones(len(points), bool)
    best = np.zeros(len(points), bool)
    while free.sum() > best.sum():
        group = np.zeros(len(points), bool)
        group[int(np.argmax(free))] = True
        frontier = group.copy()
        while frontier.any():
            frontier = linked[frontier].any(axis=0) & ~group
            group |= frontier
        free &= ~group
        if group.sum() > best.sum():
            best = group
    return points[best], spacing


def fit_homography(src: FloatArray, dst: FloatArray) -> FloatArray:
    """Least-squares homography (3, 3) with ``dst ~ H src`` from N >= 4 point pairs (N, 2).

    Direct linear transform with ``H[2, 2] = 1`` on coordinates normalised to zero mean and unit
    spread (Hartley), solved through the normal equations (8 x 8).
    """

    def norm(p: FloatArray) -> tuple[FloatArray, float]:
        m = p.mean(axis=0)
        return m, float(p.std()) + 1e-12

    (ms, ss), (md, sd) = norm(src), norm(dst)
    a, b = (src - ms) / ss, (dst - md) / sd
    n = len(a)
    A = np.zeros((2 * n, 8))
    A[0::2, 0:2], A[0::2, 2] = a, 1.0
    A[1::2, 3:5], A[1::2, 5] = a, 1.0
    A[0::2, 6:8] = -a * b[:, :1]
    A[1::2, 6:8] = -a * b[:, 1:]
    h = np.linalg.solve(A.T @ A, A.T @ b.ravel())  # normal equations: well scaled after norm
    Hn = np.append(h, 1.0).reshape(3, 3)
    # Undo the normalisations: H = inv(Td) Hn Ts with Ts = [I/ss, -ms/ss], inv(Td) = [sd I, md].
    Ts = np.array([[1 / ss, 0.0, -ms[0] / ss], [0.0, 1 / ss, -ms[1] / ss], [0.0, 0.0, 1.0]])
    Td_inv = np.array([[sd, 0.0, md[0]], [0.0, sd, md[1]], [0.0, 0.0, 1.0]])
    H = Td_inv @ Hn @ Ts
    return H / H[2, 2]


def _apply_homography(H: FloatArray, p: FloatArray) -> FloatArray:
    q = p @ H[:2, :2].T + H[:2, 2]
    return q / (p @ H[2, :2] + H[2, 2])[:, None]


def canonical_chirality(corners_px: FloatArray, pattern: tuple[int, int]) -> FloatArray:
    """Reorder grid corners so that they have the board's handedness seen from the front.

    In :func:`pipeline.camera.board_corners_W` order, seen from above the board (the only side
    the camera can see it from), the row direction (+i, +x_W) turned to the column direction
    (+j, +y_W) is a counter-clockwise turn on the board, i.e. a negative cross product in image
    coordinates (y down). A grid assembled from the image may come out mirrored; then its rows
    are reversed.
    """
    nx, ny = pattern
    c = np.asarray(corners_px, dtype=np.float64).reshape(ny, nx, 2)
    e_i = c[0, -1] - c[0, 0]
    e_j = c[-1, 0] - c[0, 0]
    if e_i[0] * e_j[1] - e_i[1] * e_j[0] > 0:
        c = c[::-1]
    return c.reshape(-1, 2)


def assemble_grid(
    points: FloatArray, spacing: float, pattern: tuple[int, int], min_matched: int,
    max_peel: int = 6,
) -> FloatArray | None:  # fmt: skip
    """Order X-corners into the ``nx`` x ``ny`` grid, or None if they do not form one.

    ``points`` (M, 3): x, y [px] and score, strongest first (:func:`xcorner_candidates`).
    Duplicates (closer than 0.35 spacing) keep the stronger; points with fewer than two
    neighbours within 1.6 spacings are dropped (every grid corner has at least two). Then
    :func:`_grid_from_hull`; if that fails, the weakest point on the convex hull (a stray
    X-corner beyond the grid bends the hull) is removed and it is tried again, at most
    ``max_peel`` times. Returns (nx * ny, 2) in row-major grid order.
    """
    if spacing <= 0 or len(points) < min_matched:
        return None
    d = np.linalg.norm(points[:, None, :2] - points[None, :, :2], axis=2)
    kept = np.ones(len(points), bool)
    for k in np.nonzero(np.any(np.triu(d < 0.35 * spacing, 1), axis=0))[0]:
        kept[k] = not np.any(kept[:k] & (d[k, :k] < 0.35 * spacing))  # a stronger one is near
    d = d[kept][:, kept]
    pts = points[kept][np.sum(d < 1.6 * spacing, axis=1) >= 3]  # itself and two neighbours
    for _ in range(max_peel + 1):
        if len(pts) < min_matched:
            return None
        grid = _grid_from_hull(pts[:, :2], spacing, pattern, min_matched)
        if grid is not None:
            return grid
        hull = cv2.convexHull(pts[:, :2].astype(np.float32), returnPoints=False).ravel()
        pts = np.delete(pts, hull[np.argmin(pts[hull, 2])], axis=0)
    return None


def _restore_cut_corner(poly: FloatArray, spacing: float) -> FloatArray | None:
    """``poly`` (n, 2) with its shortest edge replaced by the meeting point of its neighbours.

    A grid whose outer corner X-corner was not found has a hull with that corner cut off by a
    short edge (about √2 spacings); extending the two sides beside it restores the corner.
    None if the shortest edge is too long to be such a cut, or the sides do not meet ahead.
    """
    n = len(poly)
    length = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    k = int(np.argmin(length))
    if length[k] > 2.5 * spacing:
        return None
    a, b, c, d = (poly[(k + i) % n] for i in (-1, 0, 1, 2))
    u, w = b - a, d - c
    det = u[0] * -w[1] - u[1] * -w[0]
    if abs(det) < 1e-9 * (u @ u + w @ w):
        return None
    t = ((c - a)[0] * -w[1] - (c - a)[1] * -w[0]) / det
    corner = a + t * u
    if not (np.linalg.norm(corner - b) < 2.0 * spacing and t > 0):
        return None
    keep = [poly[(k + i) % n] for i in range(2, n)]  # d ... a, in order; then the corner
    return np.array([*keep, corner])


def _grid_from_hull(
    points: FloatArray, spacing: float, pattern: tuple[int, int], min_matched: int
) -> FloatArray | None:
    """One assembly attempt on points (M, 2).

    The convex hull of the points, simplified to a quadrilateral, gives the four outer corners;
    the number of points along each side tells the ``nx`` sides from the ``ny`` sides. The
    homography from grid indices to the image through those four corners predicts every corner;
    each prediction takes the nearest point within ``0.35 * spacing`` (``min_matched`` must), the
    homography is refitted to the matches, and unmatched corners keep its prediction (cornerSubPix
    at full resolution then refines every corner).
    """
    nx, ny = pattern
    hull = cv2.convexHull(points.astype(np.float32))
    approx = cv2.approxPolyDP(hull, 0.3 * spacing, True).reshape(-1, 2)
    poly: FloatArray | None = np.asarray(approx, dtype=np.float64)
    while poly is not None and len(poly) > 4:  # an outer corner was missed: restore it
        poly = _restore_cut_corner(poly.astype(np.float64), spacing)
    if poly is None or len(poly) != 4:
        return None
    quad = poly.astype(np.float64)
    counts = []
    for a, b in zip(quad, np.roll(quad, -1, axis=0)):
        ab = b - a
        t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
        dist = np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
        counts.append(int(np.sum(dist < 0.3 * spacing)))
    # Opposite sides carry nx or ny points each (fewer if X-corners were missed): the pair
    # with more points runs along i. Start at a vertex whose outgoing side is such a side.
    if nx == ny or counts[0] + counts[2] == counts[1] + counts[3]:
        return None
    start = 0 if (counts[0] + counts[2] > counts[1] + counts[3]) == (nx > ny) else 1
    v = np.roll(quad, -start, axis=0)  # v0 -> v1 along i (nx points), v0 -> v3 along j
    grid_src = np.array([[0, 0], [nx - 1, 0], [nx - 1, ny - 1], [0, ny - 1]], np.float64)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    grid = np.column_stack([i.ravel(), j.ravel()]).astype(np.float64)
    Hg = fit_homography(grid_src, v)
    for _ in range(2):
        pred = _apply_homography(Hg, grid)
        d = np.linalg.norm(pred[:, None, :] - points[None, :, :], axis=2)
        nearest = d.argmin(axis=1)
        ok = d[np.arange(len(pred)), nearest] < 0.35 * spacing
        if ok.sum() < min_matched or len(set(nearest[ok].tolist())) != int(ok.sum()):
            return None
        Hg = fit_homography(grid[ok], points[nearest[ok]])
    pred = _apply_homography(Hg, grid)
    # A plane's grid through a pinhole is exactly a homography: the matches must sit on the
    # refitted one. They do not when a whole outer row or column was missed (the board cut by
    # the frame's edge) and the grid was stretched over the rest, one index off somewhere.
    if np.max(np.linalg.norm(pred[ok] - points[nearest[ok]], axis=1)) > 0.2 * spacing:
        return None
    out = np.asarray(pred, dtype=np.float64)
    out[ok] = points[nearest[ok]]
    return out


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
    sx, sy = (x1 - x0) / work.shape[1], (y1 - y0) / work.shape[0]
    stages["prepare"] = clock.wall_ms()
    contrast = _contrast(work)
    if contrast < cfg.min_contrast / LOW_CONTRAST_STRETCH:
        return "low_contrast", None, 0
    if contrast < 3.0 * cfg.min_contrast:  # dim, under-exposed: stretch 2-98 % to 0-255
        lo = float(np.searchsorted(np.cumsum(cv2.calcHist([work], [0], None, [256], [0, 256])
                                             .ravel()) / work.size, 0.02))  # fmt: skip
        work = cv2.convertScaleAbs(work, alpha=255.0 / contrast, beta=-lo * 255.0 / contrast)
    cluster, spacing = largest_cluster(xcorner_candidates(work, cfg.min_contrast))
    stages["xcorners"] = clock.wall_ms()
    n_corners = pattern[0] * pattern[1]
    min_matched = int(np.ceil(cfg.min_xcorners_frac * n_corners))
    if len(cluster) < min_matched:
        return "no_board", None, len(cluster)
    c = assemble_grid(cluster, spacing, pattern, min_matched)
    stages["grid"] = clock.wall_ms()
    if c is None:
        return "no_board", None, len(cluster)
    # Working pixel centres map to full-resolution ones by x_full + 0.5 = s (x_work + 0.5).
    full = np.column_stack([(c[:, 0] + 0.5) * sx - 0.5 + x0, (c[:, 1] + 0.5) * sy - 0.5 + y0])
    if not inside_frame(full, gray.shape):  # a grid completed past the frame's edge
        return "out_of_view", None, len(cluster)
    half = int(np.clip(round(0.3 * spacing * max(sx, sy)), 2, 10))
    corners = refine_corners(gray, full, half, cfg.subpix_blur_px)
    corners = repair_outliers(corners, pattern, spacing * max(sx, sy))
    stages["subpix"] = clock.wall_ms()
    return "ok", canonical_chirality(corners, pattern), len(cluster)


def inside_frame(corners_px: FloatArray, shape: tuple[int, ...]) -> bool:
    """Whether every corner (N, 2) lies on the frame of ``shape`` (H, W, ...), pixel edges included.

    A grid assembled from most of its X-corners predicts the missing ones by its homography;
    with the board cut by the frame's edge those lie outside, where no refiner can look.
    """
    h, w = shape[:2]
    u, v = corners_px[:, 0], corners_px[:, 1]
    return bool(np.all((u >= 0.0) & (u < w - 1.0) & (v >= 0.0) & (v < h - 1.0)))


def refine_corners(
    gray: np.ndarray, corners_px: FloatArray, half: int, blur_px: float
) -> FloatArray:
    """``cv2.cornerSubPix`` of ``corners_px`` (N, 2) in a ``2 half + 1`` window, on ``gray``
    smoothed by a Gaussian of σ = ``blur_px`` (0: none) around the corners.

    On sharp edges the gradient refiner "pixel-locks": its error is a function of the corner's
    sub-pixel phase (up to ±0.09 px on 27 px squares); where the board's squares span a near
    integer number of pixels that error grows with the distance from the centre and reads as
    a 0.1 % scale error of the pattern (docs/known-issues.md). σ = 1.5 px brings it to ≤ 0.01 px
    on exact images (:mod:`pipeline.vision.ideal`) and averages render noise.
    """
    reach = half + 2 + int(np.ceil(3.0 * blur_px))
    x0, y0 = (max(int(np.floor(v)) - reach, 0) for v in corners_px.min(axis=0))
    x1 = min(int(np.ceil(corners_px[:, 0].max())) + reach + 1, gray.shape[1])
    y1 = min(int(np.ceil(corners_px[:, 1].max())) + reach + 1, gray.shape[0])
    patch = np.asarray(gray[y0:y1, x0:x1], dtype=np.float32)
    if blur_px > 0:
        patch = np.asarray(cv2.GaussianBlur(patch, (0, 0), blur_px), dtype=np.float32)
    start = (corners_px - [x0, y0]).astype(np.float32).reshape(-1, 1, 2)
    refined = cv2.cornerSubPix(patch, start, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return np.asarray(refined, dtype=np.float64).reshape(-1, 2) + [x0, y0]


def repair_outliers(
    corners_px: FloatArray, pattern: tuple[int, int], spacing_px: float, max_outliers: int = 3
) -> FloatArray:
    """Corners (row-major grid order) whose refinement ran off, put back on the grid.

    The refiner can be pulled off a corner by an edge that is not the board's (a hard shadow
    line through the corner, a specular streak). The other corners' homography (grid indices →
    image; exact for a plane seen through a pinhole) predicts each corner; a corner further
    than ``max(1 px, 0.15 spacing)`` from its prediction by the others is replaced by that
    prediction (at most ``max_outliers``; more, and the corners are returned as they are, for
    the PnP reprojection gate to judge).
    """
    nx, ny = pattern
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    grid = np.column_stack([i.ravel(), j.ravel()]).astype(np.float64)
    tol = max(1.0, 0.15 * spacing_px)
    inlier = np.ones(len(corners_px), bool)
    for _ in range(max_outliers + 1):
        pred = _apply_homography(fit_homography(grid[inlier], corners_px[inlier]), grid)
        r = np.linalg.norm(pred - corners_px, axis=1)
        worst = int(np.argmax(np.where(inlier, r, -1.0)))
        if r[worst] <= tol:
            out = corners_px.copy()
            out[~inlier] = pred[~inlier]
            return out
        inlier[worst] = False
    return corners_px


class _Clock:
    """Wall and thread-CPU time since construction [ms]."""

    def __init__(self) -> None:
        self.wall0, self.cpu0 = time.perf_counter(), time.thread_time()

    def wall_ms(self) -> float:
        return (time.perf_counter() - self.wall0) * 1e3

    def cpu_ms(self) -> float:
        return (time.thread_time() - self.cpu0) * 1e3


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
        World coordinates of the inner corners (:func:`pipeline.camera.board_corners_W`), used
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
            return Detection(
                False, "out_of_view", clock.wall_ms(), clock.cpu_ms(), stages_ms=stages
            )
        if roi is not None:
            scale = float(np.clip(square_px / cfg.target_square_px, 1.0, full_scale))
            attempts.append((roi, scale))
    if not attempts or attempts[0][0] != full_roi:
        attempts.append((full_roi, full_scale))
    reason, corners, n_x = "no_board", None, 0
    roi, scale = attempts[0]
    for k, (roi, scale) in enumerate(attempts):
        if k > 0 and clock.cpu_ms() > 0.5 * cfg.budget_ms:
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
        if clock.cpu_ms() > cfg.budget_ms:  # it costs a quarter of the first look
            reason = "budget"
        else:
            roi, scale = full_roi, coarse
            reason, corners, n_x = _search(gray, roi, scale, pattern, cfg, clock, stages)
    return Detection(
        reason == "ok", reason, clock.wall_ms(), clock.cpu_ms(), corners, roi, scale, n_x, stages
    )
