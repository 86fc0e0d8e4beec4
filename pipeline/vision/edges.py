"""A corner refiner that a foreign edge does not pull: each corner as the crossing of its two
board edges, each edge located robustly along both its arms.

``cv2.cornerSubPix`` solves for the point every gradient of its window points away from
(``gᵀ (p - c) = 0``); a hard edge that is not the board's (the vehicle's shadow, a cloud's
edge, a leaf) adds gradients with a long lever arm ``p - c`` and pulls the corner by pixels
(docs/known-issues.md "Detection under heavy blur and hard shadows"). Here each of the two
edges through a corner (directions from the assembled grid's homography) is sampled at
stations along both its arms, from the saddle's centre out to ``reach_frac`` of the square
(the corner's own window: no station is shared with a neighbour); at each station the edge's
offset along its normal is where the intensity profile across it crosses its mid-level (the
mean of the profile's two ends), the crossing nearest the centroid of the directional
derivative ``|∂I/∂n|`` under a Hann window re-centred on it. The derivative's centroid alone
pixel-locks: sampled from the bilinearly interpolated gradient it is pulled toward the pixel
grid (+324 ppm of pattern scale on the ideal 27 px squares, the crossing +70; 2026-12-25). A
station whose ends are not in the arm's light (a shadow's edge or a cloud's crosses its
profile: either end more than :data:`_LEVEL_TOL` of the arm's contrast off the arm's median
level) would move its mid-level; it keeps the centroid. A station a shadow's edge crosses is
an outlier of that set, so the
edge's offset is a robust location of the stations (their median, then Tukey's biweight), its
direction the grid's; the corner is where the two edges cross. Two passes re-centre the
stations on the corner.

**Polarity.** The frames are tone-mapped (sRGB): a blurred edge's derivative peaks toward its
bright side, so the two arms of one edge, whose bright sides face opposite ways, read it
±0.46 px apart on a `fast` frame (2026-12-24). The shift is the frame's (one tone curve, one
blur): half the arms' gap, signed by the corner's colour, over all the corners, removed from
every station before the robust location.

:func:`refine_on_edges` can keep cornerSubPix's corner where the crossing agrees with it to
``keep_within_px`` (``vision.edges_tolerance_px``); by default every corner is its crossing.
On rendered frames the crossings are the more precise (the sun-55° hover: 0.023 px RMS against
0.057 with cornerSubPix kept), and under noise of σ 2-10 grey levels on the ideal views
(0.013-0.038 px against cornerSubPix's 0.021-0.096); only on a noise-free ideal view can
cornerSubPix be (0.0043 against 0.0137 px on the 2.95 m hover; 2026-12-25). A shadow lying *along* a
board edge (an arm of the vehicle parallel to the board's lines) moves every station of that
arm alike: no local refiner tells it from the edge; :func:`pipeline.vision.grid.repair_outliers`
puts such a corner back on the others' homography when it is pulled far enough, and PnP drops
the rest as outliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.geometry import FloatArray
from pipeline.vision.grid import Region, apply_homography, fit_homography, grid_indices

#: half-width of the Hann window a station's derivative profile is weighed by [px], and its
#: re-centrings on the centroid
_PEAK_HALF_PX = 2.5
_CENTROID_ITERATIONS = 3
#: a station's profile ends more than this fraction of its arm's contrast off the arm's median
#: levels: a foreign edge crosses the profile, its mid-level crossing is not used
_LEVEL_TOL = 0.02
#: Tukey's biweight constant (95 % efficiency at the normal) and its scale's floor [px]
_TUKEY_C = 4.685
_SCALE_FLOOR_PX = 0.1
#: a station weaker than this fraction of the arm's strongest is no edge (a clipped or dark one)
_MIN_STRENGTH_FRAC = 0.15
#: a corner whose last step was under this has converged [px]
_CONVERGED_PX = 5e-2
#: stations along an arm this far apart [px] (the blurred image's samples are correlated
#: over about 2 σ: closer stations add time, not information)
_STATION_PX = 1.5
_MAX_STATIONS = 8


def grid_frame(corners_px: FloatArray, pattern: tuple[int, int]) -> tuple[FloatArray, FloatArray]:
    """Unit normals (N, 2, 2) of each corner's two edges (along the grid's rows, then its
    columns) from the homography of ``corners_px`` (row-major grid order), and each corner's
    square sides (N, 2) [px] along them."""
    grid = grid_indices(pattern)
    H = fit_homography(grid, corners_px)
    steps = ([0.5, 0.0], [0.0, 0.5])  # half a square along i, along j
    d = np.stack([apply_homography(H, grid + h) - apply_homography(H, grid - h) for h in steps], 1)
    side = np.linalg.norm(d, axis=2)
    d /= side[..., None]
    return np.stack([-d[..., 1], d[..., 0]], axis=2), side


def edges_reach_px(side_px: FloatArray, blur_px: float, reach_frac: float = 0.45) -> int:
    """The reach a :class:`~pipeline.vision.grid.Region` needs around the corners for
    :func:`refine_on_edges` [px]: the arms, a profile, two clipped steps and the gradient's."""
    return int(np.ceil(reach_frac * side_px.max() + _profile_half_px(blur_px) + 5.0))


