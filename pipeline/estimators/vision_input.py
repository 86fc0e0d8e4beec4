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

from pipeline.board import board_corners_true_W, board_corners_W, sheet_half_sides_m
from pipeline.camera import T_B_C, T_B_C_mounted, camera_pose, intrinsics, project
from pipeline.config import BoardConfig, Config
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

__all__ = [
    "N_CONSIDER", "VisionPoses", "board_shape_modes", "consider_jacobians",
    "pixel_std_from_rms", "pnp_pose_covariance", "pnp_pose_jacobians",
    "synthesize_vision_poses", "synthetic_intrinsics_std_px",
]  # fmt: skip

#: what a vision pose's run-constant errors are made of (the ekf's consider states): the
#: calibrated intrinsics' (f_x, f_y, c_x, c_y) [px] and the print's shape (curl, sag, lift) [m]
N_CONSIDER = 7


def board_shape_modes(board: BoardConfig, corners_W: FloatArray) -> FloatArray:
    """The filter's model of the print's shape: each corner's height (N, 3) per unit of
    ``β = (curl, sag, lift)`` [m], ``z = β · ((x / X)², (y / Y)², 1)``.

    ``X, Y``: the printed sheet's half sides. A sheet lying loose on the ground curls up along
    one axis (a roll's memory), sags along the other and lies a little above the plane it is
    surveyed on; the filter knows this family, not the sheet's true surface (the world's
    :func:`pipeline.board.board_surface_z_m` adds seeded waves), and not its amplitudes: they
    are its consider states, zero-mean with ``estimators.ekf.board_shape_std_m``.
    """
    X, Y = sheet_half_sides_m(board)
    x, y = corners_W[:, 0], corners_W[:, 1]
    return np.column_stack([(x / X) ** 2, (y / Y) ** 2, np.ones_like(x)])


def synthetic_intrinsics_std_px(cfg: Config) -> tuple[float, float, float, float]:
    """σ (f_x, f_y, c_x, c_y) [px] of the synthetic detector's calibration error at the
    render preset's width (``estimators.synthetic_vision.calibration_std_px`` is at 1920 px)."""
    w = cfg.preset().width_px / 1920.0
    return tuple(w * v for v in cfg.estimators.synthetic_vision.calibration_std_px)  # type: ignore[return-value]


