"""The ``evaluate`` stage: vision poses, every estimator, scores, report and plots of one run.

``python -m pipeline evaluate --run DIR [--vision auto|frames|synthetic|none] [--config FILE]``

1. **Vision poses** (``--vision``): ``auto`` reads ``vision/poses.csv`` if present, else runs the
   vision stage on the run's frames (calibration cached, detection, PnP), else — a run without
   frames — skips vision and says so; ``frames`` always reruns the vision stage; ``synthetic``
   makes poses from ground truth plus noise (``estimators.synthetic_vision``; written to
   ``vision/synthetic_poses.csv``, and the report says the numbers come from synthetic vision);
   ``none`` evaluates the MEMS/GPS methods only.
2. **Estimators**: ``conventional`` (paper §2), ``hybrid`` (paper eqs. 17-18) and ``ekf`` when
   there are vision poses, ``gps_ekf`` always; each writes ``estimates/<method>.tum``, and the
   ground truth is written beside them as ``estimates/groundtruth.tum`` for evo.
3. **Scores** (pipeline/metrics.py) into ``metrics.json`` and ``report.md`` (our tables beside
   the paper's Tables III-V), plots into ``plots/``.

Configuration: ``configs/default.yaml`` < the run's stored ``config.yaml`` < ``--config FILE``, so
an old run gets today's defaults for keys it predates and keeps its own sensors and camera.

Apart from the vision stage's own output (``vision/poses.csv``, written when it runs), everything
is computed before anything is written; each file is written atomically, and the report is
written last, so an error leaves no half-written report.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

import cv2
import numpy as np
import yaml

from pipeline import metrics as M
from pipeline.camera import T_B_C, board_corners_W, board_outline_W, intrinsics, project
from pipeline.config import DEFAULT_CONFIG, Config, config_from_dict
from pipeline.configio import deep_merge, load_yaml
from pipeline.errors import InputError, OutputError, UserError
from pipeline.estimators.common import Estimate, SensorLog, read_sensor_log
from pipeline.estimators.conventional import mems_model, run_conventional
from pipeline.estimators.ekf import EkfResult, ekf_model, run_ekf
from pipeline.estimators.hybrid import run_hybrid
from pipeline.estimators.tum import write_tum
from pipeline.estimators.vision_input import (
    VisionPoses,
    pnp_pose_covariance,
    read_vision_poses,
    synthesize_vision_poses,
    write_vision_poses,
)
from pipeline.geometry import (
    FloatArray,
    quat_conj,
    quat_mul,
    quat_to_rotmat,
    quat_to_rotvec,
    transform,
)
from pipeline.rundir import (
    GroundTruth,
    RunPaths,
    read_cam_index,
    read_groundtruth,
    read_run_config,
    write_text_atomic,
)

log = logging.getLogger(__name__)

VisionMode = Literal["auto", "frames", "synthetic", "none"]
METHODS = ("conventional", "hybrid", "ekf", "gps_ekf")

#: The paper's numbers: Tables III (hover) and IV (random): mean, variance of the paper metric.
PAPER_TABLES: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "hover": {
        "hybrid": {"position": (0.431, 0.008), "quaternion": (4.791, 0.038)},
        "conventional": {"position": (4.698, 0.376), "quaternion": (6.675, 0.072)},
    },
    "random": {
        "hybrid": {"position": (0.462, 0.029), "quaternion": (3.300, 0.002)},
        "conventional": {"position": (2.908, 0.124), "quaternion": (5.001, 0.003)},
    },
}
#: Table V, ms per iteration on an i5-4460: image detection, MEMS, hybrid.
PAPER_TIMING_MS = {"hover": (22.9, 1.16, 3.45), "random": (69.6, 1.16, 8.12)}
#: Seed offset of the synthetic-vision noise stream (independent of the run's sensor streams).
SYNTHETIC_VISION_STREAM = 0x5157


@dataclass(frozen=True)
class VisionInput:
    """Where the vision poses came from and what they are."""

    source: Literal["poses.csv", "synthetic", "none"]
    poses: VisionPoses | None
    message: str


@dataclass
class MethodResult:
    name: str
    estimate: Estimate
    seconds: float
    metrics: M.TrajectoryMetrics
    nees: dict[str, M.NeesSummary] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def ms_per_step(self) -> float:
        return 1e3 * self.seconds / len(self.estimate.timestamps_ns)


@dataclass(frozen=True)
class EvaluationResult:
    """What ``evaluate`` computed and wrote."""

    run_dir: Path
    trajectory: str
    vision: VisionInput
    methods: dict[str, MethodResult]
    timing_ms: dict[str, float]
    notes: tuple[str, ...]
    metrics_path: Path
    report_path: Path
    vision_accuracy: dict[str, Any] | None = None


def run_config(paths: RunPaths, config_path: Path | None = None) -> tuple[Config, dict[str, Any]]:
    """The run's config (defaults < stored ``config.yaml`` < ``config_path``) and ``run`` info."""
    stored = read_run_config(paths)
    data = deep_merge(load_yaml(DEFAULT_CONFIG), stored["config"])
    if config_path is not None:
        data = deep_merge(data, load_yaml(Path(config_path)))
    where = str(paths.config) if config_path is None else f"{paths.config} + {config_path}"
    return config_from_dict(data, where), dict(stored.get("run", {}))


