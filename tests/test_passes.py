"""Ground-truth passes (pipeline/passes.py, blender/passes.py): the motion field against
analytic flow and against Cycles' own vector pass, segmentation against the board's projected
outline, normals against the analytic ones, and the pass folders of a rendered run."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from pipeline.board import sheet_half_sides_m
from pipeline.camera import intrinsics
from pipeline.config import load_config
from pipeline.geometry import transform
from pipeline.passes import (
    CLASS_ID,
    motion_field_px,
    normals_in_camera,
    object_class,
    pixel_rays_C,
    split_margin,
)

K = np.array([[400.0, 0.0, 159.5], [0.0, 400.0, 89.5], [0.0, 0.0, 1.0]])
DOWN = np.diag([1.0, -1.0, -1.0])  # an OpenCV camera looking down -z_W, x_C along x_W


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_the_motion_field_of_a_translation_over_a_plane_is_f_t_over_z():
    depth = np.full((180, 320), 2.0)
    a, b = transform(DOWN, [0.0, 0.0, 2.0]), transform(DOWN, [0.05, -0.02, 2.0])
    flow = motion_field_px(depth, K, a, b)
    # the camera moves +x_W (= +x_C) and -y_W (= +y_C): the ground moves the other way
    np.testing.assert_allclose(flow[..., 0], -400.0 * 0.05 / 2.0, atol=1e-9)
    np.testing.assert_allclose(flow[..., 1], -400.0 * 0.02 / 2.0, atol=1e-9)
    back = motion_field_px(depth, K, b, a)
    np.testing.assert_allclose(back, -flow, atol=1e-9)


def test_the_motion_field_of_a_rotation_is_the_homography_whatever_the_depth():
    rng = np.random.default_rng(0)
    depth = rng.uniform(1.0, 5.0, (180, 320))  # a pure rotation: depth does not matter
    a = transform(DOWN, [0.3, 0.1, 2.0])
    b = transform(rot_z(0.05) @ DOWN, [0.3, 0.1, 2.0])
    flow = motion_field_px(depth, K, a, b)
    H = K @ (b[:3, :3].T @ a[:3, :3]) @ np.linalg.inv(K)
    rays = pixel_rays_C(K, 320, 180) @ K.T  # (u, v, 1)
    q = rays @ H.T
    expect = q[..., :2] / q[..., 2:] - rays[..., :2]
    np.testing.assert_allclose(flow, expect, atol=1e-9)
    sky = depth.copy()
    sky[0, 0] = np.inf
    assert np.isnan(motion_field_px(sky, K, a, b)[0, 0]).all()


def test_normals_turn_into_the_camera_frame_and_the_sky_has_none():
    T = transform(rot_z(0.3) @ DOWN, [0.0, 0.0, 2.0])
    n_W = np.zeros((2, 2, 3))
    n_W[0, 0] = [0.0, 0.0, 2.0]  # the ground's up, unnormalised
    n_C = normals_in_camera(n_W, T)
    np.testing.assert_allclose(n_C[0, 0], [0.0, 0.0, -1.0], atol=1e-12)  # towards the camera
    assert np.all(n_C[1, 1] == 0.0)


def test_object_classes_come_from_the_worlds_names():
    names = {"board": "board", "backing": "backing", "ground": "ground", "stone 3": "stone",
             "twig 12": "twig", "Vehicle arm 2": "vehicle", "kerb": "kerb", "grass": "grass",
             "crate": "other", "boardwalk": "other"}  # fmt: skip
    assert {n: object_class(n) for n in names} == names


def test_the_margin_is_where_the_ray_meets_the_sheet_outside_the_squares():
    board = load_config().board
    T = transform(DOWN, [0.0, 0.0, 3.0])
    Kf = intrinsics(load_config().camera, 640, 360).K
    depth = np.full((360, 640), 3.0)
    classes = np.full((360, 640), CLASS_ID["board"], np.uint8)
    out = split_margin(classes, depth, Kf, T, board)
    x = (np.arange(640) - Kf[0, 2]) / Kf[0, 0] * 3.0
    inside = np.abs(x) <= board.squares_x * board.square_m / 2
    assert np.all(out[180, inside] == CLASS_ID["board"])
    assert np.all(out[180, ~inside] == CLASS_ID["margin"])


# ---------------------------------------------------------------------------------------------
# Rendered


@pytest.mark.bpy
def test_the_motion_field_agrees_with_cycles_vector_pass(tmp_path):
    # A static world, no motion blur: Cycles' vector pass (the camera keyed at the previous,
    # this and the next frame) against the motion field of this frame's depth and the poses
    import bpy

    from blender.api import World
    from blender.render import blender_camera_pose, save_render
    from pipeline.files.exr import read_exr_channels

    overlay = tmp_path / "flat.yaml"
    overlay.write_text("board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}\n")
    world = World.open(overlay)
    poses = [transform(rot_z(-0.01) @ DOWN, [-0.03, 0.01, 2.02]),
             transform(DOWN, [0.0, 0.0, 2.0]),
             transform(rot_z(0.015) @ DOWN, [0.04, -0.02, 1.97])]  # fmt: skip
    world.render("test")  # the preset applied (resolution, board drawing)
    scene, cam = world.scene, world.camera
    cam.animation_data_clear()
    for f, T in enumerate(poses):
        cam.location, cam.rotation_quaternion = blender_camera_pose(T)
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_quaternion", frame=f)
    scene.frame_set(1)  # the keys are exact at whole frames, whatever the interpolation
    scene.render.use_motion_blur = False
    scene.view_layers[0].use_pass_vector = True
    bpy.ops.render.render(write_still=False)
    save_render(scene, tmp_path / "v.exr", exr=True)
    ch = read_exr_channels(tmp_path / "v.exr")
    depth = ch["ViewLayer.Depth.Z"].astype(float)
    Kt = world.intrinsics("test")
    fwd = motion_field_px(depth, Kt, poses[1], poses[2])
    bwd = motion_field_px(depth, Kt, poses[1], poses[0])
    # Blender's vector pass: (X, Y) the motion to the previous frame and (Z, W) from the next
    # one, in its image axes (y up): OpenCV's (dx, dy) forward is (-Z, W), backward (X, -Y)
    v_fwd = np.stack([-ch["ViewLayer.Vector.Z"], ch["ViewLayer.Vector.W"]], axis=-1)
    v_bwd = np.stack([ch["ViewLayer.Vector.X"], -ch["ViewLayer.Vector.Y"]], axis=-1)
    for ours, theirs in ((fwd, v_fwd), (bwd, v_bwd)):
        err = np.linalg.norm(ours - theirs, axis=-1)
        assert np.abs(ours).max() > 5.0  # several pixels of motion
        # measured: 2e-5 px median, 1.4e-4 px at most (float32 depth); a half-pixel slip fails
        assert np.median(err) < 1e-3 and err.max() < 0.01, (np.median(err), err.max())


PASSES = {"render": {"presets": {"test": {"segmentation": True, "normals": True, "flow": True}}},
          "board": {"curl_m": 0.0, "sag_m": 0.0, "waviness_m": 0.0},
          "sim": {"altitude_m": 1.6}, "imaging": {"enabled": False}}  # fmt: skip


def inside_convex(poly_px, width, height):
    """(H, W) bool: the pixel centres inside the convex polygon ``poly_px`` (N, 2)."""
    v, u = np.mgrid[:height, :width].astype(float)
    inside = np.ones((height, width), bool)
    area = np.cross(poly_px[1] - poly_px[0], poly_px[2] - poly_px[1])
    for a, b in zip(poly_px, np.roll(poly_px, -1, axis=0)):
        side = (b[0] - a[0]) * (v - a[1]) - (b[1] - a[1]) * (u - a[0])
        inside &= np.sign(side) == np.sign(area)
    return inside


@pytest.fixture(scope="module", params=[1, 2], ids=["one-sample", "supersampled"])
def passes_run(request, tmp_path_factory):
    """A hover at 1.6 m over a flat print, three frames rendered at ``test`` with every pass,
    one sample a pixel and 2 x 2 sub-pixels of one sample (``supersample``)."""
    from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
    from pipeline.stages.common import launch_renderer
    from pipeline.stages.simulate import simulate

    run = tmp_path_factory.mktemp("passes") / "hover"
    overrides = {**PASSES, "render": {"presets": {"test": {
        **PASSES["render"]["presets"]["test"], "supersample": request.param}}}}  # fmt: skip
    simulate(load_config(overrides=overrides), "hover", run, 0.4, progress=False)
    cam = RunPaths(run).cam
    write_cam_index(cam, read_cam_index(cam)[0][1:4])
    launch_renderer(run, "test", threads=2, progress=False)
    return run


@pytest.mark.bpy
def test_a_runs_passes_are_its_frames_truth(passes_run):
    import cv2

    from pipeline.files.exr import read_exr_channels
    from pipeline.files.renderplan import plan_render
    from pipeline.files.rundir import RunPaths

    paths = RunPaths(passes_run)
    plan = plan_render(passes_run, "test")
    Kt = plan.intrinsics.K
    board = plan.cfg.board
    inst = yaml.safe_load((paths.inst_frames.parent / "sensor.yaml").read_text())["instances"]
    ids = {row["name"]: row["id"] for row in inst}
    classes = yaml.safe_load((paths.seg_frames.parent / "sensor.yaml").read_text())["classes"]
    assert classes[CLASS_ID["margin"]] == "margin" and {"board", "backing", "ground"} <= set(ids)
    hx, hy = sheet_half_sides_m(board)
    for j, frame in enumerate(plan.frames):
        t = frame.timestamp_ns
        seg = cv2.imread(str(paths.seg_frames / f"{t}.png"), cv2.IMREAD_UNCHANGED)
        ins = cv2.imread(str(paths.inst_frames / f"{t}.png"), cv2.IMREAD_UNCHANGED)
        assert seg.dtype == np.uint8 and ins.dtype == np.uint16 and seg.shape == (180, 320)
        # the print's mask against its outline projected through the true camera
        outline = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], float)
        T_C_W = np.linalg.inv(frame.T_W_C)
        p = outline @ T_C_W[:3, :3].T + T_C_W[:3, 3]
        uv = (p @ Kt.T)[:, :2] / p[:, 2:]
        poly = inside_convex(uv, 320, 180)  # pixel centres inside the projected outline
        mask = ins == ids["board"]
        assert np.array_equal(mask, np.isin(seg, [CLASS_ID["board"], CLASS_ID["margin"]]))
        iou = (mask & poly).sum() / (mask | poly).sum()
        # measured 1.0 at one sample (through each pixel's centre) and supersampled (a pixel
        # is the surface most of its sub-pixels see: pipeline/supersample.py)
        assert iou >= (0.998 if plan.preset.supersample == 1 else 0.99), iou
        assert abs(mask.sum() / poly.sum() - 1.0) < 0.002
        assert (seg == CLASS_ID["backing"]).sum() > 100  # its 2 cm border around the sheet
        # normals: the flat print's is the world's up, seen from the camera
        n = read_exr_channels(paths.normal_frames / f"{t}.exr")
        n_C = np.stack([n[a] for a in "XYZ"], axis=-1)
        up_C = T_C_W[:3, :3] @ [0.0, 0.0, 1.0]
        inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        angle = np.degrees(np.arccos(np.clip(n_C[inner] @ up_C, -1, 1)))
        assert angle.max() < 0.05, angle.max()  # measured ≤ 0.011°
        ground = cv2.erode((seg == CLASS_ID["ground"]).astype(np.uint8), np.ones((3, 3))) > 0
        tilt = np.degrees(np.arccos(np.clip(n_C[ground] @ up_C, -1, 1)))
        assert 0.5 < np.median(tilt) < 10.0  # the asphalt's bump tilts it (measured 1.9°)
        # flow: the motion field of this frame's depth to its neighbours, NaN past the ends
        f = read_exr_channels(paths.flow_frames / f"{t}.exr")
        depth = read_exr_channels(paths.depth(t))["Z"].astype(float)
        for key, k in (("forward", j + 1), ("backward", j - 1)):
            got = np.stack([f[f"{key}_dx"], f[f"{key}_dy"]], axis=-1)
            if 0 <= k < len(plan.frames):
                want = motion_field_px(depth, Kt, frame.T_W_C, plan.frames[k].T_W_C)
                np.testing.assert_allclose(got, want, atol=1e-4)
            else:
                assert np.isnan(got).all()
