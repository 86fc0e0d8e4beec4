"""Grid assembly: verified X-corners ordered into the board's ``nx`` x ``ny`` grid, refined.

:func:`assemble_grid` orders the X-corners of :mod:`pipeline.vision.xcorners` into the grid
(hull → quadrilateral → homography from grid indices → match every predicted corner), with the
least-squares homography of :func:`fit_homography`; ``cv2.findChessboardCorners``, whose quad
linking is what explodes on clutter, is not used. At full resolution :func:`inside_frame`
refuses a grid completed past the frame's edge, :func:`refine_corners` runs ``cv2.cornerSubPix``
and :func:`repair_outliers` puts a corner whose refinement ran off back on the others'
homography; :func:`canonical_chirality` reorders a mirrored grid into the board's handedness.
Points are pixels of the image they come from (working or full resolution; x right, y down);
grids are in row-major order, index ``k = j * nx + i``. Called by the time-budgeted search of
:mod:`pipeline.vision.detect`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.geometry import FloatArray

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)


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


def grid_indices(pattern: tuple[int, int]) -> FloatArray:
    """The (nx * ny, 2) grid indices (i, j) of ``pattern``'s corners in row-major order."""
    nx, ny = pattern
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    return np.column_stack([i.ravel(), j.ravel()]).astype(np.float64)


def apply_homography(H: FloatArray, p: FloatArray) -> FloatArray:
    """``H`` (3, 3) applied to points ``p`` (N, 2)."""
    q = p @ H[:2, :2].T + H[:2, 2]
    return q / (p @ H[2, :2] + H[2, 2])[:, None]


def canonical_chirality(corners_px: FloatArray, pattern: tuple[int, int]) -> FloatArray:
    """Reorder grid corners so that they have the board's handedness seen from the front.

    In :func:`pipeline.board.board_corners_W` order, seen from above the board (the only side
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
    ``max_peel`` times; then :func:`_grid_from_lattice`, and, if that fails too, the lattice
    walk again with the points of one neighbour kept (a shadow can leave a corner only its
    diagonal one). Returns (nx * ny, 2) in row-major grid order.
    """
    if spacing <= 0 or len(points) < min_matched:
        return None
    d = np.linalg.norm(points[:, None, :2] - points[None, :, :2], axis=2)
    kept = np.ones(len(points), bool)
    for k in np.nonzero(np.any(np.triu(d < 0.35 * spacing, 1), axis=0))[0]:
        kept[k] = not np.any(kept[:k] & (d[k, :k] < 0.35 * spacing))  # a stronger one is near
    d = d[kept][:, kept]
    links = np.sum(d < 1.6 * spacing, axis=1)  # itself and its neighbours
    pts = points[kept][links >= 3]  # two neighbours
    first, loose = pts, points[kept][links >= 2]
    for _ in range(max_peel + 1):
        if len(pts) < min_matched:
            break
        grid = _grid_from_hull(pts[:, :2], spacing, pattern, min_matched)
        if grid is not None:
            return grid
        hull = cv2.convexHull(pts[:, :2].astype(np.float32), returnPoints=False).ravel()
        pts = np.delete(pts, hull[np.argmin(pts[hull, 2])], axis=0)
    # The hull fails when X-corners are missing along it beyond one cut corner (the vehicle's
    # shadow over a corner of the board): index the points by walking their lattice instead.
    grid = _grid_from_lattice(first[:, :2], spacing, pattern, min_matched)
    if grid is None and len(loose) > len(first):
        # a corner the shadow left with one neighbour, a diagonal one, was dropped above; it
        # may be all that holds the grid's last column
        grid = _grid_from_lattice(loose[:, :2], spacing, pattern, min_matched)
    return grid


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
    grid = grid_indices(pattern)
    Hg = fit_homography(grid_src, v)
    for it in range(2):
        pred = apply_homography(Hg, grid)
        d = np.linalg.norm(pred[:, None, :] - points[None, :, :], axis=2)
        nearest = d.argmin(axis=1)
        ok = d[np.arange(len(pred)), nearest] < 0.35 * spacing
        if ok.sum() < min_matched or len(set(nearest[ok].tolist())) != int(ok.sum()):
            return None
        if it == 0:
            Hg = fit_homography(grid[ok], points[nearest[ok]])
    return _completed(grid[ok], points[nearest[ok]], pattern, spacing)