def frames_present(paths: RunPaths) -> bool:
    """Whether the run has rendered frames (``mav0/cam0/data/*.png``)."""
    return paths.cam_frames.is_dir() and any(paths.cam_frames.glob("*.png"))


def frame_size(paths: RunPaths) -> tuple[int, int] | None:
    """(width, height) [px] of the run's frames: ``cam0/sensor.yaml``, else the first PNG."""
    if paths.cam_sensor.is_file():
        try:
            w, h = yaml.safe_load(paths.cam_sensor.read_text())["resolution"]
            return int(w), int(h)
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            pass
    files = sorted(paths.cam_frames.glob("*.png")) if paths.cam_frames.is_dir() else []
    img = cv2.imread(str(files[0]), cv2.IMREAD_GRAYSCALE) if files else None
    return None if img is None else (int(img.shape[1]), int(img.shape[0]))


def vision_poses_path(paths: RunPaths) -> Path:
    return paths.root / "vision" / "poses.csv"


def synthetic_poses_path(paths: RunPaths) -> Path:
    return paths.root / "vision" / "synthetic_poses.csv"


def cached_calibration(paths: RunPaths, cfg: Config, cache_dir: Path) -> Path | None:
    """A cached rendered calibration for this run's camera at its frames' resolution, if any."""
    from pipeline.vision.calibrate import calibration_key

    size = frame_size(paths)
    for name, preset in cfg.render.presets.items():
        if (preset.width_px, preset.height_px) != size:
            continue
        f = cache_dir / calibration_key(cfg, name, synthetic=False) / "calibration.yaml"
        if f.is_file():
            return f
    return None


def run_vision_stage(
    paths: RunPaths, cfg: Config, progress: bool, calibration: Path | None, cache_dir: Path
) -> tuple[Path, str]:
    """Detection + PnP on the run's frames (pipeline.vision.stage); returns (poses.csv, intrinsics).

    Intrinsics: ``calibration`` if given, else a cached calibration of this camera and
    resolution (``python -m pipeline calibrate`` makes one), else the renderer's exact K.
    """
    from pipeline.vision.stage import detect_run

    cal = calibration if calibration is not None else cached_calibration(paths, cfg, cache_dir)
    res = detect_run(paths.root, cfg.vision, cal, progress=progress)
    return res.poses_csv, res.intrinsics_source


