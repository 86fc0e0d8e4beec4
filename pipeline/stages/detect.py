"""The ``detect`` stage: every ``cam0`` frame → board detection → PnP → ``vision/poses.csv``.

``python -m pipeline detect --run DIR [--config FILE] [--calibration FILE] [--calib-cache DIR]``

- **Config**: the run's stored config, overlaid by ``--config FILE`` (the one rule,
  :func:`pipeline.files.runconfig.resolve_config`); its ``vision`` section holds the detection
  settings. ``evaluate --vision frames`` runs this same function with the same inputs.
- **Intrinsics**: from ``--calibration`` (the calibrate stage's ``calibration.yaml``), else a
  cached calibration of this camera at the frames' resolution
  (:func:`pipeline.files.calibration_file.cached_calibration`), else ``cam0/sensor.yaml`` (the
  renderer's exact K), else the exact K of the run's camera. The choice is logged and returned.
- **Prior** for the search region: the pose of the previous successful detection, held
  constant, for ``vision.prior_max_age_s``; older or none ⇒ whole-frame search. The stage is
  offline and uses no estimator output, so its result does not depend on which estimator runs.
- **Timing**: ``detect_ms`` is the wall time of :func:`detect_board` (after the PNG is
  decoded), ``pnp_ms`` that of :func:`solve_board_pose`; OpenCV runs single-threaded here.
- **Bad frames** never stop the stage: a missing file ⇒ ``missing_frame``, an undecodable one or
  one of another resolution ⇒ ``corrupt_frame``. A run whose frames were never rendered
  (no image at all) still gets a complete ``poses.csv`` with every row ``missing_frame``, and
  the result says that vision was skipped, so estimators run MEMS-only.
- A run without ``mav0/cam0/data.csv`` is a user error (one line, exit code 2).

Beside ``poses.csv`` the stage writes ``vision/intrinsics.yaml`` (the K it used, its source and
the covariance of its error: the calibration's, zero for an exact K; the ekf considers it) and
``vision/corners.csv``: the detected inner corners [px]
of each found frame (``board.squares_x - 1`` × ``board.squares_y - 1`` of them), in
:func:`pipeline.board.board_corners_W` order (:mod:`pipeline.files.visionfiles`).
"""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, intrinsics, project
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.files.calibration_file import DEFAULT_CACHE, cached_calibration, read_calibration
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, read_cam_index
from pipeline.files.visionfiles import (
    PoseRow,
    corners_path,
    intrinsics_path,
    poses_path,
    write_corners,
    write_intrinsics,
    write_poses,
)
from pipeline.geometry import FloatArray
from pipeline.vision.detect import Prior, detect_board
from pipeline.vision.pnp import solve_board_pose

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DetectResult:
    """Summary of one detect run."""

    poses_csv: Path
    n_frames: int  # rows of cam0/data.csv
    n_images: int  # frames with an image file
    n_found: int
    intrinsics_source: str  # calibration file, cam0/sensor.yaml, or config
    detect_ms_p50: float
    detect_ms_p99: float

    @property
    def skipped(self) -> bool:
        """True when the run has no rendered frame at all (vision skipped)."""
        return self.n_images == 0


def _sensor_yaml_K(paths: RunPaths) -> tuple[FloatArray, tuple[int, int]] | None:
    if not paths.cam_sensor.is_file():
        return None
    try:
        data = yaml.safe_load(paths.cam_sensor.read_text())
        fx, fy, cx, cy = (float(v) for v in data["intrinsics"])
        w, h = (int(v) for v in data["resolution"])
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        raise InputError(f"{paths.cam_sensor}: malformed camera description") from None
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), (w, h)


def _first_image_size(files: list[Path]) -> tuple[int, int] | None:
    for f in files:
        if f.is_file():
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is not None:
                return img.shape[1], img.shape[0]
    return None


