"""The detector's work model: the rates of ``pipeline.vision.detect.WORK_MS``, fitted.

The budget counts work (pixels read and filtered, candidates, cluster members, pixels smoothed,
corners refined), not a clock, so that which stages run does not depend on the machine's load.
This benchmark times every detection of a set of frames (the least thread-CPU time of
``REPEATS`` runs, cv2 on one thread), fits the rates by non-negative least squares of that time
on the work each detection counted, and reports the fit against the rates in use: the model's
error per frame class. Frames: the detection benchmark's
synthetic 1080p classes (board, textured ground, noise), the same frames at 640 × 360, and,
when ``runs/`` holds rendered runs, their frames with and without the true pose as prior.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import nnls

from bench.bench_detect import Frame, rendered_runs, synthetic_frames
from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, intrinsics
from pipeline.config import Config, load_config
from pipeline.files.atomic import write_text_atomic
from pipeline.geometry import quat_to_rotmat, transform
from pipeline.vision import detect as D

REPEATS = 3
PER_RUN = 12  # rendered frames taken from each run, spread over it


def rendered_frames(cfg: Config, root: Path = Path("runs")) -> dict[tuple[int, int], list[Frame]]:
    """Up to :data:`PER_RUN` frames of every rendered run under ``root`` (any resolution, the
    board in view or not), by (width, height), each with its true camera pose."""
    out: dict[tuple[int, int], list[Frame]] = {}
    for paths, gt, cam_t, names in rendered_runs(root, max_depth=5):
        for i in np.unique(np.linspace(0, len(names) - 1, PER_RUN).astype(int)):
            f, k = paths.cam_frames / names[i], int(np.searchsorted(gt.timestamps_ns, cam_t[i]))
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) if f.is_file() else None
            if img is None or k >= len(gt.timestamps_ns) or gt.timestamps_ns[k] != cam_t[i]:
                continue
            T_W_C = transform(quat_to_rotmat(gt.q_WB[k]), gt.p_W[k]) @ T_B_C(cfg.camera)
            out.setdefault((img.shape[1], img.shape[0]), []).append(Frame(img, T_W_C, None))
    return out


def _small(frames: list[Frame], scale: float) -> list[Frame]:
    out = []
    for f in frames:
        h, w = f.image.shape[:2]
        img = cv2.resize(f.image, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_AREA)
        out.append(Frame(img, f.T_W_C, None if f.corners_px is None else f.corners_px * scale))
    return out


def measure(frames: list[Frame], cfg, K: np.ndarray | None) -> list[tuple[dict, float]]:
    """(work units, least thread-CPU ms of ``REPEATS``) of each frame's detection, with the true
    pose as prior when ``K`` is given."""
    corners_W = board_corners_W(cfg.board)
    rows = []
    for f in frames:
        prior = D.Prior(f.T_W_C, K) if K is not None and f.T_W_C is not None else None
        runs = [D.detect_board(f.image, cfg.board.inner_corners, corners_W, cfg.vision, prior)
                for _ in range(REPEATS)]  # fmt: skip
        rows.append((runs[0].work, min(d.detect_cpu_ms for d in runs)))
    return rows


def fit(rows: list[tuple[dict, float]]) -> dict[str, float]:
    """Non-negative least-squares rates of :data:`WORK_MS`'s units, weighted by 1 / time (a
    relative fit: the budget's decisions are made on a few ms, not on the slowest frames)."""
    keys = list(D.WORK_MS)
    A = np.array([[w[k] for k in keys] for w, _ in rows])
    y = np.array([t for _, t in rows])
    wt = 1.0 / np.maximum(y, 0.2)
    rates, _ = nnls(A * wt[:, None], y * wt)
    return dict(zip(keys, (float(r) for r in rates), strict=True))


def modelled(rows: list[tuple[dict, float]], rates: dict[str, float]) -> np.ndarray:
    return np.array([sum(rates[k] * v for k, v in w.items()) for w, _ in rows])


def main(out_dir: Path) -> str:
    cfg = load_config()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        rng = np.random.default_rng(0)
        big = synthetic_frames(cfg, rng)
        classes: dict[str, list[tuple[dict, float]]] = {}
        for scale, (w, h) in ((1.0, (1920, 1080)), (1 / 3, (640, 360))):
            K = intrinsics(cfg.camera, w, h).K
            for name, frames in big.items():
                fr = frames if scale == 1.0 else _small(frames, scale)
                classes[f"{name} {w}p"] = measure(fr, cfg, None)
                if name == "board":
                    classes[f"board {w}p, prior"] = measure(fr, cfg, K)
        for (w, h), frames in rendered_frames(cfg).items():
            K = intrinsics(cfg.camera, w, h).K
            classes[f"rendered {w}p"] = measure(frames, cfg, None)
            classes[f"rendered {w}p, prior"] = measure(frames, cfg, K)
    finally:
        cv2.setNumThreads(threads)
    rows = [r for v in classes.values() for r in v]
    rates = fit(rows)
    per_class = {}
    for name, v in classes.items():
        t = np.array([c for _, c in v])
        err = {which: modelled(v, r) / np.maximum(t, 1e-3) - 1.0
               for which, r in (("fitted", rates), ("in use", D.WORK_MS))}  # fmt: skip
        per_class[name] = {
            "frames": len(v), "cpu_ms_median": float(np.median(t)), "cpu_ms_max": float(t.max()),
            **{f"{w}_error_median": float(np.median(e)) for w, e in err.items()},
            **{f"{w}_error_p90_abs": float(np.percentile(np.abs(e), 90)) for w, e in err.items()},
        }  # fmt: skip
    result = {"rates_fitted": rates, "rates_in_use": dict(D.WORK_MS), "repeats": REPEATS,
              "budget_ms": cfg.vision.budget_ms, "classes": per_class}  # fmt: skip
    write_text_atomic(out_dir / "detect_work.json", json.dumps(result, indent=2) + "\n")
    return markdown(result)


def markdown(r: dict) -> str:
    lines = [
        "## The detector's work model (the budget's units)",
        "",
        f"Rates fitted (thread-CPU ms per unit, least of {r['repeats']} runs, cv2 on one "
        "thread), against the rates in use:",
        "",
        "| unit | fitted | in use |",
        "|---|---|---|",
    ]
    for k, v in r["rates_fitted"].items():
        lines.append(f"| {k} | {v:.4g} | {r['rates_in_use'][k]:.4g} |")
    lines += ["", "| frames | n | CPU median [ms] | CPU max [ms] | model error, median "
              "(p90 of abs): fitted | in use |", "|---|---|---|---|---|---|"]  # fmt: skip
    lines += [
        f"| {name} | {c['frames']} | {c['cpu_ms_median']:.2f} | {c['cpu_ms_max']:.2f} | "
        + " | ".join(f"{c[w + '_error_median']:+.0%} ({c[w + '_error_p90_abs']:.0%})"
                     for w in ("fitted", "in use")) + " |"
        for name, c in r["classes"].items()
    ]  # fmt: skip
    return "\n".join(lines)
