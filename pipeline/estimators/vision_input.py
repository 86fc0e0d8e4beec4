"""Vision poses as the estimators consume them: synthetic ones, and the PnP covariance.

The detect stage's :class:`~pipeline.vision.poses.VisionPoses` (``vision/poses.csv``, see
:mod:`pipeline.files.visionfiles`) hold the BODY pose in the world frame (already through the
camera extrinsics), NaN where the board was not found. A frame's timestamp is the instant its
pose was taken from; the ``ekf`` receives it ``vision.latency_ms`` later and applies it at that
timestamp by re-propagation (:mod:`pipeline.estimators.ekf`); the measured detection time
(``detect_ms + pnp_ms``) is reported.

:func:`synthesize_vision_poses` makes the same poses from ground truth plus noise, for unit tests
and for ``evaluate --vision synthetic`` while no rendered frames exist; the report says so.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.camera import T_B_C, T_B_C_mounted, board_corners_W, camera_pose, intrinsics, project
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.estimators.common import GroundTruth
from pipeline.geometry import (
    FloatArray,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    rotmat_to_quat,
    transform_inv,
)
from pipeline.vision.poses import VisionPoses

__all__ = ["VisionPoses", "pnp_pose_covariance", "synthesize_vision_poses"]


def synthesize_vision_poses(
    cfg: Config, gt: GroundTruth, frame_timestamps_ns: np.ndarray, rng: np.random.Generator
) -> VisionPoses:
    """Vision poses from ground truth plus Gaussian noise, for frames where the board is in view.

    A frame counts as found when all inner corners, projected through the true camera pose and
    the exact intrinsics of the config's render preset, lie at least ``image_margin_px`` inside
    the image. Its pose is ``p = p_true + σ_p n_p`` and ``q = q_true ⊗ Exp(σ_θ n_θ)`` (body-frame
    attitude error), ``n ~ N(0, I)``, with both σ of ``estimators.synthetic_vision`` scaled by
    ``d / reference_distance_m`` (d = camera distance to the board centre [m]). The errors are
    independent from frame to frame; a real PnP's position and tilt errors are correlated, so
    this is an idealised detector. Timings are NaN (nothing was detected). With a camera mount
    error (``camera.mount_error_*``) the true camera pose is the mounted one and the pose is the
    body pose the nominal extrinsics give for it, as a detector would report.

    Parameters
    ----------
    frame_timestamps_ns : (F,) int64
        Frame timestamps; each must be a ground-truth timestamp.
    rng : numpy.random.Generator
        The noise stream (pass a dedicated one).
    """
    sv = cfg.estimators.synthetic_vision
    idx = np.searchsorted(gt.timestamps_ns, frame_timestamps_ns)
    on_clock = idx < len(gt.timestamps_ns)
    on_clock[on_clock] = gt.timestamps_ns[idx[on_clock]] == frame_timestamps_ns[on_clock]
    if not np.all(on_clock):
        raise InputError("frame timestamps are not on the ground-truth clock")
    preset = cfg.preset()
    K = intrinsics(cfg.camera, preset.width_px, preset.height_px)
    T_BC = T_B_C_mounted(cfg.camera)  # the camera as mounted sees the board
    T_CB_nominal = transform_inv(T_B_C(cfg.camera))
    mounted = any(cfg.camera.mount_error_euler321_deg) or any(cfg.camera.mount_error_m)
    corners_W = board_corners_W(cfg.board)
    n = len(idx)
    found = np.zeros(n, dtype=bool)
    p = np.full((n, 3), np.nan)
    q = np.full((n, 4), np.nan)
    m = sv.image_margin_px
    for j, k in enumerate(idx):
        T_WC = camera_pose(gt.p_W[k], gt.q_WB[k], T_BC)
        uv = project(K.K, T_WC, corners_W)
        inside = (
            np.all(np.isfinite(uv))
            and np.all((uv[:, 0] >= m) & (uv[:, 0] <= K.width_px - 1 - m))
            and np.all((uv[:, 1] >= m) & (uv[:, 1] <= K.height_px - 1 - m))
        )
        scale = float(np.linalg.norm(T_WC[:3, 3])) / sv.reference_distance_m
        noise_p = rng.standard_normal(3) * sv.position_std_m * scale
        noise_q = rng.standard_normal(3) * sv.attitude_std_rad * scale
        if inside:
            found[j] = True
            p_B, q_B = gt.p_W[k], gt.q_WB[k]
            if mounted:  # the body pose the nominal extrinsics give for the true camera pose
                T_WB = T_WC @ T_CB_nominal
                p_B, q_B = T_WB[:3, 3], rotmat_to_quat(T_WB[:3, :3])
            p[j] = p_B + noise_p
            q[j] = quat_normalize(quat_mul(q_B, quat_from_rotvec(noise_q)))
    nan = np.full(n, math.nan)
    n_corners = np.where(found, len(corners_W), 0)
    reason = tuple("ok" if f else "out_of_view" for f in found)
    return VisionPoses(
        np.asarray(frame_timestamps_ns, dtype=np.int64).copy(), found, reason, nan, nan.copy(),
        n_corners, nan.copy(), p, q,
    )  # fmt: skip


def pnp_pose_covariance(
    K: FloatArray,
    T_B_C: FloatArray,
    corners_W: FloatArray,
    p_WB: FloatArray,
    q_WB: FloatArray,
    sigma_px: float,
) -> FloatArray:
    """First-order covariance (6, 6) of a PnP body pose from ``N`` corners with pixel noise σ.

    ``Σ = σ_px² (Jᵀ J)⁻¹`` with ``J = ∂ uv / ∂(δp, δθ)`` (2N x 6, central differences) the
    Jacobian of the projected corners with respect to the body pose error in the EKF's
    convention (``p + δp``, ``q ⊗ Exp(δθ)``), evaluated at the measured pose. It carries PnP's
    tilt/translation coupling: at 3 m above a 0.6 m board the x-error and the pitch error are
    correlated to ρ ≈ 0.99999, which independent per-axis σ cannot describe.

    Parameters
    ----------
    K : (3, 3) intrinsics [px]
    T_B_C : (4, 4) camera extrinsics (camera → body)
    corners_W : (N, 3) board corners in W [m]
    p_WB, q_WB : (3,), (4,) measured body pose (wxyz)
    sigma_px : per-coordinate pixel noise std [px]
    """
    p = np.asarray(p_WB, dtype=np.float64)
    q = np.asarray(q_WB, dtype=np.float64)

    def uv(dx: FloatArray) -> FloatArray:
        qq = quat_mul(q, quat_from_rotvec(dx[3:]))
        return project(K, camera_pose(p + dx[:3], qq, T_B_C), corners_W).ravel()

    h = 1e-6
    E = np.eye(6) * h
    J = np.column_stack([(uv(E[i]) - uv(-E[i])) / (2 * h) for i in range(6)])
    if not np.all(np.isfinite(J)):
        raise InputError("a vision pose puts board corners behind the camera")
    return sigma_px**2 * np.linalg.inv(J.T @ J)
