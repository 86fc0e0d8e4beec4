"""Detected board corners against the ground truth projected through the true camera.

The truth of a frame is the board's inner corners projected with the true intrinsics, the true
lens (OpenCV radial-tangential) and the camera pose the frame was rendered from (mounted
camera, at the exposure centre). Per corner the error is the distance [px]; per frame the
**pattern scale** is the modulus of the complex least-squares similarity ``d - d̄ = a (p - p̄)``
between detected ``d`` and projected ``p`` corners (rotation allowed, translation removed), so
``|a| - 1`` is the scale error that PnP reads as a depth error (``ΔZ / Z ≈ -(|a| - 1)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.geometry import FloatArray


@dataclass(frozen=True)
class CornerErrors:
    """Corner errors over the frames where the board was found."""

    n_frames: int
    mean_px: float  # mean corner distance
    rms_px: float
    p95_px: float
    scale_error_pct: float  # mean over frames of (|a| - 1), in %
    scale_error_std_pct: float  # its standard deviation over frames


def project_corners(
    K: FloatArray, dist: FloatArray, T_W_C: FloatArray, corners_W: FloatArray
) -> FloatArray:
    """Corners ``corners_W`` (N, 3) [m] in the image [px] (N, 2) of camera ``T_W_C``, lens
    ``dist`` (k1 k2 p1 p2 k3)."""
    T_C_W = np.linalg.inv(T_W_C)
    rvec, _ = cv2.Rodrigues(T_C_W[:3, :3])
    uv, _ = cv2.projectPoints(
        np.asarray(corners_W, np.float64), rvec, T_C_W[:3, 3], K, np.asarray(dist, np.float64)
    )
    return np.asarray(uv, np.float64).reshape(-1, 2)


def pattern_scale(detected_px: FloatArray, truth_px: FloatArray) -> float:
    """``|a|`` of the least-squares similarity ``d - d̄ = a (p - p̄)`` (module docstring)."""
    d = detected_px[:, 0] + 1j * detected_px[:, 1]
    p = truth_px[:, 0] + 1j * truth_px[:, 1]
    d, p = d - d.mean(), p - p.mean()
    return float(abs(np.vdot(p, d) / np.vdot(p, p).real))


def corner_errors(
    detected_px: Mapping[int, FloatArray], truth_px: Mapping[int, FloatArray]
) -> CornerErrors:
    """Errors of the frames in ``detected_px`` (timestamp → (N, 2)) against ``truth_px``."""
    keys = [t for t in detected_px if t in truth_px]
    if not keys:
        nan = float("nan")
        return CornerErrors(0, nan, nan, nan, nan, nan)
    dist = np.concatenate(
        [np.linalg.norm(detected_px[t] - truth_px[t], axis=1) for t in keys]
    )  # fmt: skip
    scale = np.array([pattern_scale(detected_px[t], truth_px[t]) - 1.0 for t in keys]) * 100
    return CornerErrors(
        len(keys), float(dist.mean()), float(np.sqrt(np.mean(dist**2))),
        float(np.percentile(dist, 95)), float(scale.mean()),
        float(scale.std(ddof=1)) if len(keys) > 1 else 0.0,
    )  # fmt: skip