def _completed(
    ij: FloatArray, matched: FloatArray, pattern: tuple[int, int], spacing: float
) -> FloatArray | None:
    """The whole grid (row-major) from the points ``matched`` (K, 2) at grid indices ``ij``
    (K, 2): the matches themselves, the rest on their homography; None unless every match sits
    within 0.2 spacing of it. A plane's grid through a pinhole is exactly a homography: the
    matches do not sit on it when a whole outer row or column was missed (the board cut by the
    frame's edge) and the grid was stretched over the rest, one index off somewhere."""
    H = fit_homography(ij, matched)
    if np.max(np.linalg.norm(apply_homography(H, ij) - matched, axis=1)) > 0.2 * spacing:
        return None
    out = np.asarray(apply_homography(H, grid_indices(pattern)), dtype=np.float64)
    out[(ij[:, 1] * pattern[0] + ij[:, 0]).astype(np.intp)] = matched
    return out


def _grid_from_lattice(
    points: FloatArray, spacing: float, pattern: tuple[int, int], min_matched: int
) -> FloatArray | None:
    """Assembly by walking the lattice: grid indices for points (M, 2) from neighbour steps.

    From the point nearest the points' median, each point's neighbours within 1.6 spacings
    are reached by a step along ±u, ±v or a diagonal, u and v the lattice's two directions
    (the seed's two shortest non-parallel links, then each point's the steps along them that
    reached it: perspective turns the lattice slowly; a diagonal bridges a shadowed corner);
    the indices' bounding box must be the pattern's (``nx`` x ``ny`` either way round), and
    :func:`_completed` completes the grid (its homography must hold every point). Returns the
    grid in row-major order (unmatched corners on the homography), or None.
    """
    nx, ny = pattern
    m = len(points)
    if m < min_matched:
        return None
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    np.fill_diagonal(d, np.inf)
    seed = int(np.argmin(np.linalg.norm(points - np.median(points, axis=0), axis=1)))
    near = np.argsort(d[seed])[:4]
    u = points[near[0]] - points[seed]
    side = [points[k] - points[seed] for k in near[1:]]
    cross = [abs(u[0] * w[1] - u[1] * w[0]) / (np.linalg.norm(u) * np.linalg.norm(w)) for w in side]
    if max(cross) < 0.7:
        return None
    v = side[int(np.argmax(cross))]
    index = np.zeros((m, 2), dtype=np.int64)
    seen = np.zeros(m, bool)
    basis = np.zeros((m, 2, 2))  # the local (u, v) at each reached point
    index[seed], basis[seed], seen[seed] = (0, 0), (u, v), True
    queue = [seed]
    while queue:
        k = queue.pop(0)
        B = basis[k]
        det = B[0, 0] * B[1, 1] - B[0, 1] * B[1, 0]
        if abs(det) < 0.3 * spacing * spacing:  # the local u and v nearly parallel
            return None
        for j in np.nonzero(d[k] < 1.6 * spacing)[0]:
            step = points[j] - points[k]
            # step = a u + b v
            coef = np.array([step[0] * B[1, 1] - step[1] * B[1, 0],
                             B[0, 0] * step[1] - B[0, 1] * step[0]]) / det  # fmt: skip
            r = np.rint(coef)
            if np.abs(r).max() != 1 or np.abs(coef - r).max() > 0.3:
                continue  # not one lattice step (along u or v, or a diagonal: ±u ± v)
            target = index[k] + r.astype(np.int64)
            if not seen[j]:
                index[j], basis[j], seen[j] = target, B, True
                if np.abs(r).sum() == 1:  # a step along u or v: it is that direction here
                    axis = int(np.argmax(np.abs(r)))
                    basis[j][axis] = step * r[axis]
                queue.append(j)
            elif np.any(index[j] != target):
                return None  # the walk does not close: not one lattice
    if seen.sum() < min_matched:
        return None
    idx = index[seen] - index[seen].min(axis=0)
    span = tuple(int(x) + 1 for x in idx.max(axis=0))
    if span == (nx, ny):
        ij = idx
    elif span == (ny, nx):
        ij = idx[:, ::-1]
    else:
        return None
    if len({tuple(x) for x in ij.tolist()}) != len(ij):
        return None
    return _completed(ij.astype(np.float64), points[seen], pattern, spacing)


