"""Board pose from its detected corners: PnP, the planar and symmetric ambiguities, body pose.

The board lies at the world origin (README "Conventions"), so its corner coordinates are world
coordinates and PnP gives ``T_C_W`` directly. With rotation matrices throughout (replacing the
paper's hand-made axis flips and Euler angles, eqs. 13-16):

    T_W_C = inv(T_C_W),        T_W_B = T_W_C @ inv(T_B_C)        (camera → body extrinsics)

Two ambiguities are resolved here:

- **Planar twins.** A planar target admits two PnP minima (IPPE returns both). The one with the
  lower reprojection RMS wins; when the two are within ``ambiguity_ratio`` of each other and a
  prior is given, the one whose camera attitude is closer to the prior's wins.
- **180° symmetry.** The 8 x 6 board looks the same turned by π about z_W, so corner ``k`` and
  ``34 - k`` cannot be told apart and each pose has a twin with the camera turned by π about
  z_W, with identical reprojection error. With a prior the twin closer in attitude wins;
  without one the rule is: **the body's yaw lies in (-90°, 90°]**, i.e. the body x axis points
  along +x_W rather than -x_W (true at take-off; the detect stage then carries the prior).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.geometry import (
    FloatArray,
    quat_angle_rad,
    quat_to_euler321,
    rotmat_to_quat,
    transform,
    transform_inv,
)

#: OpenCV flags of the PnP methods compared in ``bench_detect``
METHODS = {
    "ippe": cv2.SOLVEPNP_IPPE,
    "iterative": cv2.SOLVEPNP_ITERATIVE,
    "sqpnp": cv2.SOLVEPNP_SQPNP,
}

_R_Z_PI = np.diag([-1.0, -1.0, 1.0])  # rotation by π about z_W
#: passes of the outlier rule (each drops what the last fit shows, then solves again)
OUTLIER_PASSES = 3


@dataclass(frozen=True)
class BoardPose:
    """Pose recovered from one frame."""

    T_W_C: FloatArray  # (4, 4) camera → world
    T_W_B: FloatArray  # (4, 4) body → world
    reproj_rms_px: float  # RMS over the corners used of the reprojection distance [px]
    method: str
    inliers: FloatArray | None = None  # (N,) bool: the corners the pose was solved from

    @property
    def p_WB(self) -> FloatArray:
        """Body position in the world (3,) [m]."""
        return self.T_W_B[:3, 3].copy()

    @property
    def q_WB(self) -> FloatArray:
        """Body attitude (4,) wxyz, w ≥ 0."""
        return rotmat_to_quat(self.T_W_B[:3, :3])


def reprojection_rms(
    corners_px: FloatArray,
    corners_W: FloatArray,
    K: FloatArray,
    dist: FloatArray,
    T_C_W: FloatArray,
) -> float:
    """RMS [px] over the points of the distance between ``corners_px`` and the reprojections."""
    return float(np.sqrt(np.mean(reprojection_residuals_px(corners_px, corners_W, K, dist,
                                                          T_C_W) ** 2)))  # fmt: skip


def reprojection_residuals_px(
    corners_px: FloatArray, corners_W: FloatArray, K: FloatArray, dist: FloatArray,
    T_C_W: FloatArray,
) -> FloatArray:  # fmt: skip
    """Distance (N,) [px] of each of ``corners_px`` from its reprojection under ``T_C_W``."""
    rvec, _ = cv2.Rodrigues(T_C_W[:3, :3])
    uv, _ = cv2.projectPoints(np.asarray(corners_W, np.float64), rvec, T_C_W[:3, 3], K, dist)
    return np.asarray(np.linalg.norm(uv.reshape(-1, 2) - corners_px, axis=1))


def outliers(residuals_px: FloatArray, min_px: float, ratio: float) -> FloatArray:
    """The corners (N,) bool whose residual exceeds ``max(min_px, ratio · median)``: a corner
    the detector put where the board is not (a leaf over it, a shadow's edge through it)."""
    r = np.asarray(residuals_px, float)
    return np.asarray(r > max(min_px, ratio * float(np.median(r))))


def pnp_candidates(
    corners_px: FloatArray, corners_W: FloatArray, K: FloatArray, dist: FloatArray | None,
    method: str,
) -> list[FloatArray]:  # fmt: skip
    """Candidate ``T_C_W`` (4, 4) of one PnP method: both IPPE twins (LM-refined), else one.

    Parameters
    ----------
    corners_px : (N, 2) [px] image points.
    corners_W : (N, 3) [m] matching world points (planar, z = 0).
    K : (3, 3) intrinsics; dist : distortion coefficients (None: zero).
    method : ``ippe`` (IPPE, both solutions, each refined by Levenberg-Marquardt),
        ``iterative`` (OpenCV's homography start + LM) or ``sqpnp``.
    """
    if method not in METHODS:
        raise ValueError(f"unknown PnP method {method!r} (choose from {', '.join(METHODS)})")
    obj = np.ascontiguousarray(corners_W, dtype=np.float64).reshape(-1, 1, 3)
    img = np.ascontiguousarray(corners_px, dtype=np.float64).reshape(-1, 1, 2)
    d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, d, flags=METHODS[method])
    out = []
    for r, t in zip(rvecs[:n], tvecs[:n]):
        if method == "ippe":
            r, t = cv2.solvePnPRefineLM(obj, img, K, d, r.copy(), t.copy())
        R, _ = cv2.Rodrigues(r)
        out.append(transform(R, np.asarray(t).ravel()))
    return out