def _intrinsics(
    paths: RunPaths, cfg: Config, size: tuple[int, int] | None, calibration: Path | None,
    cache_dir: Path,
) -> tuple[FloatArray | None, FloatArray | None, str, FloatArray]:  # fmt: skip
    """(K, distortion, source, the covariance (4, 4) [px²] of K's error) by the rule of the
    module docstring."""
    exact = np.zeros((4, 4))
    if calibration is None and size is not None:
        calibration = cached_calibration(cfg, size, cache_dir)
    if calibration is not None:
        cal = read_calibration(calibration, cfg.vision.calibration.distortion)
        if size is not None and size != (cal.width_px, cal.height_px):
            raise InputError(
                f"{calibration}: calibrated at {cal.width_px}x{cal.height_px}, "
                f"frames are {size[0]}x{size[1]}"
            )
        return cal.K, cal.dist, str(calibration), cal.K_cov_px2
    if size is None:
        return None, None, "none (no frames)", exact
    from_sensor = _sensor_yaml_K(paths)
    if from_sensor is not None and from_sensor[1] == size:
        return from_sensor[0], None, str(paths.cam_sensor), exact
    return intrinsics(cfg.camera, *size).K, None, "config (exact K)", exact


def detect_run(
    run_dir: Path,
    cfg: Config | None = None,
    calibration: Path | None = None,
    *,
    cache_dir: Path = DEFAULT_CACHE,
    progress: bool = True,
) -> DetectResult:
    """Detect the board in every frame of ``run_dir`` and write ``vision/poses.csv``.

    Parameters
    ----------
    run_dir : Path
        Run directory with ``config.yaml`` and ``mav0/cam0/data.csv`` (frames in
        ``mav0/cam0/data/``).
    cfg : Config, optional
        The resolved config (default: the run's own, :func:`resolve_config`); its ``vision``
        section holds the detection settings, its ``board`` and ``camera`` the geometry.
    calibration : Path, optional
        ``calibration.yaml`` whose fitted K (and distortion) to use (default: the cached one).

    Raises
    ------
    InputError
        No ``cam0/data.csv`` or ``config.yaml``, a malformed index, or a calibration for another
        resolution than the frames'.
    """
    paths = RunPaths(Path(run_dir))
    if cfg is None:
        cfg = resolve_config(run_dir=paths.root).cfg
    if not paths.cam.is_file():
        raise InputError(f"{paths.root}: no mav0/cam0/data.csv: not a run with camera frames")
    cam_t, names = read_cam_index(paths.cam)
    files = [paths.cam_frames / n for n in names]
    size = _first_image_size(files)
    K, dist, source, k_cov = _intrinsics(paths, cfg, size, calibration, cache_dir)
    log.info("%s: intrinsics from %s", paths.root, source)
    tracker = None if K is None else BoardTracker(cfg, K, dist)
    rows: list[PoseRow] = []
    corners: dict[int, FloatArray] = {}
    n_images = 0
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for t, f in tqdm(
            list(zip(cam_t, files)), desc="detect", unit="frame", disable=not progress
        ):
            t = int(t)
            if not f.is_file():
                rows.append(PoseRow(t, False, "missing_frame"))
                continue
            n_images += 1
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            shape = None if img is None else (img.shape[1], img.shape[0])
            if shape is None or shape != size or tracker is None:
                rows.append(PoseRow(t, False, "corrupt_frame"))
                continue
            row, found = tracker(t, img)
            rows.append(row)
            if found is not None:
                corners[t] = found
    finally:
        cv2.setNumThreads(threads)

    out = poses_path(paths)
    write_poses(out, rows)
    write_corners(corners_path(paths), len(board_corners_W(cfg.board)), corners)
    if K is not None:
        write_intrinsics(intrinsics_path(paths), K, source, k_cov)
    times = np.array([r.detect_ms for r in rows if np.isfinite(r.detect_ms)])
    n_found = sum(r.found for r in rows)
    if n_images == 0:
        log.warning("%s: no rendered frames: vision skipped (every row missing_frame)", paths.root)
    return DetectResult(
        out, len(rows), n_images, n_found, source,
        float(np.percentile(times, 50)) if len(times) else float("nan"),
        float(np.percentile(times, 99)) if len(times) else float("nan"),
    )  # fmt: skip


