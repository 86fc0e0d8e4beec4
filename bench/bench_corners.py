"""The corner refiners: cornerSubPix alone (``subpix``) against the edges refiner (``edges``).

Both run in this process on the same frames, one after the other, single-threaded:

- **synthetic shadows**: 60 views 2-3.5 m away (640 x 360, the synthetic renderer's blur and
  noise) with a shadow's edge (the light down to 35 %, a 0.3-3 px ramp) through a random
  corner; the error of the corners within 10 px of the edge, and of every corner of the same
  frames without the shadow.
- **rendered**: the developed frames of
  ``make sweep CONFIG=configs/sweep-corner-refiner.yaml`` when its runs are under
  ``runs/sweeps/sweep-corner-refiner`` (the vehicle's shadow under a sun at 55-85°), detected
  without a prior, and whether plain ``cv2.findChessboardCorners`` (adaptive threshold) finds
  each (a board it finds must be found); the corner error against the truth projected through
  the true camera, and a figure of the corners cornerSubPix misses most (sun 85°).

Times are the detector's thread-CPU per frame (``detect_board``), as ratios of ``edges`` to
``subpix`` measured in this run.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import yaml

from pipeline.board import board_corners_true_W, board_corners_W
from pipeline.camera import intrinsics
from pipeline.config import Config, config_from_dict, load_config
from pipeline.files.atomic import write_bytes_atomic, write_text_atomic
from pipeline.files.renderplan import plan_render
from pipeline.files.rundir import RunPaths
from pipeline.vision import synthetic as syn
from pipeline.vision.corner_error import project_corners
from pipeline.vision.detect import detect_board

W, H = 640, 360
SWEEP = Path("runs/sweeps/sweep-corner-refiner")
REFINERS = ("subpix", "edges")


def _with(cfg: Config, refiner: str) -> Config:
    return dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, corner_refiner=refiner))


def _oriented(corners: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``corners`` in the order (or its 180° turn) that fits ``truth``."""
    return min(
        (corners, corners[::-1]), key=lambda c: float(np.linalg.norm(c - truth, axis=1).mean())
    )


