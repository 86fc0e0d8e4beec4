"""Hostile frames: never a crash, never a false detection, never over the time budget, and every
board plain ``cv2.findChessboardCorners`` finds is found by our detector too.

Frames: synthetic views of the board (exact ground truth) over the four backgrounds, each also
dimmed, over- and under-exposed, blurred hard, shadowed across the board, cut to half a board,
drowned in noise; and frames without the board (a tiled floor, noise, a checkerboard floor of
smaller squares, black, white).
"""

from __future__ import annotations

import dataclasses
import time

import cv2
import numpy as np
import pytest

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics
from pipeline.config import Config
from pipeline.vision import synthetic as syn
from pipeline.vision.detect import detect_board

W, H = 640, 360


def _variants(img: np.ndarray, corners: np.ndarray, rng: np.random.Generator) -> dict:
    """name -> (image, whether the whole board is in it)."""
    f = img.astype(np.float32)
    yy, xx = np.mgrid[0:H, 0:W]
    c = corners.mean(axis=0)
    shadow = np.where((xx - c[0]) * 0.8 + (yy - c[1]) * 0.6 > 0, 0.35, 1.0)  # across the board
    half = img.copy()
    half[:, int(c[0]) :] = 128  # the right half of the board gone
    return {
        "plain": (img, True),
        "dim": (np.clip(f * 0.25, 0, 255).astype(np.uint8), True),
        "over-exposed": (np.clip(f * 2.2, 0, 255).astype(np.uint8), True),
        "under-exposed": (np.clip(f * 0.08, 0, 255).astype(np.uint8), True),
        "blur 2 px": (cv2.GaussianBlur(img, (0, 0), 2.0), True),
        "blur 6 px": (cv2.GaussianBlur(img, (0, 0), 6.0), True),
        "shadow": (np.clip(f * shadow, 0, 255).astype(np.uint8), True),
        "noise": (np.clip(f + rng.normal(0, 60, f.shape), 0, 255).astype(np.uint8), True),
        "half board": (half, False),
    }


