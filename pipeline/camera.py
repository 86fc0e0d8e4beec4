"""Pinhole camera model and body→camera extrinsics (the rig); the board's geometry is
:mod:`pipeline.board`.

Intrinsics follow the OpenCV pixel convention: the centre of the top-left pixel is (0, 0), so the
principal point of a centred sensor is ``((W - 1) / 2, (H - 1) / 2)``. The sensor is fitted
horizontally (Blender's ``sensor_fit = 'HORIZONTAL'``): ``fx = fy = f_mm / sensor_width_mm * W``;
a 36 x 24 mm sensor rendered at 16:9 is cropped vertically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.config import CameraConfig
from pipeline.geometry import FloatArray, euler321_to_quat, quat_to_rotmat, transform


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in OpenCV pixel convention [px]."""

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int

    @property
    def K(self) -> FloatArray:
        """3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def intrinsics(camera: CameraConfig, width_px: int, height_px: int) -> Intrinsics:
    """Exact intrinsics of the configured camera rendered at ``width_px`` x ``height_px``.

    The vertical field of view follows from the horizontal fit; the frame must not be taller
    than the sensor allows (``H/W <= sensor_height/sensor_width``, checked for every preset by
    :meth:`pipeline.config.Config.validate`) or Blender would fit differently.
    """
    f_px = camera.focal_length_mm / camera.sensor_width_mm * width_px
    return Intrinsics(f_px, f_px, (width_px - 1) / 2.0, (height_px - 1) / 2.0, width_px, height_px)


def T_B_C(camera: CameraConfig) -> FloatArray:
    """4x4 transform mapping OpenCV camera coordinates to body coordinates."""
    roll, pitch, yaw = np.deg2rad(camera.R_B_C_euler321_deg)
    R = quat_to_rotmat(euler321_to_quat(roll, pitch, yaw))
    return transform(R, camera.p_B_C_m)


def T_B_C_mounted(camera: CameraConfig) -> FloatArray:
    """The camera as mounted: ``T_B_C @ T_err`` with the configured mount error (in C).

    Frames are rendered from it; the estimators and PnP use the nominal :func:`T_B_C`. With no
    mount error it is the nominal transform itself (the same array values).
    """
    T = T_B_C(camera)
    if not any(camera.mount_error_euler321_deg) and not any(camera.mount_error_m):
        return T
    roll, pitch, yaw = np.deg2rad(camera.mount_error_euler321_deg)
    return T @ transform(quat_to_rotmat(euler321_to_quat(roll, pitch, yaw)), camera.mount_error_m)


def rig_size(camera: CameraConfig) -> int:
    """How many cameras the rig has: cam0, a stereo partner, a forward camera
    (:func:`rig_T_B_C`)."""
    return 1 + int(camera.stereo_baseline_m > 0.0) + int(camera.forward_camera)


def rig_T_B_C(camera: CameraConfig, *, mounted: bool = True) -> list[FloatArray]:
    """The body-frame poses (4 x 4, OpenCV camera to body) of the rig's cameras, cam0 first:
    cam0 (:func:`T_B_C_mounted`, or the nominal :func:`T_B_C` with ``mounted=False``); with
    ``stereo_baseline_m`` its partner, ``T_B_C0 @ [I | (b, 0, 0)]`` (on cam0's right, the same
    orientation: a rectified pair); with ``forward_camera`` a forward-looking one at
    ``forward_p_B_C_m``, x_C to the body's right (-y_B), its optical axis along +x_B pitched
    down by ``forward_tilt_deg``, mounted exactly (cam0's mount error is its own and its
    partner's, which shares its bracket). Every camera has cam0's lens and sensor."""
    T0 = T_B_C_mounted(camera) if mounted else T_B_C(camera)
    out = [T0]
    if camera.stereo_baseline_m > 0.0:
        out.append(T0 @ transform(np.eye(3), [camera.stereo_baseline_m, 0.0, 0.0]))
    if camera.forward_camera:
        level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # x, y, z_C in B
        t = np.deg2rad(camera.forward_tilt_deg)
        pitch_down = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(t), np.sin(t)],
                               [0.0, -np.sin(t), np.cos(t)]])  # about x_C  # fmt: skip
        out.append(transform(level @ pitch_down, camera.forward_p_B_C_m))
    return out


def camera_pose(p_W: FloatArray, q_WB: FloatArray, T_BC: FloatArray) -> FloatArray:
    """Camera pose ``T_W_C = T_W_B @ T_B_C`` (4, 4) of the body pose ``p_W`` [m], ``q_WB`` (wxyz).

    The one place the body→camera chain is written: frames are rendered from it, synthetic and
    projected corners use it, and PnP inverts it (:func:`pipeline.vision.pnp.body_pose`).
    """
    return transform(quat_to_rotmat(np.asarray(q_WB)), np.asarray(p_W)) @ T_BC


def project(K: FloatArray, T_W_C: FloatArray, points_W: FloatArray) -> FloatArray:
    """Project world points (N, 3) [m] to pixels (N, 2) through camera pose ``T_W_C``.

    Points behind the camera project to NaN.
    """
    R_CW = T_W_C[:3, :3].T
    p_C = (np.asarray(points_W) - T_W_C[:3, 3]) @ R_CW.T
    uvw = p_C @ np.asarray(K).T
    uv = uvw[:, :2] / uvw[:, 2:3]
    uv[p_C[:, 2] <= 0] = np.nan
    return uv