def load_vision(
    paths: RunPaths, cfg: Config, gt: GroundTruth, mode: VisionMode, progress: bool,
    calibration: Path | None = None, cache_dir: Path = Path("runs/calib"),
) -> VisionInput:  # fmt: skip
    """Vision poses for the run according to ``mode`` (see the module docstring)."""
    if mode == "none":
        return VisionInput("none", None, "vision skipped (--vision none)")
    if mode == "synthetic":
        frame_t, _ = read_cam_index(paths.cam)
        seq = np.random.SeedSequence([cfg.seed, SYNTHETIC_VISION_STREAM])
        poses = synthesize_vision_poses(cfg, gt, frame_t, np.random.default_rng(seq))
        sv = cfg.estimators.synthetic_vision
        msg = (
            f"SYNTHETIC vision poses (ground truth + noise: {1e3 * sv.position_std_m:g} mm, "
            f"{1e3 * sv.attitude_std_rad:g} mrad per axis at {sv.reference_distance_m:g} m), "
            "not detections on rendered frames"
        )
        return VisionInput("synthetic", poses, msg)
    csv = vision_poses_path(paths)
    if mode == "frames" or not csv.is_file():
        if not frames_present(paths):
            if mode == "frames":
                raise InputError(f"{paths.cam_frames}: no frames to run vision on")
            return VisionInput(
                "none", None, "no rendered frames and no vision/poses.csv: vision skipped, "
                "MEMS/GPS methods only (render the run, or use --vision synthetic)",
            )  # fmt: skip
        csv, source = run_vision_stage(paths, cfg, progress, calibration, cache_dir)
        msg = f"vision poses detected on the rendered frames now (intrinsics: {source})"
        return VisionInput("poses.csv", read_vision_poses(csv), msg)
    return VisionInput("poses.csv", read_vision_poses(csv), f"vision poses from {csv.name}")


T = TypeVar("T")


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall time [s]."""
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def ekf_nees(
    res: EkfResult, gt: GroundTruth, match: M.Match, confidence: float
) -> dict[str, M.NeesSummary]:
    """NEES of the filter's position, attitude and pose (p, θ) errors against the truth."""
    i_gt, i_est = match.ref_index, match.est_index
    e_p = gt.p_W[i_gt] - res.estimate.p_W[i_est]
    e_th = quat_to_rotvec(quat_mul(quat_conj(res.estimate.q_WB[i_est]), gt.q_WB[i_gt]))
    e_v = gt.v_W[i_gt] - res.estimate.v_W[i_est]
    P = res.P[i_est]
    blocks = {
        "position": (e_p, [0, 1, 2]),
        "attitude": (e_th, [6, 7, 8]),
        "pose": (np.hstack([e_p, e_th]), [0, 1, 2, 6, 7, 8]),
        "navigation": (np.hstack([e_p, e_v, e_th]), list(range(9))),
    }
    out = {}
    for name, (e, idx) in blocks.items():
        values = M.nees(e, P[:, idx][:, :, idx])
        out[name] = M.nees_summary(values, len(idx), confidence)
    return out


def score(name: str, est: Estimate, seconds: float, gt: GroundTruth, cfg: Config) -> MethodResult:
    m = M.trajectory_metrics(
        gt.timestamps_ns, gt.p_W, gt.q_WB, est.timestamps_ns, est.p_W, est.q_WB,
        cfg.estimators.evaluation.rpe_delta_s, what=name,
    )  # fmt: skip
    return MethodResult(name, est, seconds, m)


def vision_covariances(cfg: Config, poses: VisionPoses, size: tuple[int, int]) -> FloatArray:
    """Per-frame PnP covariance (F, 6, 6) of the found poses (NaN elsewhere).

    σ_px = the frame's reprojection RMS × √(2N / (2N - 6)) (unbiased for 6 fitted parameters),
    floored at ``estimators.ekf.vision_min_pixel_std_px``; exact intrinsics at the frame size;
    plus ``vision_model_*_std`` per axis for what the first-order model misses (biases).
    """
    K = intrinsics(cfg.camera, *size).K
    T_BC = T_B_C(cfg.camera)
    corners_W = board_corners_W(cfg.board)
    e = cfg.estimators.ekf
    floor = e.vision_min_pixel_std_px
    model = np.diag(
        [e.vision_model_position_std_m**2] * 3 + [e.vision_model_attitude_std_rad**2] * 3
    )
    out = np.full((len(poses.timestamps_ns), 6, 6), np.nan)
    for j in np.flatnonzero(poses.found):
        n = 2 * max(int(poses.n_corners[j]), 4)
        rms = float(poses.reproj_rms_px[j])
        sigma = max(rms * np.sqrt(n / (n - 6)), floor) if np.isfinite(rms) else floor
        pnp = pnp_pose_covariance(K, T_BC, corners_W, poses.p_WB[j], poses.q_WB[j], sigma)
        out[j] = pnp + model
    return out


