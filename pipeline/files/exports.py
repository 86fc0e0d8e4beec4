"""A rendered run in the formats other vision tools read: Kalibr yamls, TUM, annotations.

Written beside the EuRoC folders of a dataset flight (docs/datasets.md "Exports"):

- ``kalibr/camchain.yaml``: ``cam0`` (and each further camera of the rig, with ``T_cn_cnm1``)
  with ``camera_model`` (pinhole), ``intrinsics`` ``[fu, fv,
  pu, pv]`` [px], ``distortion_model`` (radtan), ``distortion_coeffs`` ``[k1, k2, r1, r2]``,
  ``resolution``, ``T_cam_imu`` (IMU → camera, the camera as mounted: the truth),
  ``timeshift_cam_imu`` [s] (``t_imu = t_cam + shift``, Kalibr's sign) and ``rostopic``;
- ``kalibr/imu.yaml``: the four noise densities and random walks, ``update_rate`` and
  ``rostopic`` (Kalibr's ``imu.yaml``; continuous-time densities: σ_discrete = density · √rate);
- ``kalibr/target.yaml``: the checkerboard (``targetCols`` × ``targetRows`` inner corners,
  ``colSpacingMeters``, ``rowSpacingMeters``);
- ``tum/groundtruth.tum``: the body pose for evo (``evo_ape tum``), time in seconds;
- ``annotations/corners.csv``: every inner corner of the board projected into every frame through
  the true camera (the pose the frame was rendered from, the true K and lens), with visibility;
- ``annotations/camera_poses.csv``: that camera pose ``T_W_C`` (OpenCV axes) per frame.

The frames' metric depth is ``mav0/depth0/data/<ns>.exr`` (channel ``Z``) already.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pipeline.board import board_corners_true_W
from pipeline.camera import rig_T_B_C
from pipeline.config import Config
from pipeline.files.atomic import write_text_atomic, write_yaml_atomic
from pipeline.files.renderplan import RenderPlan, camera_sensor_yaml
from pipeline.files.rundir import format_rows, read_groundtruth
from pipeline.files.tum import format_tum
from pipeline.geometry import FloatArray, rotmat_to_quat, transform_inv
from pipeline.vision.corner_error import project_corners

IMU_TOPIC = "/imu0"
CORNERS_HEADER = ("#timestamp [ns]", "corner_id []", "u [px]", "v [px]", "in_front []",
                  "visible []")  # fmt: skip
CAMERA_POSE_HEADER = ("#timestamp [ns]", "p_W_C_x [m]", "p_W_C_y [m]", "p_W_C_z [m]",
                      "q_W_C_w []", "q_W_C_x []", "q_W_C_y []", "q_W_C_z []")  # fmt: skip


def cam_topic(camera: int) -> str:
    """The ROS topic of camera ``camera`` of the rig's images (``/cam0/image_raw``, ...)."""
    return f"/cam{int(camera)}/image_raw"


def kalibr_camchain(plan: RenderPlan) -> dict[str, Any]:
    """Kalibr ``camchain.yaml`` of a rendered run (the true cameras: what they were rendered
    with): ``cam0`` and each further camera of the rig (``cam1``, ...), which also carries
    ``T_cn_cnm1``, the transform from the previous camera's frame to its own (a stereo pair's
    baseline is its translation's length)."""
    rig = rig_T_B_C(plan.cfg.camera)
    overlaps = {0: [1], 1: [0]} if plan.cfg.camera.stereo_baseline_m > 0.0 else {}  # a pair
    chain: dict[str, Any] = {}
    for k, T_B_Ck in enumerate(rig):
        cam = camera_sensor_yaml(plan.cfg, plan.intrinsics, k)
        k3 = float(cam["distortion_k3"])
        entry = {
            "camera_model": "pinhole",
            "intrinsics": [float(v) for v in cam["intrinsics"]],
            "distortion_model": "radtan",
            "distortion_coeffs": [float(v) for v in cam["distortion_coefficients"]],
            "resolution": [int(v) for v in cam["resolution"]],
            "T_cam_imu": transform_inv(T_B_Ck).tolist(),
            "timeshift_cam_imu": float(cam["timeshift_cam_imu"]),
            "rostopic": cam_topic(k),
            "cam_overlaps": overlaps.get(k, []),
            **({"comment": f"radtan has no k3; the lens has k3 = {k3!r}"} if k3 else {}),
        }
        if k:
            entry["T_cn_cnm1"] = (transform_inv(T_B_Ck) @ rig[k - 1]).tolist()
        chain[f"cam{k}"] = entry
    return chain


