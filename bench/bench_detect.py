"""Detection benchmark: bounded-time detector vs plain ``cv2.findChessboardCorners``; PnP methods.

Frame classes, all 1920 x 1080 grey:

- **board**: the board fully in view. Rendered frames of runs under ``runs/`` when there are
  1080p ones with ground truth, else synthetic (:mod:`pipeline.vision.synthetic`: exact
  projection, altitude 1.5-6 m, tilt up to 35°, any yaw, fractal/tiles/blank/noise grounds).
- **textured**: no board; synthetic fractal (asphalt-like) and tile grounds.
- **noise**: no board; uniform random noise per pixel.

Ours runs without a prior (whole-frame search, the worst case) and, on board frames, also with
the true pose as prior (the detect stage's usual case). The plain detector is run with its
default flags at full resolution followed by cornerSubPix; it is capped to a few textured and
noise frames because each can take seconds (about 25 s on 1080p noise). Both run
single-threaded, one after the other, in this process; wall and thread-CPU times are reported.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import cv2
import numpy as np

from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, intrinsics, project
from pipeline.config import Config, load_config
from pipeline.files.atomic import write_text_atomic
from pipeline.files.rundir import RunPaths, read_cam_index, read_groundtruth
from pipeline.geometry import (
    euler321_to_quat,
    quat_angle_rad,
    quat_to_rotmat,
    rotmat_to_quat,
    transform,
)
from pipeline.vision import synthetic as syn
from pipeline.vision.detect import Prior, detect_board
from pipeline.vision.grid import canonical_chirality
from pipeline.vision.pnp import METHODS, solve_board_pose

W, H = 1920, 1080
N_BOARD, N_TEXTURED, N_NOISE = 60, 60, 30
PLAIN_TEXTURED, PLAIN_NOISE = 4, 2
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)


@dataclasses.dataclass
class Frame:
    image: np.ndarray
    T_W_C: np.ndarray | None  # ground truth when the board is in the frame
    corners_px: np.ndarray | None


def rendered_runs(root: Path, max_depth: int = 1):
    """(paths, ground truth, camera timestamps, frame names) of every run ``max_depth`` or fewer
    folders under ``root`` (linked folders followed) whose camera index and ground truth read."""
    found = (root.glob("*/" * depth + "mav0/cam0/data.csv") for depth in range(1, max_depth + 1))
    for cam in sorted(c for depth in found for c in depth):
        paths = RunPaths(cam.parent.parent.parent)
        try:
            gt = read_groundtruth(paths)
            cam_t, names = read_cam_index(paths.cam)
        except Exception:  # noqa: BLE001 - a malformed run is just not used here
            continue
        yield paths, gt, cam_t, names


def rendered_board_frames(
    cfg: Config, root: Path = Path("runs"), limit: int = N_BOARD
) -> list[Frame]:
    """1080p rendered frames with the whole board in view, from runs with ground truth."""
    K = intrinsics(cfg.camera, W, H).K
    out: list[Frame] = []
    for paths, gt, cam_t, names in rendered_runs(root):
        for t, n in zip(cam_t, names):
            f = paths.cam_frames / n
            k = int(np.searchsorted(gt.timestamps_ns, t))
            if not f.is_file() or k >= len(gt.timestamps_ns) or gt.timestamps_ns[k] != t:
                continue
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is None or img.shape != (H, W):
                break  # another resolution: skip the run
            T_W_C = transform(quat_to_rotmat(gt.q_WB[k]), gt.p_W[k]) @ T_B_C(cfg.camera)
            if syn.board_in_view(K, T_W_C, cfg.board, W, H, 2.0):
                out.append(Frame(img, T_W_C, project(K, T_W_C, board_corners_W(cfg.board))))
            if len(out) == limit:
                return out
    return out


def synthetic_frames(cfg: Config, rng: np.random.Generator) -> dict[str, list[Frame]]:
    K = intrinsics(cfg.camera, W, H).K
    views = syn.sample_views(
        K, cfg.board, W, H, N_BOARD, rng, distance_m=(1.5, 6.0), tilt_deg=(0.0, 35.0),
        roll_deg=180.0, target_jitter_m=0.6, margin_px=2.0,
    )  # fmt: skip
    grounds = ("fractal", "tiles", "blank", "noise")
    board = []
    for i, T in enumerate(views):
        f = syn.synthetic_frame(K, T, cfg.board, W, H, rng, ground=grounds[i % 4])
        board.append(Frame(f.image, T, f.corners_px))
    kinds = ("fractal", "tiles")
    textured = [
        Frame(syn.draw_frame(K, None, cfg.board, W, H, rng, ground=kinds[i % 2]), None, None)
        for i in range(N_TEXTURED)
    ]
    noise = [
        Frame(rng.integers(0, 256, (H, W), dtype=np.uint8), None, None) for _ in range(N_NOISE)
    ]
    return {"board": board, "textured": textured, "noise": noise}


def _corner_error(found: np.ndarray | None, truth: np.ndarray | None) -> float:
    if found is None or truth is None:
        return float("nan")
    return float(min(np.abs(found - truth).mean(), np.abs(found[::-1] - truth).mean()))


def run_ours(frames: list[Frame], cfg: Config, K: np.ndarray, with_prior: bool) -> dict[str, list]:
    corners_W = board_corners_W(cfg.board)
    res: dict[str, list] = {"wall_ms": [], "cpu_ms": [], "found": [], "reason": [], "err_px": []}
    for f in frames:
        prior = Prior(f.T_W_C, K) if with_prior and f.T_W_C is not None else None
        d = detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision, prior)
        res["wall_ms"].append(d.detect_ms)
        res["cpu_ms"].append(d.detect_cpu_ms)
        res["found"].append(d.found)
        res["reason"].append(d.reason)
        res["err_px"].append(_corner_error(d.corners_px, f.corners_px))
    return res


def run_plain(frames: list[Frame], pattern: tuple[int, int]) -> dict[str, list]:
    res: dict[str, list] = {"wall_ms": [], "cpu_ms": [], "found": [], "err_px": []}
    for f in frames:
        t0, c0 = time.perf_counter(), time.thread_time()
        ok, c = cv2.findChessboardCorners(f.image, pattern)
        if ok:
            c = cv2.cornerSubPix(f.image, c, (5, 5), (-1, -1), SUBPIX)
        res["wall_ms"].append((time.perf_counter() - t0) * 1e3)
        res["cpu_ms"].append((time.thread_time() - c0) * 1e3)
        res["found"].append(bool(ok))
        found = canonical_chirality(c.reshape(-1, 2), pattern) if ok else None
        res["err_px"].append(_corner_error(found, f.corners_px))
    return res


def summary(r: dict[str, list]) -> dict[str, float]:
    w, c = np.array(r["wall_ms"]), np.array(r["cpu_ms"])
    e = np.array(r["err_px"], dtype=float)
    return {
        "n": len(w), "found": int(np.sum(r["found"])), "rate": float(np.mean(r["found"])),
        "wall_p50_ms": float(np.percentile(w, 50)), "wall_p99_ms": float(np.percentile(w, 99)),
        "wall_max_ms": float(w.max()), "cpu_p50_ms": float(np.percentile(c, 50)),
        "cpu_p99_ms": float(np.percentile(c, 99)),
        "mean_corner_err_px": float(np.nanmean(e)) if np.any(np.isfinite(e)) else float("nan"),
    }  # fmt: skip


def pnp_comparison(cfg: Config, n: int = 300) -> dict[str, dict[str, float]]:
    """Accuracy of each PnP method on the same synthetic poses and noise (1080p, 1.5-5 m)."""
    K = intrinsics(cfg.camera, W, H).K
    corners_W = board_corners_W(cfg.board)
    T_BC = T_B_C(cfg.camera)
    rng = np.random.default_rng(7)
    poses, noise = [], []
    for _ in range(n):
        q = euler321_to_quat(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi))
        poses.append(
            transform(quat_to_rotmat(q), [*rng.uniform(-0.3, 0.3, 2), rng.uniform(1.5, 5.0)])
        )
        noise.append(rng.standard_normal((len(corners_W), 2)))
    out: dict[str, dict[str, float]] = {}
    for method in METHODS:
        row: dict[str, float] = {}
        for sigma in (0.0, 0.1, 0.5):
            e_p, e_q, times = [], [], []
            for T_W_B, z in zip(poses, noise):
                uv = project(K, T_W_B @ T_BC, corners_W) + sigma * z
                t0 = time.perf_counter()
                pose = solve_board_pose(
                    uv, corners_W, K, T_BC, method=method, prior_T_W_C=T_W_B @ T_BC
                )
                times.append((time.perf_counter() - t0) * 1e3)
                e_p.append(np.linalg.norm(pose.p_WB - T_W_B[:3, 3]))
                e_q.append(float(quat_angle_rad(pose.q_WB, rotmat_to_quat(T_W_B[:3, :3]))))
            key = f"{sigma:g}px"
            if sigma == 0.0:
                row["noise_free_max_pos_err_m"] = float(np.max(e_p))
                row["noise_free_max_att_err_rad"] = float(np.max(e_q))
                row["ms_per_solve"] = float(np.median(times))
            else:
                row[f"pos_rms_mm_{key}"] = float(1e3 * np.sqrt(np.mean(np.square(e_p))))
                row[f"att_rms_mrad_{key}"] = float(1e3 * np.sqrt(np.mean(np.square(e_q))))
        out[method] = row
    return out


def main(out_dir: Path) -> str:
    cfg = load_config()
    K = intrinsics(cfg.camera, W, H).K
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        rng = np.random.default_rng(0)
        frames = synthetic_frames(cfg, rng)
        rendered = rendered_board_frames(cfg)
        source = "synthetic"
        if len(rendered) >= 10:
            frames["board"], source = rendered, f"rendered ({len(rendered)} frames from runs/)"
        raw = {k: run_ours(v, cfg, K, with_prior=False) for k, v in frames.items()}
        ours = {k: summary(v) for k, v in raw.items()}
        ours["board (prior)"] = summary(run_ours(frames["board"], cfg, K, with_prior=True))
        # the same board frames through cornerSubPix alone: the edges refiner's baseline
        sub = dataclasses.replace(
            cfg, vision=dataclasses.replace(cfg.vision, corner_refiner="subpix")
        )
        subpix = {
            name: summary(run_ours(frames["board"], sub, K, with_prior=prior))
            for name, prior in (("board", False), ("board (prior)", True))
        }
        pattern = cfg.board.inner_corners
        plain_board = run_plain(frames["board"], pattern)
        plain_only = int(np.sum(np.array(plain_board["found"]) & ~np.array(raw["board"]["found"])))
        plain = {
            "board": summary(plain_board),
            "textured": summary(run_plain(frames["textured"][:PLAIN_TEXTURED], pattern)),
            "noise": summary(run_plain(frames["noise"][:PLAIN_NOISE], pattern)),
        }
        all_wall = np.concatenate([v["wall_ms"] for v in raw.values()])
        pnp = pnp_comparison(cfg)
    finally:
        cv2.setNumThreads(threads)
    result = {
        "board_frames": source, "ours": ours, "ours (subpix)": subpix, "plain": plain, "pnp": pnp,
        "corner_refiner": cfg.vision.corner_refiner,
        "ours_all_classes_wall_p99_ms": float(np.percentile(all_wall, 99)),
        "board_frames_found_by_plain_only": plain_only,
        "budget_ms": cfg.vision.budget_ms,
    }  # fmt: skip
    write_text_atomic(out_dir / "detect.json", json.dumps(result, indent=2) + "\n")
    return markdown(result)


def markdown(r: dict) -> str:
    lines = [
        "## Detection (1920 x 1080, single thread)",
        f"Board frames: {r['board_frames']}. Ours without prior unless noted; plain = "
        "`cv2.findChessboardCorners` (default flags) + `cornerSubPix` at full resolution.",
        "",
        "| detector | frames | n | found | wall p50 [ms] | wall p99 [ms] | CPU p99 [ms] "
        "| corner err [px] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for who in ("ours", "ours (subpix)", "plain"):
        for cls, s in r[who].items():
            lines.append(
                f"| {who} | {cls} | {s['n']} | {s['found']} ({100 * s['rate']:.0f}%) | "
                f"{s['wall_p50_ms']:.1f} | {s['wall_p99_ms']:.1f} | {s['cpu_p99_ms']:.1f} | "
                f"{s['mean_corner_err_px']:.3f} |"
            )
    lines += [
        "",
        f"Ours, every class together: wall p99 {r['ours_all_classes_wall_p99_ms']:.1f} ms "
        f"(target ≤ 15 ms; budget {r['budget_ms']:g} ms of work, detect.WORK_MS). Board "
        "frames found by plain but "
        f"missed by ours: {r['board_frames_found_by_plain_only']}.",
        "",
        f"The corner refiner (`{r['corner_refiner']}`) against cornerSubPix alone on the same "
        "board frames, this run: CPU p50 "
        + ", ".join(
            f"{cls} × {r['ours'][cls]['cpu_p50_ms'] / r['ours (subpix)'][cls]['cpu_p50_ms']:.2f}"
            for cls in r["ours (subpix)"]
        )
        + ".",
        "",
        "## PnP methods (1080p, 35 corners, 1.5-5 m, same poses and noise for each)",
        "| method | noise-free max pos err [m] | 0.1 px: pos RMS [mm] | att RMS [mrad] | "
        "0.5 px: pos RMS [mm] | att RMS [mrad] | ms/solve |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in r["pnp"].items():
        lines.append(
            f"| {m} | {s['noise_free_max_pos_err_m']:.1e} | {s['pos_rms_mm_0.1px']:.2f} | "
            f"{s['att_rms_mrad_0.1px']:.3f} | {s['pos_rms_mm_0.5px']:.2f} | "
            f"{s['att_rms_mrad_0.5px']:.3f} | {s['ms_per_solve']:.2f} |"
        )
    return "\n".join(lines)