def run_estimators(
    cfg: Config,
    sensor_log: SensorLog,
    gt: GroundTruth,
    vision: VisionPoses | None,
    frame_size_px: tuple[int, int] | None = None,
) -> dict[str, MethodResult]:
    """Run every applicable estimator, timed, and score it.

    ``frame_size_px``: (width, height) of the frames the vision poses were detected in (None for
    synthetic poses); it sets the EKF's vision covariance (see ekf.py).
    """
    k0 = int(np.searchsorted(gt.timestamps_ns, sensor_log.timestamps_ns[0]))
    if k0 >= len(gt.timestamps_ns) or gt.timestamps_ns[k0] != sensor_log.timestamps_ns[0]:
        raise InputError("the first IMU sample has no ground truth (needed for the initial state)")
    x0 = (gt.p_W[k0], gt.v_W[k0], gt.q_WB[k0])
    mems = mems_model(cfg)
    out: dict[str, MethodResult] = {}
    est, s = timed(lambda: run_conventional(mems, sensor_log, *x0))
    out["conventional"] = score("conventional", est, s, gt, cfg)
    conf = cfg.estimators.evaluation.nees_confidence
    filters: list[tuple[str, bool]] = [("gps_ekf", False)]
    if vision is not None:
        vis = vision
        est, s = timed(lambda: run_hybrid(mems, sensor_log, vis, *x0))
        out["hybrid"] = score("hybrid", est, s, gt, cfg)
        filters.insert(0, ("ekf", True))
    cov, cov_s = None, 0.0  # the covariances' time is the ekf's
    pnp = cfg.estimators.ekf.vision_covariance == "pnp"
    if vision is not None and frame_size_px is not None and pnp:
        vis_ = vision
        cov, cov_s = timed(lambda: vision_covariances(cfg, vis_, frame_size_px))
    width = None if frame_size_px is None else frame_size_px[0]
    for name, use_vision in filters:
        model = ekf_model(cfg, use_vision, width)
        res, s = timed(lambda m=model: run_ekf(m, sensor_log, vision, *x0, cov))  # type: ignore[misc]
        r = score(name, res.estimate, s + (cov_s if use_vision else 0.0), gt, cfg)
        match = M.match_timestamps(gt.timestamps_ns, res.estimate.timestamps_ns, name)
        r.nees = ekf_nees(res, gt, match, conf)
        r.extra = {
            "vision_used": res.n_vision_used,
            "vision_rejected": res.n_vision_rejected,
            "gps_used": res.n_gps_used,
            "gps_rejected": res.n_gps_rejected,
            "mag_rejected": res.n_mag_rejected,
            "final_gyro_bias_error_rad_s": _final_bias_error(res.b_g, gt.b_gyro_B, match),
            "final_accel_bias_error_m_s2": _final_bias_error(res.b_a, gt.b_accel_B, match),
        }
        out[name] = r
    return {k: out[k] for k in METHODS if k in out}


def _final_bias_error(est: FloatArray, true: FloatArray, match: M.Match) -> float:
    return float(np.linalg.norm(est[match.est_index[-1]] - true[match.ref_index[-1]]))


def vision_stats(v: VisionInput) -> dict[str, Any]:
    """Detection rate, reasons and timing of the vision poses."""
    if v.poses is None:
        return {"source": v.source, "message": v.message}
    p = v.poses
    reasons: dict[str, int] = {}
    for r in p.reason:
        reasons[r] = reasons.get(r, 0) + 1

    def stats(x: FloatArray) -> dict[str, float] | None:
        x = x[np.isfinite(x)]
        if len(x) == 0:
            return None
        return {
            "mean": float(np.mean(x)), "p50": float(np.percentile(x, 50)),
            "p99": float(np.percentile(x, 99)), "max": float(np.max(x)), "n": int(len(x)),
        }  # fmt: skip

    return {
        "source": v.source,
        "message": v.message,
        "n_frames": len(p.timestamps_ns),
        "n_found": p.n_found,
        "detection_rate": p.n_found / len(p.timestamps_ns) if len(p.timestamps_ns) else math.nan,
        "reasons": reasons,
        "detect_ms": stats(p.detect_ms),
        "pnp_ms": stats(p.pnp_ms),
        "reproj_rms_px": stats(p.reproj_rms_px[p.found]),
    }