def kalibr_imu(cfg: Config) -> dict[str, Any]:
    """Kalibr ``imu.yaml``: continuous-time noise densities and bias random walks."""
    rate = cfg.sim.rate_hz
    s = cfg.sensors
    return {
        "accelerometer_noise_density": float(s.accel.noise_std / np.sqrt(rate)),  # [m/s^2/√Hz]
        "accelerometer_random_walk": float(s.accel.bias_drift),  # [m/s^3/√Hz]
        "gyroscope_noise_density": float(s.gyro.noise_std / np.sqrt(rate)),  # [rad/s/√Hz]
        "gyroscope_random_walk": float(s.gyro.bias_drift),  # [rad/s^2/√Hz]
        "rostopic": IMU_TOPIC,
        "update_rate": float(rate),
    }


def kalibr_target(cfg: Config) -> dict[str, Any]:
    """Kalibr ``target.yaml`` of the board (a checkerboard of inner corners)."""
    cols, rows = cfg.board.inner_corners
    return {
        "target_type": "checkerboard",
        "targetCols": int(cols),
        "targetRows": int(rows),
        "rowSpacingMeters": float(cfg.board.square_m),
        "colSpacingMeters": float(cfg.board.square_m),
    }


def corner_annotations(plan: RenderPlan) -> tuple[np.ndarray, FloatArray]:
    """Per frame and corner: (timestamps (M,), rows (M, 5): id, u, v, in front, visible).

    ``in_front``: the corner is in front of the camera; ``visible``: it is in front and inside
    the image (``-0.5 ≤ u < W - 0.5``, the same for v; nothing in the world occludes the board).
    """
    corners_W = board_corners_true_W(plan.cfg.board)
    dist = np.asarray(plan.cfg.camera.distortion_k1_k2_p1_p2_k3, float)
    W, H = plan.intrinsics.width_px, plan.intrinsics.height_px
    n = len(corners_W)
    t_out, rows = [], []
    for f in plan.frames:
        uv = project_corners(plan.intrinsics.K, dist, f.T_W_C, corners_W)
        z_C = (transform_inv(f.T_W_C) @ np.c_[corners_W, np.ones(n)].T)[2]
        front = z_C > 0.0
        inside = (
            (uv[:, 0] >= -0.5) & (uv[:, 0] < W - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < H - 0.5)
        )
        t_out.append(np.full(n, f.timestamp_ns, np.int64))
        rows.append(np.c_[np.arange(n), uv, front, front & inside])
    return np.concatenate(t_out), np.vstack(rows)


def camera_poses(plan: RenderPlan) -> tuple[np.ndarray, FloatArray]:
    """(timestamps, (N, 7) p_W_C [m] and q_W_C wxyz) of the pose each frame was rendered from."""
    t = np.array([f.timestamp_ns for f in plan.frames], np.int64)
    rows = [np.r_[f.T_W_C[:3, 3], rotmat_to_quat(f.T_W_C[:3, :3])] for f in plan.frames]
    return t, np.asarray(rows)


def write_exports(plan: RenderPlan, out: Path) -> list[Path]:
    """Write every export of the rendered run of ``plan`` under ``out``; the files written."""
    cfg = plan.cfg
    files = {
        out / "kalibr" / "camchain.yaml": kalibr_camchain(plan),
        out / "kalibr" / "imu.yaml": kalibr_imu(cfg),
        out / "kalibr" / "target.yaml": kalibr_target(cfg),
    }
    for path, data in files.items():
        write_yaml_atomic(path, data)
    gt = read_groundtruth(plan.paths)
    tum = out / "tum" / "groundtruth.tum"
    write_text_atomic(tum, format_tum(gt.timestamps_ns, gt.p_W, gt.q_WB))
    corners = out / "annotations" / "corners.csv"
    t, rows = corner_annotations(plan)
    write_text_atomic(corners, _format_int_columns(CORNERS_HEADER, t, rows, ints=(0, 3, 4)))
    poses = out / "annotations" / "camera_poses.csv"
    t, rows = camera_poses(plan)
    write_text_atomic(poses, format_rows(CAMERA_POSE_HEADER, t, rows))
    board = out / "annotations" / "board_corners.csv"
    write_text_atomic(board, board_corners_csv(cfg))
    return [*files, tum, corners, poses, board]


def board_corners_csv(cfg: Config) -> str:
    """``annotations/board_corners.csv``: each inner corner's id and its world position [m] on
    the print's true surface (a curled sheet's corners lie above z = 0)."""
    lines = ["corner_id [],p_W_x [m],p_W_y [m],p_W_z [m]"]
    for k, p in enumerate(board_corners_true_W(cfg.board)):
        lines.append(",".join([str(k), *(repr(float(v)) for v in p)]))
    return "\n".join(lines) + "\n"


def _format_int_columns(
    header: tuple[str, ...], t_ns: np.ndarray, values: FloatArray, ints: tuple[int, ...]
) -> str:
    """CSV text with the columns ``ints`` of ``values`` as integers, the others as repr floats."""
    lines = [",".join(header)]
    for t, row in zip(t_ns, values):
        cells = [str(int(v)) if j in ints else repr(float(v)) for j, v in enumerate(row)]
        lines.append(",".join([str(int(t)), *cells]))
    return "\n".join(lines) + "\n"
