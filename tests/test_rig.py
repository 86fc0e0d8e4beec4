"""More cameras on the body (camera.stereo_baseline_m, camera.forward_camera): their mounts, the
Kalibr camchain of the rig, and rendered frames that agree with what is exported."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from pipeline.board import board_corners_W
from pipeline.camera import rig_T_B_C
from pipeline.config import load_config
from pipeline.geometry import transform_inv

RIG = {"camera": {"stereo_baseline_m": 0.12, "forward_camera": True},
       "board": {"curl_m": 0.0, "sag_m": 0.0, "waviness_m": 0.0},
       "sim": {"altitude_m": 1.6}, "imaging": {"enabled": False}}  # fmt: skip


def test_the_rigs_mounts():
    cam = load_config(overrides=RIG).camera
    down, stereo, forward = rig_T_B_C(cam)
    np.testing.assert_allclose(down, rig_T_B_C(load_config().camera)[0])  # cam0 as it was
    np.testing.assert_allclose(stereo[:3, :3], down[:3, :3])  # a rectified pair
    np.testing.assert_allclose(stereo[:3, 3] - down[:3, 3], down[:3, 0] * 0.12)  # along x_C0
    tilt = np.radians(cam.forward_tilt_deg)
    np.testing.assert_allclose(forward[:3, 2], [np.cos(tilt), 0.0, -np.sin(tilt)], atol=1e-12)
    np.testing.assert_allclose(forward[:3, 0], [0.0, -1.0, 0.0], atol=1e-12)  # x_C: the right
    np.testing.assert_allclose(forward[:3, 3], cam.forward_p_B_C_m)
    for T in (down, stereo, forward):
        R = T[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
    assert len(rig_T_B_C(load_config().camera)) == 1  # by default: cam0 alone


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory):
    """A hover at 1.6 m with the stereo pair and the forward camera (the vehicle drawn: the
    forward camera must not see it): one frame at ``test``."""
    from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
    from pipeline.stages.simulate import simulate

    run = tmp_path_factory.mktemp("rig") / "hover"
    simulate(load_config(overrides=RIG), "hover", run, 0.2, progress=False)
    cam = RunPaths(run).cam
    write_cam_index(cam, read_cam_index(cam)[0][[1]])
    return run


def test_the_camchain_holds_the_rig(rig_run):
    from pipeline.files.exports import kalibr_camchain
    from pipeline.files.renderplan import plan_render

    chain = kalibr_camchain(plan_render(rig_run, "test"))
    assert list(chain) == ["cam0", "cam1", "cam2"]
    assert "T_cn_cnm1" not in chain["cam0"]
    T10 = np.array(chain["cam1"]["T_cn_cnm1"])
    np.testing.assert_allclose(T10[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T10[:3, 3], [-0.12, 0.0, 0.0], atol=1e-12)  # the baseline
    for k in (1, 2):  # each T_cn_cnm1 is the chain of the T_cam_imu
        Tk, Tp = (
            np.array(chain[f"cam{k}"]["T_cam_imu"]),
            np.array(chain[f"cam{k - 1}"]["T_cam_imu"]),
        )
        np.testing.assert_allclose(chain[f"cam{k}"]["T_cn_cnm1"], Tk @ transform_inv(Tp),
                                   atol=1e-12)  # fmt: skip
        assert chain[f"cam{k}"]["rostopic"] == f"/cam{k}/image_raw"


@pytest.mark.bpy
def test_the_rigs_frames_see_what_their_exports_say(rig_run):
    import cv2

    from pipeline.files.exports import camera_poses, kalibr_camchain
    from pipeline.files.exr import read_exr_channels
    from pipeline.files.renderplan import plan_render
    from pipeline.files.rundir import RunPaths
    from pipeline.stages.common import launch_renderer

    launch_renderer(rig_run, "test", threads=2, progress=False)
    plan = plan_render(rig_run, "test")
    chain = kalibr_camchain(plan)
    (t,), poses = camera_poses(plan)
    T_W_C0 = np.eye(4)
    T_W_C0[:3, :3] = _rot(poses[0, 3:])
    T_W_C0[:3, 3] = poses[0, :3]
    board = plan.cfg.board
    corners = board_corners_W(board)
    found = {}
    for k in (0, 1):
        paths = RunPaths(rig_run, k)
        sensor = yaml.safe_load(paths.cam_sensor.read_text())
        assert sensor["T_BS"]["data"] == pytest.approx(rig_T_B_C(plan.cfg.camera)[k].ravel())
        img = cv2.imread(str(paths.frame(t)), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(img, board.inner_corners)
        assert ok, k
        found[k] = cv2.cornerSubPix(img, c, (5, 5), (-1, -1), (3, 50, 1e-4)).reshape(-1, 2)
    # cam1 from cam0's exported pose and the camchain's T_cn_cnm1 and intrinsics
    fu, fv, pu, pv = chain["cam1"]["intrinsics"]
    K1 = np.array([[fu, 0, pu], [0, fv, pv], [0, 0, 1.0]])
    T_C1_W = np.array(chain["cam1"]["T_cn_cnm1"]) @ transform_inv(T_W_C0)
    p = corners @ T_C1_W[:3, :3].T + T_C1_W[:3, 3]
    uv = (p @ K1.T)[:, :2] / p[:, 2:]
    # each projected corner's nearest detection (OpenCV's order is its own)
    err = np.linalg.norm(uv[:, None] - found[1][None], axis=2).min(axis=1)
    assert err.max() < 0.4, err  # measured 0.07 px median, 0.15 at most: the detector's own
    # the disparity: cam1, on cam0's right, sees the board f b / Z further left (31 px)
    disparity = np.median(np.sort(found[0][:, 0]) - np.sort(found[1][:, 0]))
    Z = T_W_C0[2, 3]
    assert disparity == pytest.approx(fu * 0.12 / Z, rel=0.01)
    # the forward camera looks 20° down at the ground from 1.6 m: its centre ray meets it at
    # 1.6 / sin 20° along the axis
    depth = read_exr_channels(RunPaths(rig_run, 2).depth(t))["Z"]
    H, W = depth.shape
    assert depth.min() > 0.3  # nothing of the (drawn) vehicle in its view
    z_cam = (T_W_C0 @ transform_inv(rig_T_B_C(plan.cfg.camera)[0]) @
             rig_T_B_C(plan.cfg.camera)[2])[2, 3]  # fmt: skip
    want = (z_cam + plan.cfg.world.ground_offset_m) / np.sin(np.radians(20.0))
    assert float(np.median(depth[H // 2 - 1 : H // 2 + 1, W // 2 - 1 : W // 2 + 1])) == (
        pytest.approx(want, rel=0.002)
    )  # measured: 4.5637 m against 4.5648


def _rot(q_wxyz):
    from pipeline.geometry import quat_to_rotmat

    return quat_to_rotmat(np.asarray(q_wxyz, float))
