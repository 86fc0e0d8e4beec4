"""The ``calibrate`` stage (paper §4): render views of the board, estimate K, compare with truth.

``python -m pipeline calibrate [--run DIR] [--config FILE] [--preset NAME] [--synthetic]
[--cache DIR] [--out FILE] [--force]``

1. **Views**: ``vision.calibration.n_images`` (70, as the paper) camera poses looking at the
   board, drawn by :func:`pipeline.vision.calibration.calibration_views` from the seeded
   distribution of :class:`pipeline.config.CalibrationConfig` (the paper moves the board; moving
   the camera is the same relative geometry). Every inner corner is in view.
2. **Images**: the views are written as a run directory (``config.yaml``; the ground truth holds
   the BODY poses, constant over each frame's neighbouring steps so motion blur sees a still
   camera; ``cam0/data.csv``) and rendered by the Blender renderer
   (:func:`pipeline.stages.common.launch_renderer`). ``--synthetic`` draws them exactly instead
   (:mod:`pipeline.vision.synthetic`, no Blender). The directory is ``<cache>/<key>/``
   (:func:`pipeline.files.calibration_file.calibration_key`), so every run with the same
   camera and preset reuses it.
3. **Fit**: :func:`pipeline.vision.calibration.calibrate_images`: ``cv2.calibrateCamera`` with
   distortion fixed to zero as the paper and, as a check, with free distortion.
4. **Output**: ``calibration.yaml`` (atomic) with the fitted K and distortion, the RMS, the true
   K and the errors (fx, fy in %, cx, cy in px), the number of images used, and the fit's
   inputs beyond the images (:func:`pipeline.files.calibration_file.fit_inputs_key`: the
   vision settings and the detector's code). A cached fit is reused only for the same inputs;
   for other ones it is made again from the cached views (nothing is rendered again).

Config: default.yaml < ``--run``'s stored config < ``--config FILE`` (the one rule,
:func:`pipeline.files.runconfig.resolve_config`).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline import seeds
from pipeline.camera import T_B_C_mounted, intrinsics
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.files import rundir
from pipeline.files.atomic import write_yaml_atomic
from pipeline.files.calibration_file import (
    DEFAULT_CACHE,
    calibration_key,
    fit_inputs_key,
    fitted_with,
)
from pipeline.files.runconfig import RunBlock, resolve_config, write_run_config
from pipeline.geometry import FloatArray, rotmat_to_quat, transform_inv
from pipeline.imaging import distort_image
from pipeline.stages.common import launch_renderer
from pipeline.stages.develop import develop_run
from pipeline.vision.calibration import CalibrationResult, Fit, calibrate_images, calibration_views
from pipeline.vision.synthetic import draw_frame

log = logging.getLogger(__name__)


def write_calibration_run(cfg: Config, preset_name: str, run_dir: Path) -> list[FloatArray]:
    """Write the views as a renderable run directory; returns their ``T_W_C``.

    The target is the board's pattern on a rigid, flat print (a calibration is made with a
    rigid target, not the sheet lying on the ground: its curl is not the camera's). The views
    are cam0's alone and carry no ground-truth passes: the rig's cameras share its lens, and
    the passes are not what a calibration needs."""
    board = dataclasses.replace(cfg.board, curl_m=0.0, sag_m=0.0, waviness_m=0.0)
    camera = dataclasses.replace(cfg.camera, stereo_baseline_m=0.0, forward_camera=False)
    presets = {name: dataclasses.replace(p, segmentation=False, normals=False, flow=False)
               for name, p in cfg.render.presets.items()}  # fmt: skip
    render = dataclasses.replace(cfg.render, presets=presets)
    cfg = dataclasses.replace(cfg, board=board, camera=camera, render=render)
    preset = cfg.preset(preset_name)
    views = calibration_views(cfg, preset.width_px, preset.height_px)
    paths = rundir.RunPaths(run_dir)
    N = cfg.sim.camera_every_n_steps
    n_steps = len(views) * N
    t_ns = np.arange(n_steps, dtype=np.int64) * cfg.sim.dt_ns
    T_C_B = transform_inv(T_B_C_mounted(cfg.camera))  # the renderer's camera sees the views
    gt = np.zeros((n_steps, len(rundir.GROUNDTRUTH_HEADER) - 1))
    for k in range(n_steps):
        # Frame f is at step f * N; steps within N/2 of it keep its pose (no motion blur).
        T_W_B = views[min((k + N // 2) // N, len(views) - 1)] @ T_C_B
        gt[k, 0:3] = T_W_B[:3, 3]
        gt[k, 3:7] = rotmat_to_quat(T_W_B[:3, :3])
    rundir.write_csv_atomic(paths.groundtruth, rundir.GROUNDTRUTH_HEADER, t_ns, gt)
    rundir.write_cam_index(paths.cam, t_ns[::N])
    seed = cfg.vision.calibration.seed
    block = RunBlock("calibration", float(n_steps * cfg.sim.dt_s), seed, n_steps, len(views),
                     seeds.cycles_seed(seed))  # fmt: skip
    write_run_config(paths, block, cfg)
    return views


def result_to_yaml(
    res: CalibrationResult, key: str, preset: str, source: str, fit_inputs: str
) -> dict[str, Any]:
    """Plain-data form of ``res`` for ``calibration.yaml``."""

    def fit(f: Fit) -> dict[str, Any]:
        return {
            "K": f.K.tolist(), "dist": f.dist.tolist(), "rms_px": f.rms_px,
            "K_std_px": list(f.K_std_px), "K_cov_px2": f.K_cov_px2.tolist(),
            "errors": f.errors(res.K_true),
        }  # fmt: skip

    return {
        "comment": "K in OpenCV pixel convention (centre of the top-left pixel is (0, 0)); "
        "fit: distortion fixed to zero (paper); free_distortion: k1 k2 p1 p2 k3 estimated; "
        "K_std_px: OpenCV's sigma of fx, fy, cx, cy (the corners' noise alone); K_cov_px2: "
        "their covariance [px^2] with the target's own error (vision.calibration.target_std_m); "
        "errors: fit minus truth, fx/fy in %, cx/cy in px",
        "key": key,
        "fit_inputs": fit_inputs,
        "preset": preset,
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
    preset_name: str,
    *,
    cache_dir: Path = DEFAULT_CACHE,
    synthetic: bool = False,
    force: bool = False,
) -> tuple[Path, dict[str, Any]]:
    """Calibrate the configured camera at preset ``preset_name`` (cached): (yaml path, content).

    Raises
    ------
    UserError
        Unknown preset, too few usable views, a failed render (RenderFailed).
    """
    preset = cfg.preset(preset_name)
    key = calibration_key(cfg, preset_name, synthetic)
    run_dir = Path(cache_dir) / key
    out = run_dir / "calibration.yaml"
    if out.is_file() and not force:
        cached = rundir.read_record(out)
        if cached is None or "fit" not in cached:
            log.warning("%s: unreadable cached calibration, recomputing", out)
        elif fitted_with(cached, cfg):
            log.info("reusing %s", out)
            return out, cached
        else:
            log.info("%s: fitted with other vision settings or detector code: fitting again", out)
    paths = rundir.RunPaths(run_dir)
    views = write_calibration_run(cfg, preset_name, run_dir)
    cam_t, names = rundir.read_cam_index(paths.cam)
    W, H = preset.width_px, preset.height_px
    if synthetic:
        K = intrinsics(cfg.camera, W, H).K
        rng = np.random.default_rng(cfg.vision.calibration.seed)
        images = [draw_frame(K, T, cfg.board, W, H, rng) for T in views]
        dist = np.asarray(cfg.camera.distortion_k1_k2_p1_p2_k3, float)
        if np.any(dist):  # the lens, as the develop step applies it to rendered frames
            images = [distort_image(img, K, dist) for img in images]
        source = "synthetic (pipeline.vision.synthetic)"
    else:
        launch_renderer(run_dir, preset_name)
        if cfg.imaging.enabled:  # the sensor model (and lens) on the linear views
            develop_run(run_dir, progress=False)
        images = []
        for n in names:
            img = cv2.imread(str(paths.cam_frames / n), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise InputError(f"{paths.cam_frames / n}: calibration frame missing or unreadable")
            images.append(img)
        source = f"rendered ({preset_name})"
    res = calibrate_images(images, cfg)
    data = result_to_yaml(res, key, preset_name, source, fit_inputs_key(cfg))
    write_yaml_atomic(out, data)
    return out, data


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", type=Path, help="take camera, board and world from this run's config")
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (default: the config's render.preset)")  # fmt: skip
    p.add_argument("--config", type=Path, help="YAML overlaying configs/default.yaml")
    p.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="calibration cache")
    p.add_argument("--synthetic", action="store_true", help="draw the views instead of rendering")
    p.add_argument("--out", type=Path, help="also write calibration.yaml here")
    p.add_argument("--force", action="store_true", help="recompute even if cached")


def run_cli(args: argparse.Namespace) -> int:
    cfg = resolve_config(run_dir=args.run, config_file=args.config).cfg
    preset = args.preset or cfg.render.preset
    out, data = calibrate(
        cfg, preset, cache_dir=args.cache, synthetic=args.synthetic, force=args.force
    )
    if args.out is not None:
        write_yaml_atomic(args.out, data)
    e = data["fit"]["errors"]
    print(
        f"{args.out or out}: {data['n_used']}/{data['n_images']} views, "
        f"RMS {data['fit']['rms_px']:.3f} px; "
        f"fx {e['fx_pct']:+.3f}%, fy {e['fy_pct']:+.3f}%, cx {e['cx_px']:+.2f} px, "
        f"cy {e['cy_px']:+.2f} px vs truth"
    )
    return 0
