"""The edge-crossing corner refiner: a shadow's edge does not pull it, a clean corner keeps
cornerSubPix's precision, the tone curve's polarity shift is removed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics
from pipeline.config import Config
from pipeline.imaging import srgb_encode
from pipeline.vision import synthetic as syn
from pipeline.vision.corner_error import project_corners
from pipeline.vision.detect import detect_board
from pipeline.vision.edges import edge_offsets, edges_reach_px, grid_frame, refine_on_edges
from pipeline.vision.grid import refine_corners, repair_outliers, smoothed_region
from pipeline.vision.ideal import ideal_frame
from tests.test_ideal_render import VIEWS, encoded

W, H = 640, 360
BLUR = 1.5


def _crossings(img, start, pattern, keep_within_px=0.0):
    normals, sides = grid_frame(start, pattern)
    region = smoothed_region(img, start, edges_reach_px(sides, BLUR), BLUR)
    return refine_on_edges(region, start, pattern, normals, sides, BLUR,
                           keep_within_px=keep_within_px)  # fmt: skip


@pytest.fixture(scope="module")
def shadowed(cfg: Config):
    """20 views 2-3.5 m away, each with a hard or soft shadow's edge (the light down to 35 %,
    its ramp 0.3-3 px) through a random corner: the frame, the clean frame, the true corners
    and each corner's distance from the shadow's edge [px]."""
    rng = np.random.default_rng(1)
    K = intrinsics(cfg.camera, W, H).K
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    out = []
    for _ in range(20):
        p = [rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(2.0, 3.5)]
        target = [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0]
        T = syn.look_at_T_W_C(p, target, rng.uniform(0, 2 * np.pi))
        fr = syn.synthetic_frame(K, T, cfg.board, W, H, rng, blur_sigma_px=0.7, noise_std=0.01)
        truth = fr.corners_px
        n = np.array([np.cos(a := rng.uniform(0, np.pi)), np.sin(a)])
        through = truth[rng.integers(len(truth))] + rng.normal(0, 5, 2)
        d = (xx - through[0]) * n[0] + (yy - through[1]) * n[1]
        light = 0.35 + 0.65 / (1 + np.exp(np.clip(-d / rng.uniform(0.3, 3.0), -50, 50)))
        img = np.clip(fr.image * light, 0, 255).astype(np.uint8)
        out.append((img, fr.image, truth, np.abs((truth - through) @ n)))
    return out


def test_a_shadows_edge_does_not_pull_the_crossing(cfg: Config, shadowed) -> None:
    """Corners within 10 px of the shadow's edge (72): cornerSubPix (then the detector's
    homography repair) is pulled 1.6 px RMS (median 0.55, p90 3.2); the crossing 0.58 RMS,
    median 0.17 and p90 0.54 (2026-12-25; 0.78, 0.20, 0.59 with each station the derivative's
    centroid). On the clean frames every corner's crossing is within 0.013 px RMS of the
    truth (the centroid's 0.018), cornerSubPix's 0.042."""
    pattern = cfg.board.inner_corners
    rng = np.random.default_rng(2)
    sub, cross, clean = [], [], []
    for img, plain, truth, dist in shadowed:
        side = float(np.median(np.linalg.norm(np.diff(truth.reshape(5, 7, 2), axis=1), axis=2)))
        start = truth + rng.normal(0, 0.7, truth.shape)
        a = repair_outliers(refine_corners(img, start, 8, BLUR), pattern, side)
        b = _crossings(img, a, pattern)
        near = dist < 10
        sub += list(np.linalg.norm(a - truth, axis=1)[near])
        cross += list(np.linalg.norm(b - truth, axis=1)[near])
        c = _crossings(plain, refine_corners(plain, start, 8, BLUR), pattern)
        clean += list(np.linalg.norm(c - truth, axis=1))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in
           (("sub", sub), ("cross", cross), ("clean", clean))}  # fmt: skip
    assert len(sub) > 60
    assert rms["sub"] > 1.0, rms  # the pull this refiner exists for
    assert rms["cross"] < 0.55 * rms["sub"], rms
    assert np.median(cross) < 0.5 * np.median(sub), (np.median(cross), np.median(sub))
    assert np.percentile(cross, 90) < 0.8, np.percentile(cross, 90)
    assert rms["clean"] < 0.016, rms


@pytest.mark.parametrize("position, roll, bound_px", VIEWS)
def test_the_tone_curves_polarity_is_removed(cfg: Config, position, roll, bound_px) -> None:
    """On the ideal sRGB frames every corner's crossing (none kept) is within 0.04 px RMS of
    the truth, though each edge's two arms, measured alone, disagree by about a pixel: the
    tone curve's polarity shift is removed."""
    img, truth = encoded(cfg, position, roll)
    pattern = cfg.board.inner_corners
    start = truth + 0.3
    err = np.linalg.norm(_crossings(img, start, pattern) - truth, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.04, err.max()
    # the shift itself: at the true corners each arm's stations put its edge off the corner,
    # the two arms of an edge to opposite sides (their bright sides face opposite ways)
    normals, sides = grid_frame(truth, pattern)
    region = smoothed_region(img, truth, edges_reach_px(sides, BLUR), BLUR)
    t, pos, ok = edge_offsets(region, truth, normals, sides, BLUR)
    arm_gap = [np.median(pos[c, e][ok[c, e] & (t < 0)]) - np.median(pos[c, e][ok[c, e] & (t > 0)])
               for c in range(len(truth)) for e in range(2)]  # fmt: skip
    assert 0.15 < np.median(np.abs(arm_gap)) < 1.5, np.median(np.abs(arm_gap))


def test_the_polarity_correction_mends_a_shadowed_srgb_corner(cfg: Config) -> None:
    """Ideal frames (exact, sRGB-encoded) under a shadow's edge (the light down to 30 %, a
    1 px ramp, in linear light): near it cornerSubPix is 0.53 px off at the median, the
    crossings 0.076, p90 0.267 (2026-12-25; each station the derivative's centroid before:
    0.104 and 0.237, the mid-level crossing gives up some of the tail where a shadow's ramp
    lies in a profile within the level gate). Deterministic: no noise, fixed draws."""
    preset = dataclasses.replace(cfg.preset("fast"), pixel_filter="blackman_harris",
                                 pixel_filter_width_px=1.5)  # fmt: skip
    K = intrinsics(cfg.camera, preset.width_px, preset.height_px).K
    pattern = cfg.board.inner_corners
    rng = np.random.default_rng(4)
    sub, cross = [], []
    for _ in range(8):
        p = [rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(2.2, 3.2)]
        T = syn.look_at_T_W_C(p, [0.0, 0.0, 0.0], rng.uniform(0, 2 * np.pi))
        L = ideal_frame(K, T, cfg.board, cfg.world, preset)
        truth = project_corners(K, np.zeros(5), T, board_corners_W(cfg.board))
        yy, xx = np.mgrid[0 : L.shape[0], 0 : L.shape[1]].astype(np.float32)
        side = float(np.median(np.linalg.norm(np.diff(truth.reshape(5, 7, 2), axis=1), axis=2)))
        for _ in range(3):
            n = np.array([np.cos(a := rng.uniform(0, np.pi)), np.sin(a)])
            through = truth[rng.integers(len(truth))] + rng.normal(0, 4, 2)
            d = (xx - through[0]) * n[0] + (yy - through[1]) * n[1]
            light = 0.3 + 0.7 / (1 + np.exp(np.clip(-d, -50, 50)))
            img = np.round(srgb_encode(L * light) * 255).astype(np.uint8)
            start = truth + rng.normal(0, 0.5, truth.shape)
            a = repair_outliers(refine_corners(img, start, 8, BLUR), pattern, side)
            near = np.abs((truth - through) @ n) < 10
            sub += list(np.linalg.norm(a - truth, axis=1)[near])
            cross += list(np.linalg.norm(_crossings(img, a, pattern) - truth, axis=1)[near])
    assert len(cross) > 80 and np.median(sub) > 0.4, (len(cross), np.median(sub))
    assert np.median(cross) < 0.09, np.median(cross)
    assert np.percentile(cross, 90) < 0.29, np.percentile(cross, 90)


def test_the_detectors_crossings_beat_cornersubpix_clean_or_shadowed_and_can_keep_it(
    cfg: Config, shadowed
) -> None:
    """``corner_refiner: edges`` (the default, every corner its crossing) is more precise than
    ``subpix`` on the clean frames (0.0096 px RMS against 0.042, 2026-12-25) and pulled about a
    third as far near the shadow's edge (0.93 against 2.76); with ``edges_tolerance_px: 0.3``
    it keeps cornerSubPix's corners where the crossings agree with them (on the clean frames
    most of the corners, the same bits)."""
    X = board_corners_W(cfg.board)
    subpix = dataclasses.replace(cfg.vision, corner_refiner="subpix")
    keeping = dataclasses.replace(cfg.vision, edges_tolerance_px=0.3)
    assert cfg.vision.corner_refiner == "edges" and cfg.vision.edges_tolerance_px == 0.0
    names = (("edges", cfg.vision), ("subpix", subpix), ("keeping", keeping))
    same, err, clean = [], {n: [] for n, _ in names}, {n: [] for n, _ in names}
    for img, plain, truth, dist in shadowed[:10]:
        for name, v in names:
            for frame, out, sel in ((plain, clean, dist >= 0), (img, err, dist < 10)):
                d = detect_board(frame, cfg.board.inner_corners, X, v)
                if d.found:
                    c = min((d.corners_px, d.corners_px[::-1]),
                            key=lambda c: np.linalg.norm(c - truth, axis=1).mean())  # fmt: skip
                    out[name].append(np.linalg.norm(c - truth, axis=1)[sel])
        same.append(np.mean(clean["keeping"][-1] == clean["subpix"][-1]))
    assert all(len(v) == 10 for v in clean.values()), {n: len(v) for n, v in clean.items()}
    assert np.mean(same) > 0.75, same
    rms = {k: {n: float(np.sqrt(np.mean(np.concatenate(v[n]) ** 2))) for n in v}
           for k, v in (("clean", clean), ("shadowed", err))}  # fmt: skip
    assert rms["clean"]["edges"] < 0.5 * rms["clean"]["subpix"], rms
    assert rms["clean"]["keeping"] < 1.1 * rms["clean"]["subpix"], rms
    assert rms["shadowed"]["edges"] < 0.6 * rms["shadowed"]["subpix"], rms
    assert rms["shadowed"]["keeping"] < 0.6 * rms["shadowed"]["subpix"], rms


def test_degenerate_edges_leave_the_corners_where_they_were(cfg: Config, shadowed) -> None:
    """Two edges' normals nearly parallel (a grid seen edge-on): no crossing to find, no
    exception; the corners come back as they went in."""
    img, _, truth, _ = shadowed[0]
    pattern = cfg.board.inner_corners
    normals, sides = grid_frame(truth, pattern)
    normals[:, 1] = normals[:, 0]  # both edges along one direction
    region = smoothed_region(img, truth, edges_reach_px(sides, BLUR), BLUR)
    out = refine_on_edges(region, truth, pattern, normals, sides, BLUR)
    assert np.array_equal(out, truth)


def test_a_stations_crossing_is_its_mid_level_and_a_foreign_edge_keeps_its_centroid() -> None:
    """The mid-level crossing of a ramp is where the ramp is halfway (interpolated between
    samples), the crossing nearest the centroid when a profile crosses more than once, none
    (NaN: the centroid is kept) for a flat profile; a station whose profile end is more than
    2 % of its arm's contrast off the arm's level is not in its arm's light, nor is one that
    saw no edge."""
    from pipeline.vision.edges import _in_arm_light, _mid_level_crossings

    s = np.arange(-4.0, 4.01, 0.5, dtype=np.float32)[:, None]
    ramp = np.clip(50.0 + 40.0 * (s[:, 0] - 0.3), 10.0, 90.0)  # 10 → 90, halfway at s = 0.3
    bumpy = np.where(np.abs(s[:, 0] + 2.0) < 0.3, 90.0, ramp)  # a stray bright sample at -2
    I = np.stack([ramp, 90.0 - (ramp - 10.0), np.full_like(ramp, 42.0), bumpy], axis=1)
    cross, lo, hi = _mid_level_crossings(I.astype(np.float32), s,
                                         np.array([0.0, 0.0, 0.0, 0.2], np.float32))  # fmt: skip
    assert cross[0] == pytest.approx(0.3, abs=1e-5) and cross[1] == pytest.approx(0.3, abs=1e-5)
    assert np.isnan(cross[2]) and cross[3] == pytest.approx(0.3, abs=1e-5)
    assert lo[0] == 10.0 and hi[0] == 90.0
    # one corner, one edge, 6 stations (3 behind the corner): the fifth's dark end 3 % off
    t = np.array([-3.0, -2.0, -1.0, 1.0, 2.0, 3.0])
    lo = np.full((1, 2, 6), 10.0)
    hi = np.full((1, 2, 6), 90.0)
    lo[0, 0, 4] += 0.03 * 80.0
    ok = np.ones((1, 2, 6), bool)
    ok[0, 1, 0] = False
    lit = _in_arm_light(lo, hi, ok, t < 0)
    assert not lit[0, 0, 4] and not lit[0, 1, 0]
    assert lit[0, 0, [0, 1, 2, 3, 5]].all() and lit[0, 1, 1:].all()