def _profile_half_px(blur_px: float) -> float:
    """Half the length of a station's profile across its edge [px]: past the blurred edge's
    tails, so that its minimum is the flat's."""
    return 1.0 + 2.0 * blur_px


@dataclass(frozen=True)
class _Stations:
    """Where a frame's stations lie: the region's ``fields`` (H, W, 3: its gradient along x
    and y and its smoothed intensity, sampled by one remap), the stations' distances ``t``
    (S,) from the corner along the edge and the profile's samples ``s`` (P,) across it [px],
    and each corner's edge directions (N, 2, 2) and arms in reach (N, 2, S)."""

    fields: np.ndarray
    t: FloatArray
    s: FloatArray
    along: FloatArray
    arm: np.ndarray


def _stations(
    region: Region, normals: FloatArray, side_px: FloatArray, blur_px: float, reach_frac: float
) -> _Stations | None:
    """The frame's :class:`_Stations` (None: squares too small for an arm outside the saddle)."""
    core = 1.5 + 1.5 * blur_px  # the saddle's centre, where the two edges mix
    prof = _profile_half_px(blur_px)
    half = float(np.ceil(reach_frac * side_px.max()))
    if half <= core + 1.0:
        return None
    patch = region.patch
    fields = np.dstack([cv2.Sobel(patch, cv2.CV_32F, 1, 0, ksize=3),
                        cv2.Sobel(patch, cv2.CV_32F, 0, 1, ksize=3), patch])  # fmt: skip
    # stations out from the corner [px]: at most _MAX_STATIONS an arm (a large square's edge is
    # located as well by a few more widely spaced ones)
    n_out = max(2, min(_MAX_STATIONS, int((half - core) / _STATION_PX) + 1))
    out = np.linspace(core, half, n_out)
    t = np.concatenate([-out[::-1], out])
    s = np.arange(-prof, prof + 1e-9, 0.5)
    arm = np.abs(t)[None, None, :] <= reach_frac * side_px[..., None]
    along = np.stack([normals[..., 1], -normals[..., 0]], axis=-1)
    return _Stations(fields, t, s, along, arm)


