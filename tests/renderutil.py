"""Helpers of the render tests: small run directories of chosen poses, corner detection."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from pipeline.board import board_corners_true_W
from pipeline.camera import T_B_C
from pipeline.config import Config
from pipeline.files.renderplan import write_pose_run
from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
from pipeline.geometry import FloatArray, euler321_to_quat, quat_to_rotmat

ROOT = Path(__file__).resolve().parent.parent
#: the board drawn as its mesh of squares (exact edges), not as an image
MESH_BOARD = {"board_texels_per_square": 0, "texture_interpolation": "Linear"}
#: the ``test`` preset's drawing before it took the board image (4 samples of the mesh board),
#: for tests that measure edges: a blur's width, a rolling shutter's lean, a lens's p1 and p2
MESH_4_SAMPLES = {"samples": 4, **MESH_BOARD}


def looking_at_board(
    cfg: Config, euler321_deg: tuple[float, float, float], distance_m: float,
    target_W: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Body pose ``(p_W, q_WB)`` with attitude ``euler321_deg`` whose camera's optical axis
    passes through ``target_W`` at ``distance_m``."""
    q_WB = euler321_to_quat(*np.deg2rad(euler321_deg))
    T_W_C = np.eye(4)
    T_W_C[:3, :3] = quat_to_rotmat(q_WB) @ T_B_C(cfg.camera)[:3, :3]
    c_W = np.asarray(target_W) - distance_m * T_W_C[:3, 2]
    p_W = c_W - quat_to_rotmat(q_WB) @ T_B_C(cfg.camera)[:3, 3]
    return p_W, q_WB


def pose_run(run_dir: Path, cfg: Config, poses: list[tuple[FloatArray, FloatArray]],
             cycles_seed: int = 1234) -> Path:  # fmt: skip
    """Write a run directory with one frame per pose; returns it."""
    p = np.array([pq[0] for pq in poses])
    q = np.array([pq[1] for pq in poses])
    write_pose_run(run_dir, cfg, p, q, cycles_seed=cycles_seed)
    return run_dir


def render_only(paths: RunPaths, frames: slice) -> None:
    """Leave only ``frames`` of a pose run in its camera index: the renderer draws those alone,
    and the ground truth's other poses stay the exposure's motion (a blur, a read-out)."""
    t_ns = read_cam_index(paths.cam)[0]
    write_cam_index(paths.cam, t_ns[frames])


def render_cli(*args: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
    """Run ``python -m blender.render ARGS`` in a subprocess (text output captured)."""
    return subprocess.run(
        [sys.executable, "-m", "blender.render", "--no-progress", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=timeout_s,
    )  # fmt: skip


def detect_corners(png: Path, pattern: tuple[int, int]) -> FloatArray | None:
    """Chessboard inner corners (N, 2) [px] refined with cornerSubPix, or None."""
    gray = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    found, corners = cv2.findChessboardCorners(
        gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    refined = cv2.cornerSubPix(gray, corners, (4, 4), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def match_orderings(
    detected: FloatArray, truth: FloatArray, pattern: tuple[int, int]
) -> FloatArray:
    """``detected - truth`` for the grid labelling with the smallest error.

    OpenCV lists the corners row by row but may start from any corner of the grid (the 7 x 5
    board looks the same turned by 180°), so the four labellings of the grid are tried. Which
    way up the board is seen is checked separately, from the colour of its squares.
    """
    cols, rows = pattern
    grid = detected.reshape(rows, cols, 2)
    options = [grid, grid[::-1], grid[:, ::-1], grid[::-1, ::-1]]
    return min((g.reshape(-1, 2) - truth for g in options), key=lambda d: float(np.sum(d**2)))


def board_truth_px(cfg: Config, K: FloatArray, T_W_C: FloatArray) -> FloatArray:
    """Ground-truth inner corners projected to pixels (N, 2)."""
    from pipeline.camera import project

    return project(K, T_W_C, board_corners_true_W(cfg.board))  # on the print's true surface


def render_down(scene, cfg: Config, tmp_path: Path, eye, samples: int = 8, size=(96, 54)):
    """Linear RGB (H, W, 3) and depth [m] of a view straight down from ``eye`` (x, y, z) [m]
    of an opened world ``scene`` (bpy in this process), the `test` preset at ``samples`` and
    ``size`` (width, height) [px]."""
    import dataclasses

    import bpy

    from blender.render import (
        apply_camera,
        apply_preset,
        blender_camera_pose,
        read_combined_pass,
        read_depth_pass,
    )
    from blender.scene import CAMERA_NAME

    preset = dataclasses.replace(cfg.render.presets["test"], width_px=size[0], height_px=size[1],
                                 samples=samples, depth=True)  # fmt: skip
    apply_preset(scene, preset, threads=2, fps=100.0)
    cam = scene.objects[CAMERA_NAME]
    apply_camera(cam, cfg.camera)
    from pipeline.vision.synthetic import look_at_T_W_C

    T_W_C = look_at_T_W_C(list(eye), [eye[0], eye[1], 0.0], 0.0)
    cam.location, cam.rotation_quaternion = blender_camera_pose(T_W_C)
    s = scene.render.image_settings
    s.media_type, s.file_format, s.color_depth = "MULTI_LAYER_IMAGE", "OPEN_EXR_MULTILAYER", "32"
    bpy.ops.render.render(write_still=False)
    path = tmp_path / "view.exr"
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    return read_combined_pass(path), read_depth_pass(path)
