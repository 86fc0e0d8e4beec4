"""End to end with Blender: rendered frames → detect stage → body poses match the truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.files.visionfiles import read_poses
from pipeline.geometry import quat_angle_rad
from pipeline.stages.detect import detect_run
from tests.renderutil import looking_at_board, pose_run, render_cli

pytestmark = [pytest.mark.bpy, pytest.mark.slow]


def test_rendered_frames_give_true_body_poses(cfg: Config, tmp_path: Path) -> None:
    poses = [
        looking_at_board(cfg, (0.0, 0.0, 0.0), 2.5),
        looking_at_board(cfg, (8.0, -5.0, 40.0), 2.2, (0.1, -0.05, 0.0)),
        looking_at_board(cfg, (-6.0, 10.0, 75.0), 2.8),  # each yaw within 90° of the last
    ]
    run = pose_run(tmp_path / "run", cfg, poses)
    proc = render_cli("--run", str(run), "--preset", "test")
    assert proc.returncode == 0, proc.stderr
    res = detect_run(run, progress=False)
    assert res.n_found == 3, read_poses(run / "vision" / "poses.csv").reason
    got = read_poses(run / "vision" / "poses.csv")
    for k, (p_W, q_WB) in enumerate(poses):
        # 320 x 180 frames (squares of about 15 px): centimetre-level poses.
        assert np.linalg.norm(got.p_WB[k] - p_W) < 0.03
        assert quat_angle_rad(got.q_WB[k], q_WB) < 0.01
        assert got.reproj_rms_px[k] < 0.5