def edge_offsets(
    region: Region,
    corners_px: FloatArray,
    normals: FloatArray,
    side_px: FloatArray,
    blur_px: float,
    reach_frac: float = 0.45,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Each station's edge offset as measured, polarity shift not removed: distances ``t``
    (S,) [px] of the stations from the corner (negative: the arm behind it), offsets (N, 2, S)
    [px] of the edge along its normal from ``corners_px``, and whether each station saw an
    edge (N, 2, S). Arguments as :func:`refine_on_edges`'s."""
    st = _stations(region, normals, side_px, blur_px, reach_frac)
    if st is None:
        raise ValueError("squares too small for the edge refiner")
    c = np.asarray(corners_px, np.float64) - [region.x0, region.y0]
    pos, ok = _offsets(st, c, normals, st.along, st.arm)
    return st.t, pos, ok


def refine_on_edges(
    region: Region,
    corners_px: FloatArray,
    pattern: tuple[int, int],
    normals: FloatArray,
    side_px: FloatArray,
    blur_px: float,
    keep_within_px: float = 0.0,
    reach_frac: float = 0.45,
    passes: int = 2,
) -> FloatArray:
    """Corners (N, 2) [px] refined as the crossings of their two edges (module docstring).

    Parameters
    ----------
    region : the frame smoothed by σ = ``blur_px`` around the corners
        (:func:`~pipeline.vision.grid.smoothed_region`, reach :func:`edges_reach_px`).
    corners_px : (N, 2) start [full-frame px], within about 2 px of the corners, in the grid's
        row-major order (``k = j nx + i``).
    pattern : (nx, ny) inner corners per row and per column.
    normals, side_px : :func:`grid_frame`'s (N, 2, 2) edge normals and (N, 2) square sides.
    blur_px : the region's smoothing σ [px].
    keep_within_px : a corner whose crossing lies within this of its start keeps the start
        (``vision.edges_tolerance_px``: the start is ``cv2.cornerSubPix``'s, more precise on a
        clean corner; 0: every corner is its crossing).
    reach_frac : the arms' stations reach this fraction of the square side (< 0.5: a corner's
        stations are its own).
    passes : re-centrings of the stations on the corner.
    """
    st = _stations(region, normals, side_px, blur_px, reach_frac)
    if st is None:
        return corners_px
    c = np.asarray(corners_px, np.float64) - [region.x0, region.y0]
    nx, ny = pattern
    k = np.arange(nx * ny)
    parity = np.where((k % nx + k // nx) % 2, -1.0, 1.0)  # the corner's colour
    active, polarity = np.arange(len(c)), None
    neg = st.t < 0  # the stations on the arm behind the corner
    for _ in range(passes):
        pos, ok = _offsets(st, c[active], normals[active], st.along[active], st.arm[active])
        if polarity is None:  # the frame's: half the arms' gap, signed by the corner's colour
            half_gap = 0.5 * (_masked_median(pos, ok & neg) - _masked_median(pos, ok & ~neg))
            polarity = np.median(half_gap * parity[active, None], axis=0)
        pos = pos - np.where(neg, 1.0, -1.0) * (parity[active, None] * polarity)[..., None]
        # the crossing: nᵢ · step = offsetᵢ for both edges
        step = _crossing_step(normals[active], _robust_location(pos, ok))
        c[active] += np.clip(step, -2.0, 2.0)  # at most 2 px a pass: the stations follow
        active = active[np.abs(step).max(axis=1) > _CONVERGED_PX]
        if not len(active):
            break
    out = c + [region.x0, region.y0]
    # a corner carried off by more than a quarter of its square: no edge of its own was
    # found (heavy blur, a bar along an edge); the start is kept for repair_outliers to judge
    moved = np.linalg.norm(out - corners_px, axis=1)
    keep = (moved > 0.25 * side_px.min(axis=1)) | (moved <= keep_within_px)
    out[keep] = corners_px[keep]
    return out


def _crossing_step(normals: FloatArray, offset: FloatArray) -> FloatArray:
    """The step (M, 2) with ``nᵢ · step = offsetᵢ`` for both edges (normals (M, 2, 2), offsets
    (M, 2) [px]); zero where the two normals are nearly parallel (no crossing to find)."""
    n = normals
    det = n[:, 0, 0] * n[:, 1, 1] - n[:, 0, 1] * n[:, 1, 0]
    ok = np.abs(det) > 0.1  # the edges more than about 6° apart
    safe = np.where(ok, det, 1.0)
    sx = (offset[:, 0] * n[:, 1, 1] - offset[:, 1] * n[:, 0, 1]) / safe
    sy = (n[:, 0, 0] * offset[:, 1] - n[:, 1, 0] * offset[:, 0]) / safe
    return np.where(ok[:, None], np.column_stack([sx, sy]), 0.0)


def _offsets(
    st: _Stations, c: FloatArray, normals: FloatArray, along: FloatArray, arm: np.ndarray
) -> tuple[FloatArray, np.ndarray]:
    """Each station's edge offset (M, 2, S) [px] along its normal from corners ``c`` (M, 2)
    [region px], and whether it saw an edge."""
    m, n_t, s = len(c), len(st.t), st.s
    # samples at c + t d + s n of the gradient and intensity, laid out (P across, M·2·S stations)
    # so that every reduction over a profile runs down contiguous rows
    bx = (c[:, None, None, 0] + st.t * along[:, :, None, 0]).ravel()
    by = (c[:, None, None, 1] + st.t * along[:, :, None, 1]).ravel()
    nx_ = np.repeat(normals[..., 0].ravel(), n_t)
    ny_ = np.repeat(normals[..., 1].ravel(), n_t)
    mx = (bx + s[:, None] * nx_).astype(np.float32)
    my = (by + s[:, None] * ny_).astype(np.float32)
    sampled = cv2.remap(st.fields, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    gx, gy, I = sampled[..., 0], sampled[..., 1], sampled[..., 2]
    D = np.abs(gx * nx_.astype(np.float32) + gy * ny_.astype(np.float32))
    D -= D.min(axis=0)
    # the edge's offset: the centroid of D under a Hann window re-centred on it (a window
    # fixed on the sampled peak would pull the centroid toward the sample grid: pixel-locking)
    pos = s[np.argmax(D, axis=0)].astype(np.float32)
    s32 = s.astype(np.float32)[:, None]
    total = D.sum(axis=0)
    for _ in range(_CENTROID_ITERATIONS):
        u = np.minimum(np.abs(s32 - pos) * np.float32(np.pi / (2.0 * _PEAK_HALF_PX)), np.pi / 2)
        wD = np.cos(u) ** 2 * D
        total = wD.sum(axis=0)
        pos = (s32 * wD).sum(axis=0) / np.maximum(total, 1e-12)
    strength = total.reshape(m, 2, n_t) * arm
    ok = strength > _MIN_STRENGTH_FRAC * strength.max(axis=2, keepdims=True)
    cross, lo, hi = _mid_level_crossings(I, s32, pos)
    lit = _in_arm_light(lo.reshape(m, 2, n_t), hi.reshape(m, 2, n_t), ok, st.t < 0)
    pos = np.where(lit.ravel() & np.isfinite(cross), cross, pos)
    return pos.reshape(m, 2, n_t).astype(np.float64), ok


def _mid_level_crossings(
    I: np.ndarray, s: np.ndarray, near: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per profile (columns of the intensities ``I`` (P, K) sampled at ``s`` (P, 1) [px]) the
    crossing [px] of its mid-level nearest ``near`` (K,) (NaN: none), and its two ends'
    levels (the mean of two samples each)."""
    lo, hi = I[:2].mean(axis=0), I[-2:].mean(axis=0)
    f = (I - 0.5 * (lo + hi)) * np.sign(hi - lo)  # rising through 0 at the edge
    up = (f[:-1] < 0) & (f[1:] >= 0)
    frac = f[:-1] / np.where(up, f[:-1] - f[1:], -1.0)
    at = s[:-1] + frac * (s[1] - s[0])
    gap = np.where(up, np.abs(at - near), np.inf)
    j = np.argmin(gap, axis=0)
    k = np.arange(I.shape[1])
    return np.where(np.isfinite(gap[j, k]), at[j, k], np.nan), lo, hi


def _in_arm_light(lo: FloatArray, hi: FloatArray, ok: np.ndarray, behind: np.ndarray) -> np.ndarray:
    """Stations (M, 2, S) whose profile ends (``lo``, ``hi``) are within :data:`_LEVEL_TOL` of
    their arm's contrast of the arm's median levels (its ``ok`` stations; ``behind``: the
    stations on the arm behind the corner, the others in front)."""
    out = np.zeros(lo.shape, bool)
    for arm in (behind, ~behind):
        sel = ok & arm
        m_lo, m_hi = _masked_median(lo, sel)[..., None], _masked_median(hi, sel)[..., None]
        tol = _LEVEL_TOL * np.abs(m_hi - m_lo)
        out |= sel & (np.abs(lo - m_lo) <= tol) & (np.abs(hi - m_hi) <= tol)
    return out


def _masked_median(x: FloatArray, ok: np.ndarray) -> FloatArray:
    """Per row of ``x`` (..., S) the median of its ``ok`` entries (0 where none is)."""
    shape, n = x.shape[:-1], x.shape[-1]
    k = ok.reshape(-1, n).sum(axis=1)
    srt = np.sort(np.where(ok, x, np.inf).reshape(-1, n), axis=1)
    rows = np.arange(len(k))
    lo, hi = srt[rows, np.maximum((k - 1) // 2, 0)], srt[rows, np.minimum(k // 2, n - 1)]
    return np.where(k > 0, 0.5 * (lo + hi), 0.0).reshape(shape)


def _robust_location(x: FloatArray, ok: np.ndarray) -> FloatArray:
    """Per row of ``x`` (..., S): the median of the ``ok`` entries, then Tukey's biweight
    location (four reweightings; the scale: the MAD about the median, at least
    ``_SCALE_FLOOR_PX``)."""
    x = np.where(ok, x, 0.0)
    loc = _masked_median(x, ok)
    scale = np.maximum(1.4826 * _masked_median(np.abs(x - loc[..., None]), ok), _SCALE_FLOOR_PX)
    for _ in range(2):
        u = (x - loc[..., None]) / (_TUKEY_C * scale[..., None])
        w = np.where(ok & (np.abs(u) < 1.0), (1.0 - u * u) ** 2, 0.0)
        total = w.sum(axis=-1)
        loc = np.where(total > 0, (w * x).sum(axis=-1) / np.maximum(total, 1e-12), loc)
    return loc