def inside_frame(corners_px: FloatArray, shape: tuple[int, ...]) -> bool:
    """Whether every corner (N, 2) lies on the frame of ``shape`` (H, W, ...), pixel edges included.

    A grid assembled from most of its X-corners predicts the missing ones by its homography;
    with the board cut by the frame's edge those lie outside, where no refiner can look.
    """
    h, w = shape[:2]
    u, v = corners_px[:, 0], corners_px[:, 1]
    return bool(np.all((u >= 0.0) & (u < w - 1.0) & (v >= 0.0) & (v < h - 1.0)))


@dataclass(frozen=True)
class Region:
    """A smoothed float32 crop of a grey frame and its origin (full-frame pixel of its
    ``patch[0, 0]``): what the corner refiners work on."""

    patch: np.ndarray
    x0: int
    y0: int


def smoothed_region(
    gray: np.ndarray, corners_px: FloatArray, reach_px: int, blur_px: float
) -> Region:
    """The crop of ``gray`` holding ``corners_px`` (N, 2) and ``reach_px`` around them,
    smoothed by a Gaussian of σ = ``blur_px`` (0: none)."""
    x0, y0 = (max(int(np.floor(v)) - reach_px, 0) for v in corners_px.min(axis=0))
    x1 = min(int(np.ceil(corners_px[:, 0].max())) + reach_px + 1, gray.shape[1])
    y1 = min(int(np.ceil(corners_px[:, 1].max())) + reach_px + 1, gray.shape[0])
    patch = np.asarray(gray[y0:y1, x0:x1], dtype=np.float32)
    if blur_px > 0:
        patch = np.asarray(cv2.GaussianBlur(patch, (0, 0), blur_px), dtype=np.float32)
    return Region(patch, x0, y0)


def subpix_reach_px(half: int, blur_px: float) -> int:
    """The reach a :class:`Region` needs around the corners for :func:`subpix` [px]."""
    return half + 2 + int(np.ceil(3.0 * blur_px))


def subpix(region: Region, corners_px: FloatArray, half: int) -> FloatArray:
    """``cv2.cornerSubPix`` of ``corners_px`` (N, 2) [full-frame px] in a ``2 half + 1`` window
    of ``region``.

    On sharp edges the gradient refiner "pixel-locks": its error is a function of the corner's
    sub-pixel phase (up to ±0.09 px on 27 px squares); where the board's squares span a near
    integer number of pixels that error grows with the distance from the centre and reads as
    a 0.1 % scale error of the pattern (docs/known-issues.md). A region smoothed by σ = 1.5 px
    brings it to ≤ 0.01 px on exact images (:mod:`pipeline.vision.ideal`) and averages render
    noise.
    """
    start = (corners_px - [region.x0, region.y0]).astype(np.float32).reshape(-1, 1, 2)
    refined = cv2.cornerSubPix(region.patch, start, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return np.asarray(refined, dtype=np.float64).reshape(-1, 2) + [region.x0, region.y0]


def refine_corners(
    gray: np.ndarray, corners_px: FloatArray, half: int, blur_px: float
) -> FloatArray:
    """:func:`subpix` of ``corners_px`` on ``gray`` smoothed by σ = ``blur_px`` around them."""
    region = smoothed_region(gray, corners_px, subpix_reach_px(half, blur_px), blur_px)
    return subpix(region, corners_px, half)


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
    grid = grid_indices(pattern)
    tol = max(1.0, 0.15 * spacing_px)
    inlier = np.ones(len(corners_px), bool)
    for _ in range(max_outliers + 1):
        pred = apply_homography(fit_homography(grid[inlier], corners_px[inlier]), grid)
        r = np.linalg.norm(pred - corners_px, axis=1)
        worst = int(np.argmax(np.where(inlier, r, -1.0)))
        if r[worst] <= tol:
            out = corners_px.copy()
            out[~inlier] = pred[~inlier]
            return out
        inlier[worst] = False
    return corners_px