def vision_accuracy(poses: VisionPoses, gt: GroundTruth) -> dict[str, Any] | None:
    """Error of the found vision poses against the truth at their timestamps.

    Position per-axis std and RMS norm [m], attitude angle RMS [rad] (body-frame rotation
    vector per-axis std too): what the EKF's ``vision_*_std`` should be.
    """
    f = np.flatnonzero(poses.found)
    if len(f) == 0:
        return None
    k = np.searchsorted(gt.timestamps_ns, poses.timestamps_ns[f])
    k = np.minimum(k, len(gt.timestamps_ns) - 1)
    ok = gt.timestamps_ns[k] == poses.timestamps_ns[f]
    f, k = f[ok], k[ok]
    if len(f) == 0:
        return None
    dp = poses.p_WB[f] - gt.p_W[k]
    dth = quat_to_rotvec(quat_mul(quat_conj(gt.q_WB[k]), poses.q_WB[f]))
    return {
        "n": int(len(f)),
        "position_rms_m": float(np.sqrt(np.mean(np.sum(dp**2, axis=1)))),
        "position_std_xyz_m": [float(v) for v in np.std(dp, axis=0)],
        "position_mean_xyz_m": [float(v) for v in np.mean(dp, axis=0)],
        "attitude_rms_rad": float(np.sqrt(np.mean(np.sum(dth**2, axis=1)))),
        "attitude_std_xyz_rad": [float(v) for v in np.std(dth, axis=0)],
    }


def timing_table(methods: dict[str, MethodResult], vision: VisionPoses | None) -> dict[str, float]:
    """Table V: ms per iteration of image detection (per frame searched), MEMS, hybrid, filters.

    The hybrid's and the EKF's per-iteration time includes the vision work amortised over all
    steps (the paper: nine MEMS steps plus one step with detection, averaged). NaN where the
    detection time is unknown (synthetic or no vision).
    """
    n = len(methods["conventional"].estimate.timestamps_ns)
    det = math.nan
    vision_total_ms = math.nan
    if vision is not None:
        ran = np.isfinite(vision.detect_ms)  # frames where detection ran (not missing/corrupt)
        if np.any(ran):
            per_frame = vision.detect_ms[ran] + np.nan_to_num(vision.pnp_ms[ran], nan=0.0)
            det = float(np.mean(per_frame))
            vision_total_ms = float(np.sum(per_frame))
    out = {"image_detection_ms": det, "mems_ms": methods["conventional"].ms_per_step}
    for name in ("hybrid", "ekf"):
        if name in methods:
            out[f"{name}_ms"] = (1e3 * methods[name].seconds + vision_total_ms) / n
            out[f"{name}_compute_only_ms"] = methods[name].ms_per_step
    out["gps_ekf_ms"] = methods["gps_ekf"].ms_per_step
    return out


