"""The ``evaluate`` stage: vision poses, every estimator, scores, report and plots of one run.

``python -m pipeline evaluate --run DIR [--vision auto|frames|synthetic|none] [--config FILE]
[--calibration FILE] [--calib-cache DIR] [--no-plots]``

1. **Vision poses**, by the vision source ``--vision``: ``auto`` reads ``vision/poses.csv`` if
   present, else runs the detect stage on the run's frames, else — a run without frames —
   skips vision and says so; ``frames`` always reruns the detect stage
   (:func:`pipeline.stages.detect.detect_run`, with the same config and calibration as
   ``python -m pipeline detect``); ``synthetic`` makes poses from ground truth plus noise
   (``estimators.synthetic_vision``; written to ``vision/synthetic_poses.csv``, and the report
   says the numbers come from synthetic vision); ``none`` evaluates the MEMS/GPS methods only.
2. **Estimators** (:func:`pipeline.estimators.runner.run_estimators`): ``conventional`` (paper
   §2), ``hybrid`` (paper eqs. 17-18) and ``ekf`` when there are vision poses, ``gps_ekf``
   always; each writes ``estimates/<method>.tum``, and the ground truth is written beside them
   as ``estimates/groundtruth.tum`` for evo.
3. **Scores** into ``metrics.json`` (:mod:`pipeline.report.document`) and ``report.md`` (our
   tables beside the paper's Tables III-V, :mod:`pipeline.report.markdown`), plots into
   ``plots/`` (:mod:`pipeline.report.figures`).

Config: default.yaml < the run's stored ``config.yaml`` < ``--config FILE`` (the one rule,
:func:`pipeline.files.runconfig.resolve_config`), so an old run gets today's defaults for keys it
predates and keeps its own sensors and camera.

Apart from the detect stage's own output (``vision/poses.csv``, written when it runs), everything
is computed before anything is written; each file is written atomically, and the report is
written last, so an error leaves no half-written report.
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from pipeline import seeds
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.common import Estimate, GroundTruth
from pipeline.estimators.runner import (
    Evaluation,
    VisionPoseInput,
    ekf_vision_covariances,
    run_estimators,
    timing_table,
    vision_accuracy,
)
from pipeline.estimators.vision_input import synthesize_vision_poses, synthetic_intrinsics_std_px
from pipeline.files.atomic import write_text_atomic
from pipeline.files.calibration_file import DEFAULT_CACHE
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import (
    RunPaths,
    frame_size,
    frames_present,
    read_cam_index,
    read_groundtruth,
)
from pipeline.files.sensorlog import read_sensor_log
from pipeline.files.tum import write_tum
from pipeline.files.visionfiles import (
    intrinsics_path,
    poses_path,
    read_intrinsics_cov,
    read_poses,
    write_vision_poses,
)
from pipeline.geometry import FloatArray
from pipeline.report.document import metrics_document, to_json_text
from pipeline.report.figures import write_plots
from pipeline.report.markdown import render_report

log = logging.getLogger(__name__)

#: the vision sources (``--vision``, ``make ... VISION=``): the same values for every stage
VisionSource = Literal["auto", "frames", "synthetic", "none"]
VISION_SOURCES: tuple[str, ...] = ("auto", "frames", "synthetic", "none")


@dataclass(frozen=True)
class EvaluationResult:
    """What ``evaluate`` computed and where it wrote it."""

    run_dir: Path
    evaluation: Evaluation
    metrics_path: Path
    report_path: Path


def synthetic_poses_path(paths: RunPaths) -> Path:
    return paths.root / "vision" / "synthetic_poses.csv"


def load_vision(
    paths: RunPaths, cfg: Config, gt: GroundTruth, source: VisionSource, progress: bool,
    calibration: Path | None = None, cache_dir: Path = DEFAULT_CACHE,
) -> VisionPoseInput:  # fmt: skip
    """Vision poses for the run from vision source ``source`` (see the module docstring)."""
    if source == "none":
        return VisionPoseInput("none", None, "vision skipped (--vision none)")
    if source == "synthetic":
        frame_t, _ = read_cam_index(paths.cam)
        rng = seeds.rng(cfg.seed, "synthetic_vision")
        k_std = synthetic_intrinsics_std_px(cfg)
        dk = seeds.rng(cfg.seed, "calibration_error").standard_normal(4) * np.asarray(k_std)
        poses = synthesize_vision_poses(cfg, gt, frame_t, rng, dk)
        sv = cfg.estimators.synthetic_vision
        msg = (
            f"SYNTHETIC vision poses (ground truth + noise: {1e3 * sv.position_std_m:g} mm, "
            f"{1e3 * sv.attitude_std_rad:g} mrad per axis at {sv.reference_distance_m:g} m; "
            f"a calibration error of σ {', '.join(f'{v:.2g}' for v in k_std)} px), "
            "not detections on rendered frames"
        )
        return VisionPoseInput("synthetic", poses, msg, np.diag(np.square(k_std)))
    csv = poses_path(paths)
    if source == "frames" or not csv.is_file():
        if not frames_present(paths):
            if source == "frames":
                raise InputError(f"{paths.cam_frames}: no frames to run vision on")
            return VisionPoseInput(
                "none", None, "no rendered frames and no vision/poses.csv: vision skipped, "
                "MEMS/GPS methods only (render the run, or use --vision synthetic)",
            )  # fmt: skip
        from pipeline.stages.detect import detect_run

        res = detect_run(paths.root, cfg, calibration, cache_dir=cache_dir, progress=progress)
        msg = (
            "vision poses detected on the rendered frames now "
            f"(intrinsics: {res.intrinsics_source})"
        )
        return VisionPoseInput("poses.csv", read_poses(res.poses_csv), msg, _k_cov(paths))
    return VisionPoseInput(
        "poses.csv", read_poses(csv), f"vision poses from {csv.name}", _k_cov(paths)
    )


def _k_cov(paths: RunPaths) -> FloatArray:
    """The covariance (4, 4) [px²] of the error of the K the run's poses were solved with
    (zero when not recorded)."""
    cov = read_intrinsics_cov(intrinsics_path(paths))
    if cov is None:
        log.warning("%s: no vision/intrinsics.yaml: the ekf takes the K as exact", paths.root)
        return np.zeros((4, 4))
    return cov


def evaluate(
    run_dir: Path,
    *,
    vision: VisionSource = "auto",
    config_path: Path | None = None,
    progress: bool = True,
    plots: bool = True,
    calibration: Path | None = None,
    calib_cache: Path = DEFAULT_CACHE,
    name: str | None = None,
) -> EvaluationResult:
    """Evaluate one run directory; write estimates, ``metrics.json``, ``report.md``, ``plots/``.

    ``name``: the run's name in the report (default the directory's; a stage evaluating in a
    temporary directory gives the final one, so the report does not depend on it).

    Raises
    ------
    UserError
        Not a run directory, missing/corrupt/unsorted inputs, unwritable output. Nothing of the
        report is written then.
    """
    paths = RunPaths(Path(run_dir))
    resolved = resolve_config(run_dir=paths.root, config_file=config_path)
    cfg, run_info = resolved.cfg, resolved.run
    traj = str(run_info.get("trajectory", "unknown"))
    gt = read_groundtruth(paths)
    sensor_log = read_sensor_log(paths)
    vis = load_vision(paths, cfg, gt, vision, progress, calibration, calib_cache)
    notes: list[str] = []
    if vis.poses is not None and vis.poses.n_found == 0:
        notes.append(
            "the board was never found in any frame: hybrid equals conventional and ekf runs on "
            "IMU/GPS/magnetometer only"
        )
        log.warning("%s: the board was never found in any frame", paths.root)
    if vis.source == "none":
        log.warning("%s: %s", paths.root, vis.message)
    if cfg.estimators.ekf.initialisation == "truth":
        notes.append(
            "all estimators start from the true initial p, v, q (as the paper's integrators)"
        )
    else:
        notes.append(
            "cold start: every estimator starts from TRIAD and the first GPS fix (the ekf and "
            "the hybrid then take the first vision pose)"
        )
    size = frame_size(paths) if vis.source == "poses.csv" else None
    cov = ekf_vision_covariances(cfg, vis.poses, size, vis.intrinsics_cov_px2)
    methods = run_estimators(cfg, sensor_log, gt, vis.poses, size, cov)
    seed = run_info.get("seed")
    conf = cfg.estimators.evaluation.nees_confidence
    total = None if cov[0] is None else cov[0].total()
    accuracy = None if vis.poses is None else vision_accuracy(vis.poses, gt, total, conf)
    ev = Evaluation(
        name or paths.root.name, traj, None if seed is None else int(seed), vis, methods,
        timing_table(methods, vis.poses), tuple(notes), accuracy, cfg.conditions(),
    )  # fmt: skip
    # --- writing: estimates, synthetic poses, plots (one swap), metrics.json, report.md last
    est_dir = paths.root / "estimates"
    write_tum(est_dir / "groundtruth.tum", Estimate(gt.timestamps_ns, gt.p_W, gt.q_WB, gt.v_W))
    for method, r in methods.items():
        write_tum(est_dir / f"{method}.tum", r.estimate)
    if vis.source == "synthetic" and vis.poses is not None:
        write_vision_poses(synthetic_poses_path(paths), vis.poses)
    plot_files: list[str] = []
    if plots:
        plot_files = write_plots(paths, cfg, gt, ev)
    result = EvaluationResult(paths.root, ev, paths.root / "metrics.json", paths.root / "report.md")
    doc = metrics_document(ev)
    write_text_atomic(result.metrics_path, to_json_text(doc))
    write_text_atomic(result.report_path, render_report(ev, doc, plot_files))
    return result


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory to evaluate")
    p.add_argument(
        "--vision", choices=VISION_SOURCES, default="auto",
        help="vision source: auto (poses.csv, else detect on frames, else skip), frames (rerun "
        "detection), synthetic (ground truth + noise), none",
    )  # fmt: skip
    p.add_argument("--config", type=Path, help="YAML overlaying the run's config (e.g. EKF noise)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--calibration", type=Path, help="calibration.yaml for detection (default: cached)"
    )
    p.add_argument("--calib-cache", type=Path, default=DEFAULT_CACHE, help="calibration cache")


def run_cli(args: argparse.Namespace) -> int:
    res = evaluate(
        args.run, vision=args.vision, config_path=args.config, plots=not args.no_plots,
        calibration=args.calibration, calib_cache=args.calib_cache,
    )  # fmt: skip
    ev = res.evaluation
    print(f"{res.run_dir}: {ev.vision.message}")
    for name, r in ev.methods.items():
        m = r.metrics
        print(
            f"  {name:12s} position {m.position_paper.mean:.4f} e-1 m, quaternion "
            f"{m.quaternion_paper.mean:.4f} e-3, ATE {m.ate_rmse_m:.4f} m "
            f"({m.n_matched}/{m.n_groundtruth} samples)"
        )
    print(f"wrote {res.metrics_path} and {res.report_path}")
    return 0
