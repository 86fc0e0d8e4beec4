"""Camera calibration from views of the board (paper §4): the views and the OpenCV fit (pure).

The calibrate stage (:mod:`pipeline.stages.calibrate`) renders the views and writes
``calibration.yaml``; this module only computes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.board import board_corners_W
from pipeline.camera import intrinsics
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.geometry import FloatArray
from pipeline.vision.detect import detect_board
from pipeline.vision.synthetic import sample_views

#: the paper's fit: distortion fixed to zero (a virtual camera has none)
ZERO_DISTORTION_FLAGS = (
    cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3
)
#: Levenberg-Marquardt's stop: 100 steps, or a relative parameter change under 1e-10 (1e-12 gave
#: the same bits on 70 views at 2.5 x the time: its last steps only chase round-off)
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)


@dataclass(frozen=True)
class Fit:
    """One ``calibrateCamera`` result."""

    K: FloatArray  # (3, 3) [px]
    dist: FloatArray  # (5,) k1 k2 p1 p2 k3
    rms_px: float  # OpenCV's RMS reprojection error [px]
    #: σ of f_x, f_y, c_x, c_y [px] from the fit's covariance (OpenCV's stdDeviationsIntrinsics:
    #: the Gauss-Newton (JᵀJ)⁻¹ scaled by the residual variance)
    K_std_px: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    #: the covariance (4, 4) [px²] of f_x, f_y, c_x, c_y (:func:`intrinsics_covariance`: f_x and
    #: f_y are strongly correlated in a fit), the target's own error included; without it, its
    #: diagonal is ``K_std_px²``
    K_cov_px2: FloatArray = dataclasses.field(default_factory=lambda: np.zeros((4, 4)))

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
    n_used: int  # views in which every inner corner was found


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
    corners_px: list[FloatArray], corners_W: FloatArray, size: tuple[int, int], flags: int,
    target_std_m: float = 0.0,
) -> Fit:  # fmt: skip
    """``cv2.calibrateCameraExtended`` on per-view corners (each (N, 2) [px]) of the planar
    board (its plane z = 0): K, distortion, RMS, the σ of the four intrinsics and their
    covariance (:func:`intrinsics_covariance`, the target's own error of σ ``target_std_m``
    [m] included)."""
    obj = [np.asarray(corners_W, np.float32).reshape(-1, 1, 3)] * len(corners_px)
    img = [np.asarray(c, np.float32).reshape(-1, 1, 2) for c in corners_px]
    rms, K, dist, rvecs, tvecs, std, _, _ = cv2.calibrateCameraExtended(
        obj, img, size, np.eye(3), np.zeros(5), flags=flags, criteria=_CRITERIA
    )
    k_std = tuple(float(v) for v in np.asarray(std, np.float64).ravel()[:4])
    K_fit: FloatArray = np.asarray(K, np.float64)
    dist_fit: FloatArray = np.asarray(dist, np.float64).ravel()[:5]
    views = [(o, i, r, t) for o, i, r, t in zip(obj, img, rvecs, tvecs)]
    cov = intrinsics_covariance(views, K_fit, dist_fit, free_distortion=flags == 0,
                                target_std_m=target_std_m)  # fmt: skip
    return Fit(K_fit, dist_fit, float(rms), k_std, cov)  # type: ignore[arg-type]


def intrinsics_covariance(
    views: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], K: FloatArray,
    dist: FloatArray, *, free_distortion: bool, target_std_m: float = 0.0,
) -> FloatArray:  # fmt: skip
    """The covariance (4, 4) [px²] of a fit's f_x, f_y, c_x, c_y: the corners' noise
    ``σ² M⁻¹`` plus the target's own error ``σ_t² M⁻¹ B Bᵀ M⁻¹``, the intrinsics' block,
    marginalised over every view's pose (and the distortion where it is estimated).

    ``views``: (board points, their detected pixels, rvec, tvec) of each view at the fit.
    ``J`` is built from ``cv2.projectPoints``' Jacobian; each view's 6 pose columns are
    eliminated (Schur complement), so the intrinsics' information is
    ``M = Σ_v J_kᵀ P_v J_k``, ``P_v = I − J_e (J_eᵀ J_e)⁻¹ J_eᵀ``; ``σ²`` is the residual
    variance over the observations' degrees of freedom. Without the target term its diagonal is
    OpenCV's ``stdDeviationsIntrinsics``²; the off-diagonal terms are what OpenCV does not
    return (a test holds both).

    The target term: a printed target's corners are off their nominal places by one error
    ``δX`` (in its plane, σ ``target_std_m`` [m] a coordinate) that every view sees, so it does
    not average down with the views as the corners' noise does; through ``J_X = ∂uv/∂X`` of
    each view it moves the fit by ``A δX``, ``A = M⁻¹ B``, ``B = Σ_v J_kᵀ P_v J_X``, and leaves
    ``Σ_v ‖P_v (J_X − J_k A)‖²`` σ_t² in the residuals, which is taken out of the noise's σ²
    (the residuals of a fit to such a target are mostly the target's).
    """
    n_k = 9 if free_distortion else 4  # fx fy cx cy (k1 k2 p1 p2 k3)
    info = np.zeros((n_k, n_k))
    moved: list[tuple[FloatArray, FloatArray, FloatArray]] = []  # each view's J_k, P J_k, P J_X
    sq, n_obs = 0.0, 0
    for o, i, r, t in views:
        proj, jac64 = cv2.projectPoints(o, r, t, K, dist)
        jac: FloatArray = np.asarray(jac64, np.float64)
        Je, Jk = jac[:, 0:6], jac[:, 6 : 6 + n_k]
        PJk = _residual_maker(Je, Jk)
        info += Jk.T @ PJk
        if target_std_m > 0.0:
            moved.append((Jk, PJk, _residual_maker(Je, _plane_jacobian(jac, np.asarray(r)))))
        res = (proj - np.asarray(i, np.float64)).ravel()
        sq, n_obs = sq + float(res @ res), n_obs + res.size
    dof = n_obs - n_k - 6 * len(views)
    if dof <= 0:
        return np.full((4, 4), np.nan)
    M_inv = np.linalg.inv(info)
    if not moved:
        return (sq / dof) * M_inv[:4, :4]
    A = M_inv @ sum(Jk.T @ PJX for Jk, _, PJX in moved)  # the fit's response to the target
    # the residuals hold what of the target's error the fit cannot absorb: only the rest is noise
    held = sum(float(np.sum((PJX - PJk @ A) ** 2)) for _, PJk, PJX in moved)
    noise_var = max(sq - target_std_m**2 * held, 0.0) / dof
    return (noise_var * M_inv + target_std_m**2 * (A @ A.T))[:4, :4]


def _residual_maker(Je: FloatArray, Y: FloatArray) -> FloatArray:
    """``P Y``, ``P = I − J_e (J_eᵀ J_e)⁻¹ J_eᵀ``: what of ``Y`` one view's pose cannot take."""
    return Y - Je @ np.linalg.solve(Je.T @ Je, Je.T @ Y)


def _plane_jacobian(jac: FloatArray, rvec: FloatArray) -> FloatArray:
    """``∂uv/∂X`` (2n, 2n) of a view's n board points moved in the board's plane (z = 0):
    ``∂uv/∂t R_CW``'s first two columns, point by point (``jac``: ``cv2.projectPoints``')."""
    R = cv2.Rodrigues(rvec)[0][:, :2]
    n = jac.shape[0] // 2
    dudt = jac[:, 3:6].reshape(n, 2, 3)
    JX = np.zeros((2 * n, 2 * n))
    for k in range(n):
        JX[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = dudt[k] @ R
    return JX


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
    target = cfg.vision.calibration.target_std_m
    fit = fit_intrinsics(found, corners_W, (W, H), ZERO_DISTORTION_FLAGS, target)
    free = fit_intrinsics(found, corners_W, (W, H), 0, target)
    K_true = intrinsics(cfg.camera, W, H).K
    return CalibrationResult(fit, free, K_true, W, H, len(images), len(found))