def _json_default(o: Any) -> Any:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _clean(x: Any) -> Any:
    """JSON-safe copy: NaN/inf become null (strict JSON)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def metrics_document(res: EvaluationResult, run_info: dict[str, Any]) -> dict[str, Any]:
    """The content of ``metrics.json``."""
    methods = {}
    for name, r in res.methods.items():
        d: dict[str, Any] = r.metrics.to_dict()
        d["ms_per_step"] = r.ms_per_step
        if r.nees:
            d["nees"] = {k: asdict(v) for k, v in r.nees.items()}
        d.update(r.extra)
        methods[name] = d
    return _clean(
        json.loads(
            json.dumps(
                {
                    "run": res.run_dir.name,
                    "trajectory": res.trajectory,
                    "seed": run_info.get("seed"),
                    "metric_definitions": {
                        "position_paper": "mean over samples of mean_i |p_true,i - p_est,i|, "
                        "1e-1 m",
                        "quaternion_paper": "mean over samples of mean_i |q_true,i - s q_est,i|, "
                        "s = ±1 sign alignment, 1e-3",
                        "var": "variance over samples, in the reported unit squared",
                        "ate_rmse_m": "sqrt(mean |p_true - p_est|^2), no alignment (same frame W)",
                    },
                    "vision": {**vision_stats(res.vision), "accuracy": res.vision_accuracy},
                    "methods": methods,
                    "timing_ms_per_iteration": res.timing_ms,
                    "notes": list(res.notes),
                },
                default=_json_default,
            )
        )
    )


def _fmt(x: float | None, nd: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def render_report(res: EvaluationResult, doc: dict[str, Any]) -> str:
    """``report.md``: our tables beside the paper's Tables III-V."""
    kind = (
        "hover" if res.trajectory == "hover" else "random" if res.trajectory == "random" else None
    )
    lines = [f"# Evaluation of run `{res.run_dir.name}` (trajectory `{res.trajectory}`)", ""]
    lines += [f"- Vision: {res.vision.message}."]
    v = doc["vision"]
    if "n_frames" in v:
        lines.append(
            f"- Frames: {v['n_frames']}, board found in {v['n_found']} "
            f"(detection rate {100 * (v['detection_rate'] or 0):.1f} %)."
        )
    acc = res.vision_accuracy
    if acc:
        sp, sa = acc["position_std_xyz_m"], acc["attitude_std_xyz_rad"]
        lines.append(
            f"- Vision pose error vs truth ({acc['n']} found frames): position RMS "
            f"{1e3 * acc['position_rms_m']:.2f} mm (std x/y/z "
            f"{', '.join(f'{1e3 * v:.2f}' for v in sp)} mm), attitude RMS "
            f"{1e3 * acc['attitude_rms_rad']:.2f} mrad "
            f"(std {', '.join(f'{1e3 * v:.2f}' for v in sa)} mrad)."
        )
    for note in res.notes:
        lines.append(f"- {note}")
    table = {"hover": "III", "random": "IV"}.get(kind or "", None)
    lines += ["", "## Paper metric (mean ± variance; std in brackets)", ""]
    head = "| method | position (10⁻¹ m) | quaternion (10⁻³) | matched samples |"
    if table:
        head += f" paper Table {table} position | paper quaternion |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for name, r in res.methods.items():
        pp, qq = r.metrics.position_paper, r.metrics.quaternion_paper
        row = (
            f"| {name} | {pp.mean:.4f} ± {pp.var:.4f} ({pp.std:.4f}) "
            f"| {qq.mean:.4f} ± {qq.var:.4f} ({qq.std:.4f}) "
            f"| {r.metrics.n_matched}/{r.metrics.n_groundtruth} |"
        )
        if table and kind:
            ref = PAPER_TABLES[kind].get(name)
            row += (
                f" {ref['position'][0]} ± {ref['position'][1]} | "
                f"{ref['quaternion'][0]} ± {ref['quaternion'][1]} |"
                if ref
                else " — | — |"
            )
        lines.append(row)
    lines += [
        "",
        "## Other metrics",
        "",
        "| method | ATE RMSE [m] | mean |Δp| [m] | orientation mean [deg] "
        f"| RPE {res.methods['conventional'].metrics.rpe.delta_s:g} s trans RMSE [m] "
        "| RPE rot RMSE [deg] |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in res.methods.items():
        m = r.metrics
        lines.append(
            f"| {name} | {m.ate_rmse_m:.5f} | {m.position_norm.mean:.5f} | "
            f"{m.orientation_deg.mean:.4f} | {_fmt(m.rpe.trans_rmse_m, 5)} | "
            f"{_fmt(m.rpe.rot_rmse_deg, 4)} |"
        )
    nees_rows = [(n, r) for n, r in res.methods.items() if r.nees]
    if nees_rows:
        conf = next(iter(nees_rows[0][1].nees.values())).confidence
        lines += [
            "",
            f"## Covariance honesty (NEES; a consistent filter has mean ≈ dof and "
            f"≈ {100 * conf:.0f} % of samples inside the per-sample χ² interval)",
            "",
            "| method | block | dof | mean NEES | median | share inside χ² interval | interval |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r in nees_rows:
            for block, s in r.nees.items():
                lines.append(
                    f"| {name} | {block} | {s.dof} | {s.mean:.2f} | {s.median:.2f} | "
                    f"{100 * s.frac_in_interval:.1f} % | "
                    f"[{s.interval[0]:.2f}, {s.interval[1]:.2f}] |"
                )
    t = res.timing_ms
    lines += ["", "## Compute time per iteration (paper Table V)", ""]
    lines += [
        "| | image detection (per frame) | MEMS | hybrid | ekf | gps_ekf |",
        "|---|---|---|---|---|---|",
    ]

    def cell(name: str) -> str:
        if f"{name}_ms" not in t:
            return "—"
        total = t[f"{name}_ms"]
        if math.isfinite(total):
            return f"{total:.3f} ms"
        return f"{t[f'{name}_compute_only_ms']:.3f} ms + vision n/a"

    det = t["image_detection_ms"]
    lines.append(
        f"| ours (this machine) | {_fmt(det) + ' ms' if math.isfinite(det) else 'n/a'} | "
        f"{t['mems_ms']:.3f} ms | {cell('hybrid')} | {cell('ekf')} | {t['gps_ekf_ms']:.3f} ms |"
    )
    if kind:
        d, m_, h = PAPER_TIMING_MS[kind]
        lines.append(f"| paper ({kind}, i5-4460) | {d} ms | {m_} ms | {h} ms | — | — |")
    lines += [
        "",
        "Hybrid and ekf include the vision time amortised over all steps (n/a when the detection",
        "time is unknown). Estimator times are whole-run wall time / steps, pure Python.",
        "",
        "## Plots",
        "",
    ]
    for p in sorted((res.run_dir / "plots").glob("*.png")):
        lines.append(f"![{p.stem}](plots/{p.name})")
    return "\n".join(lines) + "\n"


def make_plots(
    plot_dir: Path, paths: RunPaths, cfg: Config, gt: GroundTruth,
    res_methods: dict[str, MethodResult],
    vision: VisionInput, title: str,
) -> None:  # fmt: skip
    """Write the figures into ``plot_dir`` (a fresh directory)."""
    from pipeline import plots

    ests: dict[str, FloatArray] = {}
    for name, r in res_methods.items():
        m = r.metrics
        idx = M.match_timestamps(gt.timestamps_ns, r.estimate.timestamps_ns, name)
        if m.n_matched == len(gt.timestamps_ns):
            ests[name] = r.estimate.p_W[idx.est_index]
    plots.plot_axis_errors(plot_dir / "position_error_xyz.png", gt.t_s, gt.p_W, ests, title)
    plots.plot_top_view(plot_dir / "top_view.png", gt.p_W, ests, board_outline_W(cfg.board), title)
    if vision.poses is not None and frames_present(paths):
        sheet = contact_frames(
            paths, cfg, gt, vision.poses, cfg.estimators.evaluation.contact_sheet_frames
        )
        if sheet:
            plots.contact_sheet(plot_dir / "contact_sheet.png", sheet, title)


def contact_frames(
    paths: RunPaths, cfg: Config, gt: GroundTruth, poses: VisionPoses, n: int
) -> list[Any]:
    """Tiles of the contact sheet: ``n`` frames spread over the run, found ones first."""
    import cv2

    from pipeline.plots import SheetFrame

    order = np.concatenate([np.flatnonzero(poses.found), np.flatnonzero(~poses.found)])
    pick = (
        sorted(order[np.linspace(0, len(order) - 1, min(n, len(order))).astype(int)])
        if len(order)
        else []
    )
    corners_W = board_corners_W(cfg.board)
    T_BC = T_B_C(cfg.camera)
    detected = read_detected_corners(paths.root / "vision" / "corners.csv")
    tiles = []
    for j in pick:
        t = int(poses.timestamps_ns[j])
        img = cv2.imread(str(paths.frame(t)), cv2.IMREAD_COLOR)
        if img is None:
            continue  # a missing/corrupt frame is already recorded in poses.csv's reason
        h, w = img.shape[:2]
        K = intrinsics(cfg.camera, w, h).K
        k = int(np.searchsorted(gt.timestamps_ns, t))
        uv_true = project(K, transform(quat_to_rotmat(gt.q_WB[k]), gt.p_W[k]) @ T_BC, corners_W)
        uv_vis = None
        if poses.found[j]:
            uv_vis = project(
                K, transform(quat_to_rotmat(poses.q_WB[j]), poses.p_WB[j]) @ T_BC, corners_W
            )
        label = f"{t * 1e-9:.1f} s: {poses.reason[j]}"
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        tiles.append(SheetFrame(rgb, label, uv_true, uv_vis, detected.get(t)))
    return tiles


def read_detected_corners(path: Path) -> dict[int, FloatArray]:
    """``vision/corners.csv`` (timestamp, u_0, v_0, ...) as {timestamp [ns]: (K, 2) [px]}."""
    out: dict[int, FloatArray] = {}
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split(",")
        try:
            out[int(parts[0])] = np.array([float(v) for v in parts[1:]]).reshape(-1, 2)
        except ValueError:
            continue  # a malformed line only loses its overlay on the contact sheet
    return out


def evaluate(
    run_dir: Path,
    *,
    vision: VisionMode = "auto",
    config_path: Path | None = None,
    progress: bool = True,
    plots: bool = True,
    calibration: Path | None = None,
    calib_cache: Path = Path("runs/calib"),
) -> EvaluationResult:
    """Evaluate one run directory; write estimates, ``metrics.json``, ``report.md``, ``plots/``.

    Raises
    ------
    UserError
        Not a run directory, missing/corrupt/unsorted inputs, unwritable output. Nothing of the
        report is written then.
    """
    paths = RunPaths(Path(run_dir))
    if not paths.root.is_dir():
        raise InputError(f"{paths.root}: run directory not found")
    cfg, run_info = run_config(paths, config_path)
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
    size = frame_size(paths) if vis.source == "poses.csv" else None
    methods = run_estimators(cfg, sensor_log, gt, vis.poses, size)
    timing = timing_table(methods, vis.poses)
    accuracy = None if vis.poses is None else vision_accuracy(vis.poses, gt)
    result = EvaluationResult(
        paths.root, traj, vis, methods, timing, tuple(notes),
        paths.root / "metrics.json", paths.root / "report.md", accuracy,
    )  # fmt: skip
    # --- writing: estimates, synthetic poses, plots (staged), metrics.json, report.md last
    est_dir = paths.root / "estimates"
    write_tum(est_dir / "groundtruth.tum", Estimate(gt.timestamps_ns, gt.p_W, gt.q_WB, gt.v_W))
    for name, r in methods.items():
        write_tum(est_dir / f"{name}.tum", r.estimate)
    if vis.source == "synthetic" and vis.poses is not None:
        write_vision_poses(synthetic_poses_path(paths), vis.poses)
    if plots:
        _write_plots(
            paths, cfg, gt, methods, vis, f"{paths.root.name} ({traj}, vision: {vis.source})"
        )
    doc = metrics_document(result, run_info)
    write_text_atomic(result.metrics_path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    write_text_atomic(result.report_path, render_report(result, doc))
    return result


def _write_plots(
    paths: RunPaths, cfg: Config, gt: GroundTruth, methods: dict[str, MethodResult],
    vis: VisionInput, title: str,
) -> None:  # fmt: skip
    """Render all plots into a temporary directory, then swap it onto ``plots/``."""
    final = paths.root / "plots"
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-plots-", dir=paths.root))
    except OSError as e:
        raise OutputError(f"{paths.root}: cannot write plots: {e.strerror}") from None
    try:
        make_plots(tmp, paths, cfg, gt, methods, vis, title)
        if final.exists():
            old = Path(tempfile.mkdtemp(prefix=".old-plots-", dir=paths.root))
            final.rename(old / "plots")
            tmp.rename(final)
            shutil.rmtree(old)
        else:
            tmp.rename(final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run", required=True, type=Path, help="run directory to evaluate")
    p.add_argument(
        "--vision", choices=["auto", "frames", "synthetic", "none"], default="auto",
        help="vision poses: auto (poses.csv, else detect on frames, else skip), frames (rerun "
        "detection), synthetic (ground truth + noise), none",
    )  # fmt: skip
    p.add_argument("--config", type=Path, help="YAML overlaying the run's config (e.g. EKF noise)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--calibration", type=Path, help="calibration.yaml for detection (default: cached)"
    )
    p.add_argument("--calib-cache", type=Path, default=Path("runs/calib"), help="calibration cache")


def run_cli(args: argparse.Namespace) -> int:
    try:
        res = evaluate(
            args.run, vision=args.vision, config_path=args.config, plots=not args.no_plots,
            calibration=args.calibration, calib_cache=args.calib_cache,
        )  # fmt: skip
    except UserError:
        raise
    print(f"{res.run_dir}: {res.vision.message}")
    for name, r in res.methods.items():
        m = r.metrics
        print(
            f"  {name:12s} position {m.position_paper.mean:.4f} e-1 m, quaternion "
            f"{m.quaternion_paper.mean:.4f} e-3, ATE {m.ate_rmse_m:.4f} m "
            f"({m.n_matched}/{m.n_groundtruth} samples)"
        )
    print(f"wrote {res.metrics_path} and {res.report_path}")
    return 0