def symmetric_twin(T_C_W: FloatArray) -> FloatArray:
    """The pose that sees the 180°-symmetric board identically: board turned by π about z_W.

    Corner ``k`` of one is corner ``N-1-k`` of the other; ``T_C_W' = T_C_W @ Rz(π)``.
    """
    T = np.array(T_C_W, dtype=np.float64)
    T[:3, :3] = T[:3, :3] @ _R_Z_PI
    return T


def _attitude_distance(T_W_C: FloatArray, prior_T_W_C: FloatArray) -> float:
    return float(quat_angle_rad(rotmat_to_quat(T_W_C[:3, :3]), rotmat_to_quat(prior_T_W_C[:3, :3])))


def body_pose(T_C_W: FloatArray, T_B_C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(T_W_C, T_W_B)`` of a PnP result ``T_C_W`` and the camera extrinsics ``T_B_C``."""
    T_W_C = transform_inv(T_C_W)
    return T_W_C, T_W_C @ transform_inv(T_B_C)


def solve_board_pose(
    corners_px: FloatArray,
    corners_W: FloatArray,
    K: FloatArray,
    T_B_C: FloatArray,
    *,
    dist: FloatArray | None = None,
    method: str = "ippe",
    prior_T_W_C: FloatArray | None = None,
    ambiguity_ratio: float = 1.5,
    outlier_min_px: float | None = None,
    outlier_ratio: float = 5.0,
    min_inlier_fraction: float = 0.6,
) -> BoardPose:
    """Body pose in the world from the board's corners (see the module docstring for the rules).

    With ``outlier_min_px``, the corners of :func:`outliers` of a fit are dropped and the pose
    solved again from the rest, up to :data:`OUTLIER_PASSES` times, while at least
    ``min_inlier_fraction`` of them remain: ``BoardPose.inliers`` says which were used, and
    its RMS is theirs.

    Parameters
    ----------
    corners_px : (N, 2) [px]
        Detected corners in :func:`pipeline.board.board_corners_W` order up to the 180°
        symmetry (``k`` or ``N-1-k``), as :func:`pipeline.vision.detect.detect_board` gives them.
    corners_W : (N, 3) [m]
        World coordinates of the corners.
    K : (3, 3) intrinsics [px]; T_B_C : (4, 4) camera → body.
    method : PnP method (``ippe``, ``iterative``, ``sqpnp``).
    prior_T_W_C : (4, 4), optional
        Predicted camera pose, to choose between twins.
    ambiguity_ratio : float
        Planar twins whose RMS are within this factor are decided by the prior.
    """
    corners_px = np.asarray(corners_px, dtype=np.float64)
    corners_W = np.asarray(corners_W, dtype=np.float64)
    d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)

    def fit(px: FloatArray, W: FloatArray) -> tuple[float, FloatArray]:
        cands = [(reprojection_rms(px, W, K, d, T), T) for T in
                 pnp_candidates(px, W, K, d, method)]  # fmt: skip
        cands.sort(key=lambda c: c[0])
        if (
            prior_T_W_C is not None
            and len(cands) > 1
            and cands[1][0] <= ambiguity_ratio * max(cands[0][0], 1e-9)
        ):
            return min(
                cands[:2], key=lambda c: _attitude_distance(transform_inv(c[1]), prior_T_W_C)
            )
        return cands[0]

    rms, T_C_W = fit(corners_px, corners_W)
    inliers = np.ones(len(corners_px), bool)
    for _ in range(OUTLIER_PASSES if outlier_min_px is not None else 0):
        residuals = reprojection_residuals_px(corners_px, corners_W, K, d, T_C_W)
        bad = outliers(residuals[inliers], float(outlier_min_px or 0.0), outlier_ratio)
        keep = inliers.copy()
        keep[np.flatnonzero(inliers)[bad]] = False
        if not bad.any() or keep.sum() < max(6, min_inlier_fraction * len(keep)):
            break
        inliers = keep
        rms, T_C_W = fit(corners_px[inliers], corners_W[inliers])
    twin = symmetric_twin(T_C_W)
    options = [body_pose(T_C_W, T_B_C), body_pose(twin, T_B_C)]
    if prior_T_W_C is not None:
        T_W_C, T_W_B = min(options, key=lambda o: _attitude_distance(o[0], prior_T_W_C))
    else:
        yaw_rad = float(quat_to_euler321(rotmat_to_quat(options[0][1][:3, :3]))[2])
        T_W_C, T_W_B = options[0] if -np.pi / 2 < yaw_rad <= np.pi / 2 else options[1]
    return BoardPose(T_W_C, T_W_B, rms, method, inliers)


def floor_pose(
    true_px: FloatArray, T_W_C_true: FloatArray, corners_W: FloatArray, K: FloatArray,
    dist: FloatArray | None, T_B_C: FloatArray, method: str = "ippe",
) -> BoardPose:  # fmt: skip
    """The **model's floor**: the pose :func:`solve_board_pose` gives on the true corners'
    image ``true_px`` (N, 2) [px] (a curled print's corners projected through the true camera
    ``T_W_C_true``, whose pose chooses between twins), solved with the model's planar
    ``corners_W``, ``K``, ``dist`` and the nominal ``T_B_C``.

    Its error against the truth is what the model misses (the print's shape, the calibration's
    error) with no image error; a vision pose against it is what the image and the detector
    cost. A print lifted by h everywhere puts a level camera's floor h too low.
    """
    return solve_board_pose(true_px, corners_W, K, T_B_C, dist=dist, method=method,
                            prior_T_W_C=T_W_C_true)  # fmt: skip
