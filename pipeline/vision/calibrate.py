"""The ``calibrate`` stage (paper §4): render views of the board, estimate K, compare with truth.

``python -m pipeline calibrate [--run DIR] [--quality NAME] [--config FILE] [--synthetic]``

1. **Views**: ``vision.calibration.n_images`` (70, as the paper) camera poses looking at the
   board, drawn by :func:`pipeline.vision.synthetic.sample_views` from the seeded distribution
   of :class:`pipeline.config.CalibrationConfig` (the paper moves the board; moving the camera
   is the same relative geometry). Every inner corner is in view.
2. **Images**: the views are written as a run directory (``config.yaml`` as ``simulate`` writes
   it; ``state_groundtruth_estimate0`` holding the BODY poses, constant over each frame's
   neighbouring steps so motion blur sees a still camera; ``cam0/data.csv``) and rendered by
   ``python -m blender.render --run DIR --quality NAME`` in a subprocess. ``--synthetic`` draws
   them exactly instead (:mod:`pipeline.vision.synthetic`, no Blender). The directory is
   ``runs/calib/<key>/`` where ``key`` hashes camera, preset, board, world, the view
   distribution and the image source, so every run with the same camera and preset reuses it.
3. **Fit**: corners by :func:`pipeline.vision.detect.detect_board` (cornerSubPix at full
   resolution), then ``cv2.calibrateCamera`` with distortion fixed to zero as the paper
   (``CALIB_ZERO_TANGENT_DIST | CALIB_FIX_K1 | CALIB_FIX_K2 | CALIB_FIX_K3``) and, as a check,
   with free distortion (k1, k2, p1, p2, k3).
4. **Output**: ``calibration.yaml`` (atomic) with the fitted K and distortion, the RMS, the true
   K and the errors (fx, fy in %, cx, cy in px), the number of images used.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from pipeline import rundir
from pipeline.camera import T_B_C, board_corners_W, intrinsics
from pipeline.config import REPO_ROOT, Config, config_to_dict, load_config
from pipeline.configio import to_plain
from pipeline.errors import InputError, PipelineError, UserError
from pipeline.geometry import FloatArray, rotmat_to_quat, transform_inv
from pipeline.provenance import provenance
from pipeline.simulate import STREAMS, cycles_seed
from pipeline.vision.detect import detect_board
from pipeline.vision.synthetic import draw_frame, sample_views

log = logging.getLogger(__name__)

#: the paper's fit: distortion fixed to zero (a virtual camera has none)
ZERO_DISTORTION_FLAGS = (
    cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3
)
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)


class RenderFailed(PipelineError):
    """The renderer subprocess failed (an internal failure, exit code 1)."""


@dataclass(frozen=True)
class Fit:
    """One ``calibrateCamera`` result."""

    K: FloatArray  # (3, 3) [px]
    dist: FloatArray  # (5,) k1 k2 p1 p2 k3
    rms_px: float  # OpenCV's RMS reprojection error [px]

    def errors(self, K_true: FloatArray) -> dict[str, float]:
        """fx, fy errors [%] and cx, cy errors [px] against ``K_true``."""
        return {
            "fx_pct": float(100.0 * (self.K[0, 0] - K_true[0, 0]) / K_true[0, 0]),
            "fy_pct": float(100.0 * (self.K[1, 1] - K_true[1, 1]) / K_true[1, 1]),
            "cx_px": float(self.K[0, 2] - K_true[0, 2]),
            "cy_px": float(self.K[1, 2] - K_true[1, 2]),
        }


@dataclass(frozen=True)
class CalibrationResult:
    """Both fits and their bookkeeping."""

    fit: Fit  # distortion fixed to zero (paper)
    free: Fit  # free distortion (check)
    K_true: FloatArray
    width_px: int
    height_px: int
    n_images: int  # views given
    n_used: int  # views whose 35 corners were found


def calibration_views(cfg: Config, width_px: int, height_px: int) -> list[FloatArray]:
    """The seeded calibration camera poses ``T_W_C`` (4, 4) for this camera and resolution."""
    c = cfg.vision.calibration
    K = intrinsics(cfg.camera, width_px, height_px).K
    rng = np.random.default_rng(c.seed)
    return sample_views(
        K, cfg.board, width_px, height_px, c.n_images, rng,
        distance_m=c.distance_m, tilt_deg=c.tilt_deg, roll_deg=c.roll_deg,
        target_jitter_m=c.target_jitter_m, margin_px=c.margin_frac * width_px,
    )  # fmt: skip


def fit_intrinsics(
    corners_px: list[FloatArray], corners_W: FloatArray, size: tuple[int, int], flags: int
) -> Fit:
    """``cv2.calibrateCamera`` on per-view corners (each (N, 2) [px]) of the planar board."""
    obj = [np.asarray(corners_W, np.float32).reshape(-1, 1, 3)] * len(corners_px)
    img = [np.asarray(c, np.float32).reshape(-1, 1, 2) for c in corners_px]
    rms, K, dist, _, _ = cv2.calibrateCamera(
        obj, img, size, np.eye(3), np.zeros(5), flags=flags, criteria=_CRITERIA
    )
    return Fit(np.asarray(K, np.float64), np.asarray(dist, np.float64).ravel()[:5], float(rms))


def calibrate_images(images: list[np.ndarray], cfg: Config) -> CalibrationResult:
    """Detect the board in ``images`` (all of one resolution) and fit both calibrations.

    Raises
    ------
    InputError
        Fewer than 4 usable views, or images of different sizes.
    """
    if not images:
        raise InputError("no calibration images")
    H, W = images[0].shape[:2]
    corners_W = board_corners_W(cfg.board)
    pattern = cfg.board.inner_corners
    # Offline: a generous budget; the detector's cheap rejection still applies.
    vision = dataclasses.replace(cfg.vision, budget_ms=1e4)
    found = []
    for img in images:
        if img.shape[:2] != (H, W):
            raise InputError(f"calibration images differ in size: {img.shape[:2]} vs {(H, W)}")
        det = detect_board(img, pattern, corners_W, vision)
        if det.found and det.corners_px is not None:
            found.append(det.corners_px)
    if len(found) < 4:
        raise InputError(
            f"the board was found in only {len(found)} of {len(images)} calibration images"
        )
    fit = fit_intrinsics(found, corners_W, (W, H), ZERO_DISTORTION_FLAGS)
    free = fit_intrinsics(found, corners_W, (W, H), 0)
    K_true = intrinsics(cfg.camera, W, H).K
    return CalibrationResult(fit, free, K_true, W, H, len(images), len(found))


def calibration_key(cfg: Config, quality: str, synthetic: bool) -> str:
    """Hash of what the calibration images depend on (camera, preset, board, world, views and
    the script that builds the world from them, ``blender/scene.py``, read as bytes)."""
    scene_script = REPO_ROOT / "blender" / "scene.py"
    what = {
        "scene_script_sha256": hashlib.sha256(scene_script.read_bytes()).hexdigest(),
        "camera": to_plain(cfg.camera), "preset": to_plain(cfg.preset(quality)),
        "board": to_plain(cfg.board), "world": to_plain(cfg.world),
        "views": to_plain(cfg.vision.calibration), "source": "synthetic" if synthetic else "render",
    }  # fmt: skip
    return hashlib.sha256(yaml.safe_dump(what, sort_keys=True).encode()).hexdigest()[:16]


def write_calibration_run(cfg: Config, quality: str, run_dir: Path) -> list[FloatArray]:
    """Write the views as a renderable run directory; returns their ``T_W_C``."""
    preset = cfg.preset(quality)
    views = calibration_views(cfg, preset.width_px, preset.height_px)
    paths = rundir.RunPaths(run_dir)
    N = cfg.sim.camera_every_n_steps
    n_steps = len(views) * N
    t_ns = np.arange(n_steps, dtype=np.int64) * cfg.sim.dt_ns
    T_C_B = transform_inv(T_B_C(cfg.camera))
    gt = np.zeros((n_steps, len(rundir.GROUNDTRUTH_HEADER) - 1))
    for k in range(n_steps):
        # Frame f is at step f * N; steps within N/2 of it keep its pose (no motion blur).
        T_W_B = views[min((k + N // 2) // N, len(views) - 1)] @ T_C_B
        gt[k, 0:3] = T_W_B[:3, 3]
        gt[k, 3:7] = rotmat_to_quat(T_W_B[:3, :3])
    rundir.write_csv_atomic(paths.groundtruth, rundir.GROUNDTRUTH_HEADER, t_ns, gt)
    rundir.write_cam_index(paths.cam, t_ns[::N])
    rundir.write_yaml_atomic(
        paths.config,
        {
            "run": {
                "trajectory": "calibration", "duration_s": float(n_steps * cfg.sim.dt_s),
                "seed": cfg.vision.calibration.seed, "streams": list(STREAMS),
                "cycles_seed": cycles_seed(cfg.vision.calibration.seed), "n_steps": n_steps,
                "n_frames": len(views),
            },
            "provenance": provenance(),
            "config": config_to_dict(cfg),
        },
    )  # fmt: skip
    return views


def render_run(run_dir: Path, quality: str) -> None:
    """Render ``run_dir`` with the Blender renderer in a subprocess (resumable there).

    The renderer reports its own user errors (exit code 2) on the shared stderr.
    """
    cmd = [sys.executable, "-m", "blender.render", "--run", str(run_dir), "--quality", quality]
    log.info("rendering calibration views: %s", " ".join(cmd))
    proc = subprocess.run(cmd, cwd=REPO_ROOT)  # its progress bar and messages pass through
    if proc.returncode != 0:
        raise RenderFailed(
            f"rendering the calibration views in {run_dir} failed (exit {proc.returncode}; "
            "the renderer's message is above); rerunning resumes it"
        )


def result_to_yaml(res: CalibrationResult, key: str, quality: str, source: str) -> dict[str, Any]:
    """Plain-data form of ``res`` for ``calibration.yaml``."""

    def fit(f: Fit) -> dict[str, Any]:
        return {
            "K": f.K.tolist(), "dist": f.dist.tolist(), "rms_px": f.rms_px,
            "errors": f.errors(res.K_true),
        }  # fmt: skip

    return {
        "comment": "K in OpenCV pixel convention (centre of the top-left pixel is (0, 0)); "
        "fit: distortion fixed to zero (paper); free_distortion: k1 k2 p1 p2 k3 estimated; "
        "errors: fit minus truth, fx/fy in %, cx/cy in px",
        "key": key,
        "quality": quality,
        "source": source,
        "resolution": [res.width_px, res.height_px],
        "n_images": res.n_images,
        "n_used": res.n_used,
        "fit": fit(res.fit),
        "free_distortion": fit(res.free),
        "truth": {"K": res.K_true.tolist()},
    }


def calibrate(
    cfg: Config,
    quality: str,
    *,
    cache_dir: Path = Path("runs/calib"),
    synthetic: bool = False,
    force: bool = False,
) -> tuple[Path, dict[str, Any]]:
    """Calibrate the configured camera at preset ``quality`` (cached): (yaml path, content).

    Raises
    ------
    UserError
        Unknown preset, too few usable views; RenderFailed if the renderer fails.
    """
    preset = cfg.preset(quality)
    key = calibration_key(cfg, quality, synthetic)
    run_dir = Path(cache_dir) / key
    out = run_dir / "calibration.yaml"
    if out.is_file() and not force:
        log.info("reusing %s", out)
        return out, yaml.safe_load(out.read_text())
    paths = rundir.RunPaths(run_dir)
    views = write_calibration_run(cfg, quality, run_dir)
    cam_t, names = rundir.read_cam_index(paths.cam)
    W, H = preset.width_px, preset.height_px
    if synthetic:
        K = intrinsics(cfg.camera, W, H).K
        rng = np.random.default_rng(cfg.vision.calibration.seed)
        images = [draw_frame(K, T, cfg.board, W, H, rng) for T in views]
        source = "synthetic (pipeline.vision.synthetic)"
    else:
        render_run(run_dir, quality)
        images = []
        for n in names:
            img = cv2.imread(str(paths.cam_frames / n), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise InputError(f"{paths.cam_frames / n}: calibration frame missing or unreadable")
            images.append(img)
        source = f"rendered ({quality})"
    res = calibrate_images(images, cfg)
    data = result_to_yaml(res, key, quality, source)
    rundir.write_yaml_atomic(out, data)
    return out, data


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", type=Path, help="take camera, board and world from this run's config")
    p.add_argument("--quality", help="render preset (default: the config's render.quality)")
    p.add_argument("--config", type=Path, help="YAML overlaying configs/default.yaml")
    p.add_argument("--cache", type=Path, default=Path("runs/calib"), help="calibration cache")
    p.add_argument("--synthetic", action="store_true", help="draw the views instead of rendering")
    p.add_argument("--out", type=Path, help="also write calibration.yaml here")
    p.add_argument("--force", action="store_true", help="recompute even if cached")


def run_cli(args: argparse.Namespace) -> int:
    if args.run is not None:
        from pipeline.vision.stage import run_config

        cfg = run_config(rundir.RunPaths(args.run))
        if args.config is not None:
            raise UserError("give either --run or --config, not both")
    else:
        cfg = load_config(args.config)
    quality = args.quality or cfg.render.quality
    out, data = calibrate(
        cfg, quality, cache_dir=args.cache, synthetic=args.synthetic, force=args.force
    )
    if args.out is not None:
        rundir.write_yaml_atomic(args.out, data)
    e = data["fit"]["errors"]
    print(
        f"{args.out or out}: {data['n_used']}/{data['n_images']} views, "
        f"RMS {data['fit']['rms_px']:.3f} px; "
        f"fx {e['fx_pct']:+.3f}%, fy {e['fy_pct']:+.3f}%, cx {e['cx_px']:+.2f} px, "
        f"cy {e['cy_px']:+.2f} px vs truth"
    )
    return 0