def _no_board(rng: np.random.Generator, cfg: Config) -> dict:
    out = {g: syn.draw_frame(np.eye(3), None, cfg.board, W, H, rng, ground=g)
           for g in ("tiles", "noise", "fractal")}  # fmt: skip
    yy, xx = np.mgrid[0:H, 0:W]
    out["checker floor, 12 px"] = np.where((xx // 12 + yy // 12) % 2, 200, 40).astype(np.uint8)
    out["checker floor, 40 px"] = np.where((xx // 40 + yy // 40) % 2, 220, 30).astype(np.uint8)
    out["black"] = np.zeros((H, W), np.uint8)
    out["white"] = np.full((H, W), 255, np.uint8)
    return out


REFERENCE_MS = 4.1  # _reference_ms's median over the frames, idle 2-core AMD EPYC VM, 2026-12-22
BACKSTOP_X_BUDGET = 2.5  # the CPU-time backstop, in budgets of a machine as fast as that one


def _reference_ms(img: np.ndarray) -> float:
    """CPU time [ms] of a fixed, content-independent workload on a frame: the machine's speed."""
    t0 = time.thread_time()
    for _ in range(4):
        cv2.Sobel(cv2.GaussianBlur(img.astype(np.float32), (0, 0), 2.0), cv2.CV_32F, 1, 1, ksize=5)
    return (time.thread_time() - t0) * 1e3


def _detect(img: np.ndarray, cfg: Config):
    t0 = time.thread_time()
    det = detect_board(img, cfg.board.inner_corners, board_corners_W(cfg.board), cfg.vision)
    return det, (time.thread_time() - t0) * 1e3


@pytest.fixture(scope="module")
def frames(cfg: Config) -> list[tuple[str, np.ndarray, np.ndarray | None]]:
    rng = np.random.default_rng(11)
    K = intrinsics(cfg.camera, W, H).K
    views = syn.sample_views(K, cfg.board, W, H, 6, rng, distance_m=(1.5, 4.0),
                             tilt_deg=(0.0, 40.0), roll_deg=180.0, target_jitter_m=0.3,
                             margin_px=6.0)  # fmt: skip
    out = []
    for v, T_W_C in enumerate(views):
        for ground in ("fractal", "tiles", "noise", "blank"):
            f = syn.synthetic_frame(K, T_W_C, cfg.board, W, H, rng, ground=ground)
            for name, (img, whole) in _variants(f.image, f.corners_px, rng).items():
                out.append((f"view {v}, {ground}, {name}", img, f.corners_px if whole else None))
    out += [(name, img, None) for name, img in _no_board(rng, cfg).items()]
    return out


@pytest.mark.slow
def test_hostile_frames_never_crash_lie_or_overrun(cfg: Config, frames) -> None:
    n_whole, missed, false, slow, inaccurate, timed_out = 0, [], [], [], [], []
    worst = (0.0, "")
    for name, img, truth in frames:
        det, cpu_ms = _detect(img, cfg)
        if cpu_ms > cfg.vision.budget_ms:
            slow.append((name, round(cpu_ms, 1)))
        if det.found:
            assert det.corners_px is not None and truth is not None, name
            e = min((np.linalg.norm(c - truth, axis=1) for c in (det.corners_px,
                     det.corners_px[::-1])), key=lambda x: x.max())  # fmt: skip
            square = np.median(np.linalg.norm(np.diff(truth.reshape(5, 7, 2), axis=1), axis=2))
            if e.max() > 0.5 * square:  # another grid than the board's: a false detection
                false.append((name, float(e.max())))
            if "blur 6 px" not in name:  # (6 px blur: up to 3.5 px; PnP's gate rejects it)
                worst = max(worst, (float(e.max()), name))
            if np.median(e) > 0.3:  # medians of a kind: noise 0.17 px, 6 px blur 0.10
                inaccurate.append((name, float(np.median(e))))
        if truth is None:  # no whole board: nothing OpenCV could find that the detector must
            continue
        n_whole += 1
        if not det.found and det.reason == "budget":  # out of time (a loaded machine):
            timed_out.append(name)  # can it find the board given the time?
            roomy = dataclasses.replace(cfg.vision, budget_ms=4.0 * cfg.vision.budget_ms)
            det = detect_board(img, cfg.board.inner_corners, board_corners_W(cfg.board), roomy)
        # a board missed is a fault where plain OpenCV finds it (only there is cv2 asked: it
        # takes 80 ms a frame; it finds 169 of these 192 whole boards, 2026-12-25)
        if (
            not det.found
            and cv2.findChessboardCorners(
                img, cfg.board.inner_corners, flags=cv2.CALIB_CB_ADAPTIVE_THRESH
            )[0]
        ):
            missed.append((name, det.reason))
    assert not false, false  # never a board where there is none, never a wrong grid
    # The edges refiner (vision.corner_refiner, 2026-12-24) against cornerSubPix alone, over
    # these frames: worst corner on the hard shadow 0.97 px (2.44), 6 px blur's median 0.10 px
    # (0.85) and worst 3.5 (7.5), σ = 60 noise's median 0.17 (0.34)
    assert not inaccurate, inaccurate  # every frame's median corner error ≤ 0.3 px
    assert worst[0] < 1.5, worst  # one corner on a hard shadow edge: up to 0.97 px seen
    assert not missed, f"{len(missed)} boards cv2 finds are missed: {missed}"
    assert len(timed_out) <= n_whole // 50, timed_out  # the budget, not the method: ≤ 2 %
    assert n_whole >= 150  # the hard variants of whole boards, not only the easy ones
    # CPU time over the backstop: ≤ 1 % of the frames, each timed again, the least of 5 (a busy
    # machine's spikes). The backstop is in this machine's units: the budget bounds when a stage
    # may start, not the total, and the first look alone on a hard frame (a 12 px checker floor,
    # an under-exposed close view) took up to 1.7 x the budget on the idle 2-core VM of
    # 2026-12-22, where the reference work below took REFERENCE_MS; a slower or shared core
    # (pytest-xdist on 2 logical CPUs: up to 1.8 x) slows both alike. A detector twice as slow
    # fails it.
    slow_names = {name for name, _ in slow}
    retimed = {name: min(_detect(img, cfg)[1] for _ in range(5))
               for name, img, _ in frames if name in slow_names}  # fmt: skip
    backstop_ms = BACKSTOP_X_BUDGET * cfg.vision.budget_ms
    if any(ms > backstop_ms for ms in retimed.values()):  # the machine's speed, when it matters
        median_ms = float(np.median([_reference_ms(img) for _, img, _ in frames]))
        backstop_ms *= max(1.0, median_ms / REFERENCE_MS)
    slow = [(name, round(ms, 1)) for name, ms in retimed.items() if ms > backstop_ms]
    assert len(slow) <= len(frames) // 100, slow