class BoardTracker:
    """Board detection and PnP on a camera's frames in timestamp order: the detect stage's
    per-frame step, and the closed loop's (:mod:`pipeline.stages.fly`), so both give the same
    pose of the same image.

    The search is seeded by the pose of the last success younger than
    ``vision.prior_max_age_s`` (module docstring); OpenCV's thread count is the caller's.
    """

    def __init__(self, cfg: Config, K: FloatArray, dist: FloatArray | None) -> None:
        self.vision, self.K, self.dist = cfg.vision, K, dist
        self.corners_W = board_corners_W(cfg.board)
        self.pattern = cfg.board.inner_corners
        self.T_BC = T_B_C(cfg.camera)
        self.last: tuple[int, FloatArray] | None = None  # (timestamp, T_W_C) of the last success

    def __call__(self, t: int, img: np.ndarray) -> tuple[PoseRow, FloatArray | None]:
        """Frame ``t`` [ns] (a grayscale image of the calibrated size): its row of
        ``poses.csv`` and, when found, its corners in board order [px]."""
        vision, K = self.vision, self.K
        prior = None
        if self.last is not None and (t - self.last[0]) * 1e-9 <= vision.prior_max_age_s:
            prior = Prior(self.last[1], K)
        det = detect_board(img, self.pattern, self.corners_W, vision, prior)
        if not det.found or det.corners_px is None:
            return PoseRow(t, False, det.reason, det.detect_ms), None
        t0 = time.perf_counter()
        pose = solve_board_pose(
            det.corners_px, self.corners_W, K, self.T_BC, dist=self.dist,
            method=vision.pnp_method, prior_T_W_C=None if prior is None else prior.T_W_C,
            ambiguity_ratio=vision.ambiguity_ratio, outlier_min_px=vision.outlier_min_px,
            outlier_ratio=vision.outlier_ratio,
        )  # fmt: skip
        pnp_ms = (time.perf_counter() - t0) * 1e3
        n = len(det.corners_px) if pose.inliers is None else int(pose.inliers.sum())
        if not pose.reproj_rms_px <= vision.reproj_max_px:
            return PoseRow(t, False, "reproj", det.detect_ms, pnp_ms, n, pose.reproj_rms_px), None
        p, q = pose.p_WB, pose.q_WB
        row = PoseRow(t, True, "ok", det.detect_ms, pnp_ms, n, pose.reproj_rms_px,
                      (p[0], p[1], p[2]), (q[0], q[1], q[2], q[3]))  # fmt: skip
        self.last = (t, pose.T_W_C)
        return row, _board_order(det.corners_px, pose.T_W_C, self.corners_W, K)


def _board_order(
    corners_px: FloatArray, T_W_C: FloatArray, corners_W: FloatArray, K: FloatArray
) -> FloatArray:
    """Corners reordered to ``corners_W`` order (undo the 180° ambiguity the pose resolved)."""
    uv = project(K, T_W_C, corners_W)
    direct = np.nanmean(np.linalg.norm(uv - corners_px, axis=1))
    flipped = np.nanmean(np.linalg.norm(uv - corners_px[::-1], axis=1))
    return corners_px if direct <= flipped else corners_px[::-1]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory with rendered frames")
    p.add_argument("--config", type=Path, help="YAML overlaying the run's config (vision: ...)")
    p.add_argument(
        "--calibration", type=Path, help="calibration.yaml to use (default: the cached one)"
    )
    p.add_argument("--calib-cache", type=Path, default=DEFAULT_CACHE, help="calibration cache")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    cfg = resolve_config(run_dir=args.run, config_file=args.config).cfg
    res = detect_run(args.run, cfg, args.calibration, cache_dir=args.calib_cache,
                     progress=not args.no_progress)  # fmt: skip
    if res.skipped:
        print(f"{res.poses_csv}: the run has no rendered frames: vision skipped, "
              f"all {res.n_frames} rows written as missing_frame (render it first)")  # fmt: skip
        return 0
    print(f"{res.poses_csv}: board found in {res.n_found}/{res.n_frames} frames "
          f"({res.n_images} images); detection p50 {res.detect_ms_p50:.1f} ms, "
          f"p99 {res.detect_ms_p99:.1f} ms; intrinsics from {res.intrinsics_source}")  # fmt: skip
    return 0
