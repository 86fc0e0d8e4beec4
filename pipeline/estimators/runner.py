"""Run every estimator on one run's data, timed, and score it against the ground truth (pure).

The ``evaluate`` stage (:mod:`pipeline.stages.evaluate`) reads the run and writes what
:func:`run_estimators` returns; the report layer formats it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, TypeVar

import numpy as np

from pipeline import metrics as M
from pipeline.board import board_corners_W
from pipeline.camera import T_B_C, camera_pose, intrinsics
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.common import Estimate, GroundTruth, SensorLog
from pipeline.estimators.conventional import cold_start, mems_model, run_conventional
from pipeline.estimators.ekf import EkfResult, run_ekf
from pipeline.estimators.ekf_model import consider_covariance, considers, ekf_model
from pipeline.estimators.hybrid import run_hybrid
from pipeline.estimators.vision_input import (
    N_CONSIDER,
    board_shape_modes,
    consider_jacobians,
    pixel_std_from_rms,
    pnp_pose_jacobians,
)
from pipeline.geometry import FloatArray, quat_conj, quat_mul, quat_to_rotvec
from pipeline.vision.poses import VisionPoses

#: every estimator, in report order (hybrid and ekf need vision poses)
METHODS = ("conventional", "hybrid", "ekf", "gps_ekf")

T = TypeVar("T")


@dataclass(frozen=True)
class VisionPoseInput:
    """The vision poses the estimators got, and where from.

    ``source``: ``poses.csv`` (detected on rendered frames), ``synthetic`` (ground truth +
    noise) or ``none``; ``message`` says it in words for the report.
    """

    source: Literal["poses.csv", "synthetic", "none"]
    poses: VisionPoses | None
    message: str
    #: the covariance (4, 4) [px²] of the error of the intrinsics the poses were solved with
    #: (f_x, f_y, c_x, c_y; the calibration's, zero for an exact K)
    intrinsics_cov_px2: FloatArray = field(default_factory=lambda: np.zeros((4, 4)))


@dataclass
class MethodResult:
    """One estimator's estimate, wall time and scores."""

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
class Evaluation:
    """Everything the evaluation of one run computed (what ``metrics.json`` and the report say)."""

    run_name: str
    trajectory: str
    seed: int | None
    vision: VisionPoseInput
    methods: dict[str, MethodResult]
    timing_ms: dict[str, float]
    notes: tuple[str, ...]
    vision_accuracy: dict[str, Any] | None = None
    conditions: dict[str, Any] = field(default_factory=dict)  # Config.conditions()


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """``fn()`` and its wall time [s]."""
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def score(name: str, est: Estimate, seconds: float, gt: GroundTruth, cfg: Config) -> MethodResult:
    """Trajectory metrics of ``est`` against ``gt`` (pipeline.metrics)."""
    m = M.trajectory_metrics(
        gt.timestamps_ns, gt.p_W, gt.q_WB, est.timestamps_ns, est.p_W, est.q_WB,
        cfg.estimators.evaluation.rpe_delta_s, what=name,
    )  # fmt: skip
    return MethodResult(name, est, seconds, m)


