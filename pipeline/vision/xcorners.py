"""X-corner detection: the saddle points where four squares of the chessboard meet.

:func:`xcorner_candidates` finds them on a small grey working image in time linear in its
pixels: non-maximum-suppressed peaks of the Hessian saddle response ``Ixy² - Ixx Iyy``, each
verified by a ring test (the ChESS score of Bennett & Lasenby 2014: the 16 samples on a circle
of ``_RING_RADIUS_PX`` working pixels must alternate dark-bright-dark-bright with point symmetry
and high amplitude). :func:`largest_cluster` keeps the largest group of them chained by
neighbour links (the board's, on a cluttered frame). Positions are working-image pixels (x
right, y down). The time-budgeted search of :mod:`pipeline.vision.detect` calls both;
:mod:`pipeline.vision.grid` orders the cluster into the board's grid.
"""

from __future__ import annotations

import cv2
import numpy as np

from pipeline.geometry import FloatArray

_RING_RADIUS_PX = 3.0  # ChESS ring radius at the working scale [px]
_RING = np.arange(16) * (2 * np.pi / 16)
_RING_DX = np.round(_RING_RADIUS_PX * np.cos(_RING)).astype(np.intp)
_RING_DY = np.round(_RING_RADIUS_PX * np.sin(_RING)).astype(np.intp)
_SADDLE_FLOOR = 64.0  # minimum Hessian saddle response (Sobel units²) of a candidate
_MAX_CANDIDATES = 400  # strongest saddle peaks examined per frame
_CHESS_MIN = 1.2  # minimum ChESS score per unit ring amplitude of a verified X-corner


def xcorner_candidates(
    work: np.ndarray, min_contrast: float, mean_weight: float = 16.0
) -> FloatArray:
    """Verified X-corner candidates (M, 3): x, y [working px] and ChESS score per unit amplitude,
    strongest first, of a small grey image.

    Peaks of the Hessian saddle response ``Ixy² - Ixx Iyy`` (5x5 non-maximum suppression, at
    most ``_MAX_CANDIDATES`` strongest), kept when the 16-sample ring around them has an
    amplitude of at least ``min_contrast`` grey levels and a ChESS score of at least
    ``_CHESS_MIN`` per unit amplitude (alternating quadrants with point symmetry).
    ``mean_weight`` weighs ChESS's mean term (the ring's mean against the centre's: 16, the
    paper's, rejects edges and blobs; a clipped frame's X-corners have a centre brighter than
    their ring, as the white spreads over the edges, and get a lighter weight).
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
    chess = sum_resp - diff_resp - mean_weight * mean_resp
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
