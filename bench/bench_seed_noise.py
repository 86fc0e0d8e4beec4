"""What a render's own noise does to the corners: one hover view rendered at ``SEEDS`` Cycles
seeds under each drawing of `fast`, the board detected in every frame.

The default world, the camera straight down at 3 m and 5 m over the board, one pose a height:
a run of ``SEEDS`` frames of that one pose (each frame its own Cycles seed), rendered in a
renderer process of its own per drawing. Per corner the error against the projected truth
splits into its mean over the seeds (the drawing's bias, which every seed shares) and what a
seed moves it by (the noise: the RMS about that mean, ``n / (n - 1)`` corrected); the pixels'
standard deviation over the seeds on the print shows where the noise lies (on the squares'
edges, or on the flat paper like the sky's noise).
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline.board import board_corners_true_W, board_corners_W
from pipeline.config import load_config
from pipeline.files.renderplan import plan_render, read_render_log, write_pose_run
from pipeline.files.rundir import RunPaths
from pipeline.stages.common import launch_renderer
from pipeline.vision.corner_error import project_corners
from pipeline.vision.detect import Prior, detect_board

SEEDS = 8
SIGMA_GAIN = 20.0  # the σ maps' grey levels a DN
HEIGHTS_M = (3.0, 5.0)
FORMER = {"samples": 4, "supersample": 1, "denoiser": "openimagedenoise",
          "denoiser_quality": "balanced", "denoiser_prefilter": "fast"}  # fmt: skip
VARIANTS: dict[str, dict[str, Any]] = {
    "`fast` (2 x 2 sub-pixels of one sample)": {},
    "the former `fast` (4 samples, OpenImageDenoise balanced)": FORMER,
    "4 samples, no denoiser": {**FORMER, "denoiser": "none"},
    "16 samples, no denoiser": {**FORMER, "samples": 16, "denoiser": "none"},
}


def _measure(work: Path, height_m: float, keys: dict[str, Any]) -> tuple[dict[str, float], Any]:
    """The drawing ``keys``'s corner noise and bias at ``height_m`` (module docstring), and the
    σ map on the print (uint8, ``SIGMA_GAIN`` grey levels a DN)."""
    cfg = load_config(overrides={
        "sim": {"altitude_m": height_m}, "imaging": {"enabled": False},
        "render": {"presets": {"fast": {**keys, "motion_blur": False, "shutter_s": 0.0}}},
    })  # fmt: skip
    shutil.rmtree(work, ignore_errors=True)
    p_W = np.tile([0.0, 0.0, height_m], (SEEDS, 1))
    q_WB = np.tile([1.0, 0.0, 0.0, 0.0], (SEEDS, 1))
    write_pose_run(work, cfg, p_W, q_WB, cycles_seed=1)
    launch_renderer(work, "fast", progress=False)
    plan = plan_render(work, "fast")
    K = plan.intrinsics.K
    truth = project_corners(K, np.asarray(cfg.camera.distortion_k1_k2_p1_p2_k3, float),
                            plan.frames[0].T_W_C, board_corners_true_W(cfg.board))  # fmt: skip
    errors, grays = [], []
    for f in plan.frames:
        image = cv2.imread(str(f.png), cv2.IMREAD_UNCHANGED)
        grays.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float64))
        d = detect_board(image, cfg.board.inner_corners, board_corners_W(cfg.board), cfg.vision,
                         Prior(f.T_W_C, K))  # fmt: skip
        if d.found and d.corners_px is not None:
            nearest = np.argmin(((truth[:, None] - d.corners_px[None]) ** 2).sum(-1), axis=1)
            errors.append(d.corners_px[nearest] - truth)
    e = np.stack(errors)  # (seeds, corners, 2) [px]
    n = len(e)
    bias = e.mean(axis=0)
    noise = float(np.sqrt(((e - bias) ** 2).sum(-1).mean() * n / (n - 1)))
    std = np.std(np.stack(grays), axis=0, ddof=1)
    (u0, v0), (u1, v1) = truth.min(axis=0), truth.max(axis=0)
    print_std = std[int(v0) : int(v1) + 1, int(u0) : int(u1) + 1]
    sigma = np.clip(print_std * SIGMA_GAIN, 0, 255).astype(np.uint8)
    log = read_render_log(RunPaths(work).render_log)
    seconds = [float(row.split(",")[1]) for _, row in sorted(log.items())][1:]
    return {"found": n, "rms_px": float(np.sqrt((e**2).sum(-1).mean())), "noise_px": noise,
            "bias_px": float(np.sqrt((bias**2).sum(-1).mean())),
            "print_std_median_dn": float(np.median(print_std)),
            "print_std_p99_dn": float(np.percentile(print_std, 99)),
            "render_s": float(np.mean(seconds))}, sigma  # fmt: skip


def main(out_dir: Path) -> str:
    t0 = time.perf_counter()
    measured = {(h, name): _measure(out_dir / "seed-noise-run", h, keys)
                for h in HEIGHTS_M for name, keys in VARIANTS.items()}  # fmt: skip
    rows = {k: row for k, (row, _) in measured.items()}
    shutil.rmtree(out_dir / "seed-noise-run", ignore_errors=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    first, former = list(VARIANTS)[:2]
    tiles = []
    for name in (former, first):  # the print at 3 m, 3 x up: where a seed changes the pixels
        tile = cv2.resize(measured[(HEIGHTS_M[0], name)][1], None, fx=3, fy=3,
                          interpolation=cv2.INTER_NEAREST)  # fmt: skip
        label = name.replace("`", "").split(" (")[0]  # the drawing's name, not its details
        cv2.putText(tile, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, 255, 1)
        tiles.append(tile)
    cv2.imwrite(str(out_dir / "seed_noise.png"), np.vstack(tiles))
    (out_dir / "seed_noise.json").write_text(
        json.dumps({f"{h} m, {n}": r for (h, n), r in rows.items()}, indent=2)
    )
    lines = [
        "## A render's own noise at the corners",
        f"One hover view a height in the default world, {SEEDS} Cycles seeds, no exposure time, "
        f"no sensor model ({time.perf_counter() - t0:.0f} s in all). Corners against the "
        "projected truth: what a seed moves them by (noise) and what every seed shares (bias); "
        "the pixels' standard deviation over the seeds on the print [DN]; `seed_noise.png`: "
        f"that σ on the print at {HEIGHTS_M[0]:g} m, {SIGMA_GAIN:g} grey levels a DN.",
        "",
        "| height | drawing | found | noise [px] | bias [px] | RMS [px] | print σ median | "
        "print σ p99 | render s/frame |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [f"| {h:g} m | {n} | {r['found']}/{SEEDS} | {r['noise_px']:.4f} | "
              f"{r['bias_px']:.4f} | {r['rms_px']:.4f} | {r['print_std_median_dn']:.2f} | "
              f"{r['print_std_p99_dn']:.2f} | {r['render_s']:.2f} |"
              for (h, n), r in rows.items()]  # fmt: skip
    return "\n".join(lines)