def ekf_errors(
    res: EkfResult, gt: GroundTruth, match: M.Match
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The filter's errors (truth minus estimate) at the matched samples: position [m],
    velocity [m/s], body-frame attitude [rad], and its covariance (M, 31, 31) there."""
    i_gt, i_est = match.ref_index, match.est_index
    e_p = gt.p_W[i_gt] - res.estimate.p_W[i_est]
    e_th = quat_to_rotvec(quat_mul(quat_conj(res.estimate.q_WB[i_est]), gt.q_WB[i_gt]))
    e_v = gt.v_W[i_gt] - res.estimate.v_W[i_est]
    return e_p, e_v, e_th, res.P[i_est]


def ekf_nees(
    res: EkfResult, gt: GroundTruth, match: M.Match, confidence: float
) -> dict[str, M.NeesSummary]:
    """NEES of the filter's position, attitude, pose and navigation errors against the truth."""
    return M.navigation_nees(*ekf_errors(res, gt, match), confidence)


def vision_covariances(cfg: Config, poses: VisionPoses, size: tuple[int, int]) -> FloatArray:
    """Per-frame PnP covariance (F, 6, 6) of the found poses (NaN elsewhere).

    σ_px = the frame's reprojection RMS × √(N / (2N - 6)) (:func:`pixel_std_from_rms`; the
    corners PnP kept), exact intrinsics at the frame size; plus ``vision_model_*_std`` per axis
    (an optional extra term, 0 by default: nothing in the covariance is tuned on ground-truth
    errors). The calibration's error is not in it: it is one error for the whole run, the ekf's
    consider states (:class:`VisionNoise`).
    """
    return _pnp_noise(cfg, poses, size)[0]


def _pnp_noise(
    cfg: Config, poses: VisionPoses, size: tuple[int, int]
) -> tuple[FloatArray, FloatArray]:
    """:func:`vision_covariances` and each found pose's ``G`` (F, 6, 7) in one pass."""
    F = len(poses.timestamps_ns)
    cov, jac = np.full((F, 6, 6), np.nan), np.full((F, 6, N_CONSIDER), np.nan)
    for j in np.flatnonzero(poses.found):
        cov[j], jac[j] = pose_noise(
            cfg, size, poses.p_WB[j], poses.q_WB[j], float(poses.reproj_rms_px[j]),
            int(poses.n_corners[j]),
        )  # fmt: skip
    return cov, jac


def pose_noise(
    cfg: Config, size: tuple[int, int], p_WB: FloatArray, q_WB: FloatArray,
    reproj_rms_px: float, n_corners: int,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """One found pose's covariance (6, 6) as :func:`vision_covariances` gives it, and its ``G``
    (6, 7): the offline ekf's and the closed loop's (:mod:`pipeline.stages.fly`) one rule."""
    if not np.isfinite(reproj_rms_px):
        raise InputError("a vision pose has no reprojection RMS: no PnP covariance")
    e = cfg.estimators.ekf
    model = np.diag(
        [e.vision_model_position_std_m**2] * 3 + [e.vision_model_attitude_std_rad**2] * 3
    )
    sigma = pixel_std_from_rms(reproj_rms_px, n_corners)
    K = intrinsics(cfg.camera, *size).K
    corners_W = board_corners_W(cfg.board)
    modes = board_shape_modes(cfg.board, corners_W)
    pnp, G = pnp_pose_jacobians(K, T_B_C(cfg.camera), corners_W, p_WB, q_WB, sigma, modes)
    return pnp + model, G


def synthetic_vision_covariances(cfg: Config, poses: VisionPoses) -> FloatArray:
    """Per-frame covariance (F, 6, 6) of synthetic poses: the σ they were drawn with
    (``estimators.synthetic_vision``, scaled by the camera's distance to the board centre over
    ``reference_distance_m``), as a detector reports its own covariance (NaN where not found)."""
    sv = cfg.estimators.synthetic_vision
    T_BC = T_B_C(cfg.camera)
    out = np.full((len(poses.timestamps_ns), 6, 6), np.nan)
    for j in np.flatnonzero(poses.found):
        T_WC = camera_pose(poses.p_WB[j], poses.q_WB[j], T_BC)
        scale = float(np.linalg.norm(T_WC[:3, 3])) / sv.reference_distance_m
        out[j] = np.diag([(sv.position_std_m * scale) ** 2] * 3
                         + [(sv.attitude_std_rad * scale) ** 2] * 3)  # fmt: skip
    return out


@dataclass(frozen=True)
class VisionNoise:
    """What the ekf is told about its vision poses' errors.

    ``cov`` (F, 6, 6): each pose's own noise (None: the fixed σ of ``vision_covariance:
    fixed``); ``consider_jac`` (F, 6, 7): ``∂pose/∂(δk, β)`` (None when nothing is
    considered); ``intrinsics_cov_px2`` (4, 4) [px²]: what is considered about (f_x, f_y, c_x,
    c_y) (:func:`considered_intrinsics`); ``board_shape_std_m``: σ of the print's (curl, sag,
    lift) [m] (``estimators.ekf.board_shape_std_m``).
    """

    cov: FloatArray | None
    consider_jac: FloatArray | None
    intrinsics_cov_px2: FloatArray
    board_shape_std_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def total(self) -> FloatArray | None:
        """Each pose's whole covariance, its noise plus the run-constant errors' ``G Σ_c Gᵀ``."""
        if self.cov is None:
            return None
        if self.consider_jac is None:
            return self.cov
        S = consider_covariance(self.intrinsics_cov_px2, self.board_shape_std_m)
        return self.cov + np.einsum("fij,jk,flk->fil", self.consider_jac, S, self.consider_jac)


def considered_intrinsics(
    cfg: Config, intrinsics_cov_px2: FloatArray | None, frame_size_px: tuple[int, int] | None
) -> FloatArray:
    """What the ekf's consider states carry (4, 4) [px²] about (f_x, f_y, c_x, c_y): the
    calibration's error ``intrinsics_cov_px2`` (None: an exact K) and, for poses detected on
    frames (``frame_size_px`` given), the detector's own image-scale bias.

    The detector reads a rendered board's corners at ``(1 + s)`` times their distance from the
    principal point (a bias of the refiner on noisy edges: +0.002 to +0.02 % by the samples,
    the same in every frame and run), which is a common focal scale: its term is
    ``σ_s² f fᵀ``, ``f = (f_x, f_y, 0, 0)``, ``σ_s = estimators.ekf.vision_scale_std``. Left
    out, a hover's 300 poses average down to a height sure to 0.1 mm that is 0.37 mm off.
    """
    cov = np.zeros((4, 4)) if intrinsics_cov_px2 is None else np.asarray(intrinsics_cov_px2)
    s = cfg.estimators.ekf.vision_scale_std
    if frame_size_px is None or s == 0.0:
        return cov
    K = intrinsics(cfg.camera, *frame_size_px).K
    f = np.array([K[0, 0], K[1, 1], 0.0, 0.0])
    return cov + s**2 * np.outer(f, f)


def ekf_vision_covariances(
    cfg: Config, vision: VisionPoses | None, frame_size_px: tuple[int, int] | None,
    intrinsics_cov_px2: FloatArray | None = None,
) -> tuple[VisionNoise | None, float]:  # fmt: skip
    """The vision noise the ekf takes and the seconds it took (the ekf's time).

    ``frame_size_px``: the frames the poses were detected in (None: synthetic poses, whose
    covariance is the σ they were drawn with, :func:`synthetic_vision_covariances`, and whose
    consider Jacobians are taken at the render preset's size); the per-frame PnP covariance
    with ``vision_covariance: pnp`` and frames. ``intrinsics_cov_px2``: the covariance (4, 4)
    [px²] of the error of the intrinsics the poses were solved with (None: an exact K), to which
    :func:`considered_intrinsics` adds the detector's scale bias on frames. The print's shape
    is considered with ``estimators.ekf.board_shape_std_m``.
    """
    if vision is None:
        return None, 0.0
    vis = vision
    S_k = considered_intrinsics(cfg, intrinsics_cov_px2, frame_size_px)
    shape_std = tuple(cfg.estimators.ekf.board_shape_std_m)

    def build() -> VisionNoise:
        considered = considers(S_k, shape_std)  # type: ignore[arg-type]
        cov = jac = None
        if frame_size_px is None:
            cov = synthetic_vision_covariances(cfg, vis)
        elif cfg.estimators.ekf.vision_covariance == "pnp":
            cov, jac = _pnp_noise(cfg, vis, frame_size_px)
            jac = jac if considered else None
        if considered and jac is None:
            p = cfg.preset()
            size = frame_size_px or (p.width_px, p.height_px)
            jac = consider_jacobians(intrinsics(cfg.camera, *size).K, T_B_C(cfg.camera),
                                     cfg.board, vis)  # fmt: skip
        return VisionNoise(cov, jac, S_k, shape_std)  # type: ignore[arg-type]

    return timed(build)


def run_estimators(
    cfg: Config,
    sensor_log: SensorLog,
    gt: GroundTruth,
    vision: VisionPoses | None,
    frame_size_px: tuple[int, int] | None = None,
    covariances: tuple[VisionNoise | None, float] | None = None,
) -> dict[str, MethodResult]:
    """Run every applicable estimator, timed, and score it.

    ``frame_size_px``: (width, height) of the frames the vision poses were detected in (None for
    synthetic poses); it sets the EKF's vision covariance (:func:`ekf_model`). ``covariances``: that
    covariance already computed (:func:`ekf_vision_covariances`, with the σ of the K's error the
    poses were solved with), else it is computed here with that K taken as exact.

    Raises
    ------
    InputError
        The first IMU sample has no ground-truth row (the initial state comes from it).
    """
    k0 = int(np.searchsorted(gt.timestamps_ns, sensor_log.timestamps_ns[0]))
    if k0 >= len(gt.timestamps_ns) or gt.timestamps_ns[k0] != sensor_log.timestamps_ns[0]:
        raise InputError("the first IMU sample has no ground truth (needed for the initial state)")
    mems = mems_model(cfg)
    truth0 = (gt.p_W[k0], gt.v_W[k0], gt.q_WB[k0])
    x0 = truth0 if cfg.estimators.ekf.initialisation == "truth" else cold_start(mems, sensor_log)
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
    noise, cov_s = covariances or ekf_vision_covariances(cfg, vision, frame_size_px)
    cov = None if noise is None else noise.cov
    jac = None if noise is None else noise.consider_jac
    S_k = None if noise is None else noise.intrinsics_cov_px2
    width = None if frame_size_px is None else frame_size_px[0]
    for name, use_vision in filters:
        model = ekf_model(cfg, use_vision, width, S_k if use_vision else None)
        res, s = timed(
            lambda m=model: run_ekf(m, sensor_log, vision, *truth0, cov, vision_consider_jac=jac)  # type: ignore[misc]
        )
        r = score(name, res.estimate, s + (cov_s if use_vision else 0.0), gt, cfg)
        match = M.match_timestamps(gt.timestamps_ns, res.estimate.timestamps_ns, name)
        r.nees = ekf_nees(res, gt, match, conf)
        r.extra = {
            "vision_used": res.n_vision_used,
            "vision_rejected": res.n_vision_rejected,
            "gps_used": res.n_gps_used,
            "gps_rejected": res.n_gps_rejected,
            "mag_rejected": res.n_mag_rejected,
            "vision_reinits": res.n_vision_reinits,
            "final_gyro_bias_error_rad_s": _final_bias_error(res.b_g, gt.b_gyro_B, match),
            "final_accel_bias_error_m_s2": _final_bias_error(res.b_a, gt.b_accel_B, match),
        }
        out[name] = r
    if vision is not None:
        t_seen = first_sighting_ns(vision)
        for name in ("hybrid", "ekf"):
            out[name].extra["time_to_converge_s"] = convergence_time(
                out[name].estimate, gt, t_seen, cfg.estimators.ekf.converged_position_m
            )
    return {k: out[k] for k in METHODS if k in out}


def ekf_nees_series(
    cfg: Config, sensor_log: SensorLog, gt: GroundTruth, vision: VisionPoses | None,
    frame_size_px: tuple[int, int] | None, noise: VisionNoise | None,
) -> dict[str, FloatArray]:  # fmt: skip
    """The ``ekf``'s per-step NEES of position (3 dof), attitude (3) and pose (6) against the
    truth, and the norms of its position [m] and attitude [rad] errors (the Monte Carlo
    average of the consistency stage takes these over seeds)."""
    k0 = int(np.searchsorted(gt.timestamps_ns, sensor_log.timestamps_ns[0]))
    truth0 = (gt.p_W[k0], gt.v_W[k0], gt.q_WB[k0])
    S_k = None if noise is None else noise.intrinsics_cov_px2
    width = None if frame_size_px is None else frame_size_px[0]
    model = ekf_model(cfg, vision is not None, width, S_k)
    cov = None if noise is None else noise.cov
    jac = None if noise is None else noise.consider_jac
    res = run_ekf(model, sensor_log, vision, *truth0, cov, vision_consider_jac=jac)
    match = M.match_timestamps(gt.timestamps_ns, res.estimate.timestamps_ns, "ekf")
    e_p, e_v, e_th, P = ekf_errors(res, gt, match)
    values = M.navigation_nees_values(e_p, e_v, e_th, P)
    return {
        **{b: values[b] for b in ("position", "attitude", "pose")},
        "position_error_m": np.linalg.norm(e_p, axis=1),
        "attitude_error_rad": np.linalg.norm(e_th, axis=1),
    }


def first_sighting_ns(vision: VisionPoses) -> int | None:
    """Timestamp of the first frame in which the board was found (None: never)."""
    f = np.flatnonzero(vision.found)
    return int(vision.timestamps_ns[f[0]]) if len(f) else None


def convergence_time(
    est: Estimate, gt: GroundTruth, t_start_ns: int | None, threshold_m: float
) -> float:
    """Seconds from ``t_start_ns`` after which the position error stays under ``threshold_m``.

    NaN when the board was never seen or the error is above the threshold at the end.
    """
    if t_start_ns is None:
        return math.nan
    m = M.match_timestamps(gt.timestamps_ns, est.timestamps_ns, "estimate")
    t = est.timestamps_ns[m.est_index]
    err = np.linalg.norm(gt.p_W[m.ref_index] - est.p_W[m.est_index], axis=1)
    return M.time_to_converge(t, err, t_start_ns, threshold_m)


def _final_bias_error(est: FloatArray, true: FloatArray, match: M.Match) -> float:
    return float(np.linalg.norm(est[match.est_index[-1]] - true[match.ref_index[-1]]))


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


def vision_stats(v: VisionPoseInput) -> dict[str, Any]:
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


@dataclass(frozen=True)
class VisionErrors:
    """The found vision poses' errors against the truth at their timestamps."""

    frames: np.ndarray  # (F,) indices into the poses
    timestamps_ns: np.ndarray  # (F,)
    dp_W_m: FloatArray  # (F, 3) estimated minus true body position [m]
    dtheta_B_rad: FloatArray  # (F, 3) q_est = q_true ⊗ Exp(δθ) [rad]


def vision_errors(poses: VisionPoses, gt: GroundTruth) -> VisionErrors:
    """Each found pose with a ground-truth sample at its exact timestamp, and its error."""
    f = np.flatnonzero(poses.found)
    k = np.minimum(np.searchsorted(gt.timestamps_ns, poses.timestamps_ns[f]),
                   len(gt.timestamps_ns) - 1)  # fmt: skip
    ok = gt.timestamps_ns[k] == poses.timestamps_ns[f]
    f, k = f[ok], k[ok]
    dp = poses.p_WB[f] - gt.p_W[k]
    dth = quat_to_rotvec(quat_mul(quat_conj(gt.q_WB[k]), poses.q_WB[f])).reshape(-1, 3)
    return VisionErrors(f, poses.timestamps_ns[f], dp.reshape(-1, 3), dth)


def vision_accuracy(
    poses: VisionPoses,
    gt: GroundTruth,
    covariances: FloatArray | None = None,
    confidence: float = 0.95,
) -> dict[str, Any] | None:
    """Error of the found vision poses against the truth at their timestamps
    (:func:`vision_errors`).

    Position per-axis std and RMS norm [m], attitude angle RMS [rad] (body-frame rotation
    vector per-axis std too): what the EKF's ``vision_*_std`` should be. With the per-frame
    covariances (F, 6, 6) the ekf is given (:func:`vision_covariances`), also ``nees_pose``:
    the poses' own NEES (6 dof; error ``(δp, δθ)`` as the ekf's, ``q = q_true ⊗ Exp(δθ)``),
    which checks that covariance before any filtering.
    """
    e = vision_errors(poses, gt)
    if len(e.frames) == 0:
        return None
    f, dp, dth = e.frames, e.dp_W_m, e.dtheta_B_rad
    out: dict[str, Any] = {
        "n": int(len(f)),
        "position_rms_m": float(np.sqrt(np.mean(np.sum(dp**2, axis=1)))),
        "position_std_xyz_m": [float(v) for v in np.std(dp, axis=0)],
        "position_mean_xyz_m": [float(v) for v in np.mean(dp, axis=0)],
        "attitude_rms_rad": float(np.sqrt(np.mean(np.sum(dth**2, axis=1)))),
        "attitude_std_xyz_rad": [float(v) for v in np.std(dth, axis=0)],
    }
    if covariances is not None:
        values = M.nees(np.hstack([dp, dth]), np.asarray(covariances)[f])
        out["nees_pose"] = asdict(M.nees_summary(values, 6, confidence))
    return out
