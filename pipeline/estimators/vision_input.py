"""Vision poses as the estimators consume them: ``vision/poses.csv``, read strictly.

One row per ``cam0`` frame, written by the vision stage (pipeline/vision/) with this header::

    #timestamp [ns],found,reason,detect_ms,pnp_ms,n_corners,reproj_rms_px,
    p_WB_x [m],p_WB_y [m],p_WB_z [m],q_WB_w [],q_WB_x [],q_WB_y [],q_WB_z []

``found`` is 0/1; the pose is the BODY pose in the world frame (already through the camera
extrinsics) and NaN where the board was not found. A frame's timestamp is the instant its pose
was taken from (DESIGN "Data flow"), so estimators apply a pose at that timestamp; the detection
latency (``detect_ms + pnp_ms``) is reported, not simulated.

:func:`synthesize_vision_poses` makes the same file from ground truth plus noise, for unit tests
and for ``evaluate --vision synthetic`` while no rendered frames exist; the report says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.camera import T_B_C, board_corners_W, intrinsics, project
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.geometry import (
    FloatArray,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_to_rotmat,
    transform,
)
from pipeline.rundir import GroundTruth, check_timestamps, write_text_atomic

POSES_HEADER = (
    "#timestamp [ns]", "found", "reason", "detect_ms", "pnp_ms", "n_corners", "reproj_rms_px",
    "p_WB_x [m]", "p_WB_y [m]", "p_WB_z [m]",
    "q_WB_w []", "q_WB_x []", "q_WB_y []", "q_WB_z []",
)  # fmt: skip


@dataclass(frozen=True)
class VisionPoses:
    """Per-frame output of the vision stage (one entry per ``cam0`` frame)."""

    timestamps_ns: np.ndarray  # (F,) int64, strictly increasing
    found: np.ndarray  # (F,) bool
    reason: tuple[str, ...]  # (F,) "ok" or why the board was not found
    detect_ms: FloatArray  # (F,) detection time [ms] (NaN if not measured)
    pnp_ms: FloatArray  # (F,) PnP time [ms] (NaN if not run)
    n_corners: np.ndarray  # (F,) int, corners found
    reproj_rms_px: FloatArray  # (F,) PnP reprojection RMS [px] (NaN if not found)
    p_WB: FloatArray  # (F, 3) body position in W [m], NaN if not found
    q_WB: FloatArray  # (F, 4) body attitude wxyz, NaN if not found

    @property
    def n_found(self) -> int:
        return int(np.count_nonzero(self.found))


def read_vision_poses(path: Path) -> VisionPoses:
    """Read ``vision/poses.csv`` (InputError if missing, malformed or unsorted)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if not lines or lines[0].split(",") != list(POSES_HEADER):
        raise InputError(f"{path}: expected header {','.join(POSES_HEADER)}")
    rows = [ln.split(",") for ln in lines[1:]]
    for n, r in enumerate(rows, start=2):
        if len(r) != len(POSES_HEADER):
            raise InputError(
                f"{path}: line {n}: expected {len(POSES_HEADER)} columns, found {len(r)}"
            )
    try:
        t = np.array([int(r[0]) for r in rows], dtype=np.int64)
        found = np.array([int(r[1]) for r in rows], dtype=np.int64)
        num = np.array([[float(x) for x in (r[3:5] + r[6:])] for r in rows]).reshape(-1, 10)
        n_corners = np.array([int(r[5]) for r in rows], dtype=np.int64)
    except ValueError as e:
        raise InputError(f"{path}: non-numeric value ({e})") from None
    if np.any((found != 0) & (found != 1)):
        raise InputError(f"{path}: 'found' must be 0 or 1")
    check_timestamps(t, path)
    f = found.astype(bool)
    pose = num[:, 3:10]
    if np.any(~np.isfinite(pose[f])):
        raise InputError(f"{path}: a found frame has a non-finite pose")
    q = pose[:, 3:7].copy()
    q[f] = quat_normalize(q[f])
    reason = tuple(r[2].strip() for r in rows)
    return VisionPoses(t, f, reason, num[:, 0], num[:, 1], n_corners, num[:, 2], pose[:, 0:3], q)


def format_vision_poses(poses: VisionPoses) -> str:
    """CSV text of ``poses`` in the ``vision/poses.csv`` layout (round-trip float precision)."""
    out = [",".join(POSES_HEADER)]
    for k in range(len(poses.timestamps_ns)):
        vals = [poses.detect_ms[k], poses.pnp_ms[k]]
        tail = [poses.reproj_rms_px[k], *poses.p_WB[k], *poses.q_WB[k]]
        out.append(
            ",".join(
                [str(int(poses.timestamps_ns[k])), str(int(poses.found[k])), poses.reason[k]]
                + [repr(float(v)) for v in vals]
                + [str(int(poses.n_corners[k]))]
                + [repr(float(v)) for v in tail]
            )
        )
    return "\n".join(out) + "\n"


def write_vision_poses(path: Path, poses: VisionPoses) -> None:
    """Write ``poses`` atomically in the ``vision/poses.csv`` layout."""
    write_text_atomic(Path(path), format_vision_poses(poses))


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
    this is an idealised detector. Timings are NaN (nothing was detected).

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
    T_BC = T_B_C(cfg.camera)
    corners_W = board_corners_W(cfg.board)
    n = len(idx)
    found = np.zeros(n, dtype=bool)
    p = np.full((n, 3), np.nan)
    q = np.full((n, 4), np.nan)
    m = sv.image_margin_px
    for j, k in enumerate(idx):
        T_WC = transform(quat_to_rotmat(gt.q_WB[k]), gt.p_W[k]) @ T_BC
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
            p[j] = gt.p_W[k] + noise_p
            q[j] = quat_normalize(quat_mul(gt.q_WB[k], quat_from_rotvec(noise_q)))
    nan = np.full(n, math.nan)
    n_corners = np.where(found, len(corners_W), 0)
    reason = tuple("ok" if f else "not_in_view" for f in found)
    return VisionPoses(
        np.asarray(frame_timestamps_ns, dtype=np.int64).copy(), found, reason, nan, nan.copy(),
        n_corners, nan.copy(), p, q,
    )  # fmt: skip