def synthesize_vision_poses(
    cfg: Config, gt: GroundTruth, frame_timestamps_ns: np.ndarray, rng: np.random.Generator,
    intrinsics_error_px: FloatArray | None = None,
) -> VisionPoses:  # fmt: skip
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

    ``intrinsics_error_px`` (4,): the detector's intrinsics are off by this (f_x, f_y, c_x, c_y)
    for the whole run (a calibration's error): every pose moves by ``G δk``
    (:func:`pnp_pose_jacobians` at the true pose), the same error for every frame of the run.
    A curled print (``board.curl_m``, ``sag_m``, ``waviness_m``) moves every pose as a PnP on
    its printed plane would: by the least-squares pose change ``(JᵀJ)⁻¹ Jᵀ (uv_true − uv_plane)``
    of the true surface's corners (:func:`pipeline.board.board_corners_true_W`) at the true pose.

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
    T_BC_nominal = T_B_C(cfg.camera)  # what the detector maps its camera pose to the body with
    T_CB_nominal = transform_inv(T_BC_nominal)
    mounted = any(cfg.camera.mount_error_euler321_deg) or any(cfg.camera.mount_error_m)
    corners_W = board_corners_W(cfg.board)
    surface_W = board_corners_true_W(cfg.board)
    curled = not np.array_equal(surface_W, corners_W)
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
            # the pose changes at the reported body pose, which the nominal extrinsics map to
            # the true camera pose (the same as the truth's without a mount error)
            if intrinsics_error_px is not None and np.any(intrinsics_error_px):
                G = pnp_pose_jacobians(K.K, T_BC_nominal, corners_W, p_B, q_B, 1.0)[1]
                d = G[:, :4] @ np.asarray(intrinsics_error_px, float)
                noise_p, noise_q = noise_p + d[:3], noise_q + d[3:]
            if curled:
                J = _pose_jacobian(K.K, T_BC_nominal, corners_W, p_B, q_B)
                r = project(K.K, T_WC, surface_W).ravel() - uv.ravel()
                d = np.linalg.solve(J.T @ J, J.T @ r)
                noise_p, noise_q = noise_p + d[:3], noise_q + d[3:]
            p[j] = p_B + noise_p
            q[j] = quat_normalize(quat_mul(q_B, quat_from_rotvec(noise_q)))
    nan = np.full(n, math.nan)
    n_corners = np.where(found, len(corners_W), 0)
    reason = tuple("ok" if f else "out_of_view" for f in found)
    return VisionPoses(
        np.asarray(frame_timestamps_ns, dtype=np.int64).copy(), found, reason, nan, nan.copy(),
        n_corners, nan.copy(), p, q,
    )  # fmt: skip


def pixel_std_from_rms(reproj_rms_px: float, n_corners: int) -> float:
    """Per-coordinate pixel noise σ [px] from a PnP fit's reprojection RMS over ``N`` corners.

    The RMS is over the corners' 2-D distances, ``RMS² = Σ|r_i|² / N``, and a least-squares fit
    of 6 pose parameters to 2N coordinates leaves ``E Σ|r_i|² = σ² (2N - 6)``, so the unbiased
    estimate is ``σ² = RMS² N / (2N - 6)`` (not ``2N / (2N - 6)``: that is the factor for a
    per-coordinate RMS, and gave a σ √2 too large). ``N`` is at least 4 (PnP's minimum).
    """
    n = max(int(n_corners), 4)
    return float(reproj_rms_px) * math.sqrt(n / (2 * n - 6))


def _pose_jacobian(
    K: FloatArray, T_B_C: FloatArray, corners_W: FloatArray, p: FloatArray, q: FloatArray
) -> FloatArray:
    """``∂ uv / ∂(δp, δθ)`` (2N, 6) of the projected corners, central differences."""

    def uv(dx: FloatArray) -> FloatArray:
        qq = quat_mul(q, quat_from_rotvec(dx[3:]))
        return project(K, camera_pose(p + dx[:3], qq, T_B_C), corners_W).ravel()

    h = 1e-6
    E = np.eye(6) * h
    J = np.column_stack([(uv(E[i]) - uv(-E[i])) / (2 * h) for i in range(6)])
    if not np.all(np.isfinite(J)):
        raise InputError("a vision pose puts board corners behind the camera")
    return J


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
    return pnp_pose_jacobians(K, T_B_C, corners_W, p_WB, q_WB, sigma_px)[0]


def pnp_pose_jacobians(
    K: FloatArray, T_B_C: FloatArray, corners_W: FloatArray, p_WB: FloatArray,
    q_WB: FloatArray, sigma_px: float, shape_modes: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """The PnP covariance (6, 6) of :func:`pnp_pose_covariance` and ``G = ∂pose / ∂c`` (6, 7).

    ``c = (δf_x, δf_y, δc_x, δc_y, β_curl, β_sag, β_lift)``: the run-constant errors of a pose.
    A PnP solved with intrinsics off by ``δk`` [px] (the calibration's error) returns the body
    pose moved by ``G_k δk``, to first order ``G_k = -(JᵀJ)⁻¹ Jᵀ J_k``, ``J_k = ∂ uv / ∂k``
    (``∂u/∂f_x = x/z``, ``∂u/∂c_x = 1``, the same for v). A print whose corners lie at heights
    ``shape_modes β`` [m] above its plane (:func:`board_shape_modes`; None: no shape columns)
    moves it by ``G_β β``, ``G_β = (JᵀJ)⁻¹ Jᵀ J_β``, ``J_β = ∂ uv / ∂β`` of the raised
    corners (central differences). The same ``c`` for a whole run moves every pose coherently:
    the ekf carries it as consider states (:mod:`pipeline.estimators.ekf`).
    """
    p = np.asarray(p_WB, dtype=np.float64)
    q = np.asarray(q_WB, dtype=np.float64)
    J = _pose_jacobian(K, T_B_C, corners_W, p, q)
    JtJ_inv = np.linalg.inv(J.T @ J)
    T_WC = camera_pose(p, q, T_B_C)
    uv = project(K, T_WC, corners_W)
    Jc = np.zeros((2 * len(uv), N_CONSIDER))
    Jc[0::2, 0] = -(uv[:, 0] - K[0, 2]) / K[0, 0]  # the pose moves against the intrinsics
    Jc[1::2, 1] = -(uv[:, 1] - K[1, 2]) / K[1, 1]
    Jc[0::2, 2] = -1.0
    Jc[1::2, 3] = -1.0
    if shape_modes is not None:
        h = 1e-4  # [m]: the projection is smooth in the height; central differences
        for j in range(3):
            up = corners_W.copy()
            up[:, 2] += h * shape_modes[:, j]
            down = corners_W.copy()
            down[:, 2] -= h * shape_modes[:, j]
            Jc[:, 4 + j] = (project(K, T_WC, up) - project(K, T_WC, down)).ravel() / (2 * h)
    return sigma_px**2 * JtJ_inv, JtJ_inv @ J.T @ Jc


def consider_jacobians(
    K: FloatArray, T_B_C: FloatArray, board: BoardConfig, poses: VisionPoses
) -> FloatArray:
    """``G`` (F, 6, 7) of :func:`pnp_pose_jacobians` for every found pose (NaN elsewhere)."""
    corners_W = board_corners_W(board)
    modes = board_shape_modes(board, corners_W)
    out = np.full((len(poses.timestamps_ns), 6, N_CONSIDER), np.nan)
    for j in np.flatnonzero(poses.found):
        p, q = poses.p_WB[j], poses.q_WB[j]
        out[j] = pnp_pose_jacobians(K, T_B_C, corners_W, p, q, 1.0, modes)[1]
    return out