def _matched(corners: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-corner error [px] in the detection's chirality that fits the truth."""
    return np.linalg.norm(_oriented(corners, truth) - truth, axis=1)


def synthetic_shadow_frames(cfg: Config, n: int = 60) -> list[tuple]:
    """(shadowed frame, clean frame, true corners, each corner's distance from the edge [px])."""
    rng = np.random.default_rng(1)
    K = intrinsics(cfg.camera, W, H).K
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    out = []
    for _ in range(n):
        p = [rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(2.0, 3.5)]
        target = [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0]
        T = syn.look_at_T_W_C(p, target, rng.uniform(0, 2 * np.pi))
        fr = syn.synthetic_frame(K, T, cfg.board, W, H, rng, blur_sigma_px=0.7, noise_std=0.01)
        a = rng.uniform(0, np.pi)
        n_edge = np.array([np.cos(a), np.sin(a)])
        through = fr.corners_px[rng.integers(len(fr.corners_px))] + rng.normal(0, 5, 2)
        d = (xx - through[0]) * n_edge[0] + (yy - through[1]) * n_edge[1]
        light = 0.35 + 0.65 / (1 + np.exp(np.clip(-d / rng.uniform(0.3, 3.0), -50, 50)))
        img = np.clip(fr.image * light, 0, 255).astype(np.uint8)
        out.append((img, fr.image, fr.corners_px, np.abs((fr.corners_px - through) @ n_edge)))
    return out


def _stats(errors: list[np.ndarray], cpu: list[float], found: int, n: int) -> dict:
    e = np.concatenate(errors) if errors else np.array([np.nan])
    return {"frames": n, "found": found, "corners": int(len(e)),
            "rms_px": float(np.sqrt(np.mean(e**2))), "p50_px": float(np.percentile(e, 50)),
            "p90_px": float(np.percentile(e, 90)), "p99_px": float(np.percentile(e, 99)),
            "cpu_p50_ms": float(np.median(cpu)) if cpu else float("nan")}  # fmt: skip


def run_synthetic(cfg: Config) -> dict[str, dict]:
    frames = synthetic_shadow_frames(cfg)
    X = board_corners_W(cfg.board)
    out = {}
    for ref in REFINERS:
        v = _with(cfg, ref).vision
        for kind in ("shadowed", "clean"):
            errs, cpu, found = [], [], 0
            for img, plain, truth, dist in frames:
                d = detect_board(
                    img if kind == "shadowed" else plain, cfg.board.inner_corners, X, v
                )
                cpu.append(d.detect_cpu_ms)
                if d.found and d.corners_px is not None:
                    found += 1
                    e = _matched(d.corners_px, truth)
                    errs.append(e[dist < 10] if kind == "shadowed" else e)
            out[f"{kind}, {ref}"] = _stats(errs, cpu, found, len(frames))
    return out


def run_rendered(cfg: Config, out_dir: Path) -> dict[str, dict]:
    """Every light of the sweep, both refiners, on its developed frames (the sweep's
    ``settings/`` runs of the ``edges`` rows: the ``subpix`` rows develop the same frames)."""
    out: dict[str, dict] = {}
    if not (SWEEP / "settings").is_dir():
        return out
    runs = []
    for run in (SWEEP / "settings").iterdir():
        if (run / "config.yaml").is_file():
            data = yaml.safe_load((run / "config.yaml").read_text())["config"]
            rcfg = config_from_dict(data, str(run))
            if rcfg.vision.corner_refiner == "edges":
                runs.append((rcfg, run))
    for rcfg, run in sorted(runs, key=lambda r: r[0].world.sun_elevation_deg):
        elevation = rcfg.world.sun_elevation_deg
        plan = plan_render(run, "fast")
        X, Xf = board_corners_true_W(rcfg.board), board_corners_W(rcfg.board)
        dist = np.asarray(rcfg.camera.distortion_k1_k2_p1_p2_k3, float)
        frames = []
        for f in plan.frames:
            img = cv2.imread(str(RunPaths(run).frame(f.timestamp_ns)), cv2.IMREAD_GRAYSCALE)
            if img is not None:
                frames.append((img, project_corners(plan.intrinsics.K, dist, f.T_W_C, X)))
        worst = []
        pattern = rcfg.board.inner_corners
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH
        plain = [bool(cv2.findChessboardCorners(img, pattern, flags=flags)[0]) for img, _ in frames]
        for ref in REFINERS:
            v = _with(rcfg, ref).vision
            errs, cpu, found, missed = [], [], 0, 0
            for k, (img, truth) in enumerate(frames):
                d = detect_board(img, pattern, Xf, v)
                cpu.append(d.detect_cpu_ms)
                missed += int(plain[k] and not d.found)
                if d.found and d.corners_px is not None:
                    found += 1
                    errs.append(_matched(d.corners_px, truth))
                    if elevation >= 85.0:
                        worst.append((ref, k, d.corners_px))
            row = _stats(errs, cpu, found, len(frames))
            row.update(plain_found=int(sum(plain)), plain_found_ours_missed=missed)
            out[f"sun {elevation:g}°, {ref}"] = row
        if elevation >= 85.0:
            _figure(frames, worst, out_dir / "corners-sun85.png")
    return out


def _figure(frames: list, found: list, path: Path, n_tiles: int = 6) -> None:
    """Crops of the corners cornerSubPix misses most: the truth (green), cornerSubPix (red),
    the edges refiner (blue), 12 x, one per frame."""
    by = {(ref, k): c for ref, k, c in found}
    cands = []
    for k, (img, truth) in enumerate(frames):
        if ("subpix", k) not in by or ("edges", k) not in by:
            continue
        a, b = (_oriented(by[ref, k], truth) for ref in ("subpix", "edges"))
        e = np.linalg.norm(a - truth, axis=1)
        j = int(np.argmax(e))
        cands.append((e[j], img, truth[j], a[j], b[j]))
    tiles = []
    for _, img, tr, a, b in sorted(cands, key=lambda c: -c[0])[:n_tiles]:
        h, z = 14, 12
        x, y = int(round(tr[0])), int(round(tr[1]))
        if not (h <= x < img.shape[1] - h and h <= y < img.shape[0] - h):
            continue
        crop = cv2.cvtColor(img[y - h : y + h + 1, x - h : x + h + 1], cv2.COLOR_GRAY2BGR)
        crop = cv2.resize(crop, None, fx=z, fy=z, interpolation=cv2.INTER_NEAREST)
        for p, col, r in ((tr, (0, 200, 0), 13), (a, (0, 0, 255), 6), (b, (255, 80, 0), 6)):
            centre = (int((p[0] - x + h + 0.5) * z), int((p[1] - y + h + 0.5) * z))
            cv2.circle(crop, centre, r, col, 3)
        label = (
            f"cornerSubPix {np.linalg.norm(a - tr):.2f} px, edges {np.linalg.norm(b - tr):.2f} px"
        )
        cv2.putText(crop, label, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 2)
        tiles.append(crop)
    if len(tiles) >= 3:
        rows = [np.hstack(tiles[i : i + 3]) for i in range(0, len(tiles) - len(tiles) % 3, 3)]
        ok, png = cv2.imencode(".png", np.vstack(rows))
        if ok:
            write_bytes_atomic(path, png.tobytes())


def main(out_dir: Path) -> str:
    cfg = load_config()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        result = {"synthetic": run_synthetic(cfg), "rendered": run_rendered(cfg, out_dir)}
    finally:
        cv2.setNumThreads(threads)
    write_text_atomic(out_dir / "corners.json", json.dumps(result, indent=2) + "\n")
    return markdown(result)


def markdown(r: dict) -> str:
    lines = ["## Corner refiners (640 x 360, single thread)", "",
             "| frames | refiner | found | corners | RMS [px] | p50 [px] | p90 [px] | p99 [px] "
             "| detect CPU p50 [ms] |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for group in ("synthetic", "rendered"):
        for name, s in r[group].items():
            what, ref = name.rsplit(", ", 1)
            lines.append(
                f"| {group}: {what} | {ref} | {s['found']}/{s['frames']} | {s['corners']} | "
                f"{s['rms_px']:.3f} | {s['p50_px']:.3f} | {s['p90_px']:.3f} | {s['p99_px']:.3f} | "
                f"{s['cpu_p50_ms']:.2f} |"
            )
    ratios = []
    for group in ("synthetic", "rendered"):
        for name, s in r[group].items():
            if name.endswith(", edges"):
                base = r[group][name.replace(", edges", ", subpix")]["cpu_p50_ms"]
                ratios.append(f"{name.rsplit(', ', 1)[0]} × {s['cpu_p50_ms'] / base:.2f}")
    lines += ["", "Detection CPU, edges against subpix in this run: " + ", ".join(ratios) + "."]
    plain = [
        f"{name.rsplit(', ', 1)[0]}: {s['plain_found']} found, "
        f"{s['plain_found_ours_missed']} of them missed by ours"
        for name, s in r["rendered"].items()
        if name.endswith("edges")
    ]
    if plain:
        lines += ["", "Plain `cv2.findChessboardCorners` (adaptive threshold) on the rendered "
                  "frames: " + "; ".join(plain) + "."]  # fmt: skip
    if r["rendered"]:
        lines += ["", "Crops of the corners cornerSubPix misses most at sun 85° (truth green, "
                  "cornerSubPix red, edges blue): `corners-sun85.png`."]  # fmt: skip
    return "\n".join(lines)
