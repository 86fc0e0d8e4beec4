"""The print as an object: the sheet curls, sags and waves (pipeline.board.board_surface_z_m),
the renderer draws that surface, and the ground truth follows it while PnP keeps its plane."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.board import board_corners_true_W, board_corners_W, board_surface_z_m
from pipeline.camera import project
from pipeline.config import load_config
from pipeline.files.exports import board_corners_csv
from tests.conftest import PAPER_CONFIG

CURLED = {"board": {"curl_m": 0.02, "sag_m": 0.005, "waviness_m": 0.002},
          "sim": {"altitude_m": 1.6}, "imaging": {"enabled": False}}  # fmt: skip


def test_the_sheet_shape_is_its_keys_and_the_truth_follows_it():
    b = load_config().board  # the default: an A2 sheet on the ground, a few mm
    X = b.squares_x * b.square_m / 2 + b.margin_m
    Y = b.squares_y * b.square_m / 2 + b.margin_m
    flat = load_config(overrides={"board": {"waviness_m": 0.0}}).board
    assert board_surface_z_m(flat, 0.0, 0.0) == 0.0
    assert board_surface_z_m(flat, X, 0.0) == pytest.approx(flat.curl_m)
    assert board_surface_z_m(flat, 0.0, -Y) == pytest.approx(flat.sag_m)
    grid = np.meshgrid(np.linspace(-X, X, 81), np.linspace(-Y, Y, 61))
    z = board_surface_z_m(b, *grid)
    assert 0.0 <= z.min() and z.max() <= b.curl_m + b.sag_m + b.waviness_m + 1e-12
    wave = z - board_surface_z_m(flat, *grid)
    assert 0.0 <= wave.min() and wave.max() <= b.waviness_m and np.ptp(wave) > 0.5 * b.waviness_m
    true, model = board_corners_true_W(b), board_corners_W(b)
    assert np.array_equal(true[:, :2], model[:, :2]) and np.all(model[:, 2] == 0.0)
    assert 0.0 < true[:, 2].max() < 0.004  # the corners lie up to a few mm above the plane
    lines = board_corners_csv(load_config()).splitlines()
    assert lines[0] == "corner_id [],p_W_x [m],p_W_y [m],p_W_z [m]" and len(lines) == 36
    assert np.allclose([float(v) for v in lines[-1].split(",")[1:]], true[-1], atol=0, rtol=0)
    paper = load_config(PAPER_CONFIG).board  # the paper's perfect plane
    assert paper.flat and np.array_equal(board_corners_true_W(paper), board_corners_W(paper))


@pytest.mark.bpy
def test_a_curled_print_is_rendered_where_its_true_corners_project(tmp_path):
    # An independent check of the curled truth: OpenCV's corners on a rendered 20 mm curl land
    # on the true 3-D corners projected with the exported camera, not on the plane's
    import cv2

    from pipeline.files.renderplan import plan_render
    from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
    from pipeline.stages.common import launch_renderer
    from pipeline.stages.simulate import simulate

    run = tmp_path / "curled"
    simulate(load_config(overrides=CURLED), "hover", run, 0.2, progress=False)
    cam = RunPaths(run).cam
    write_cam_index(cam, read_cam_index(cam)[0][[1]])
    launch_renderer(run, "test", threads=2, progress=False)
    plan = plan_render(run, "test")
    (frame,) = plan.frames
    img = cv2.imread(str(frame.png), cv2.IMREAD_GRAYSCALE)
    ok, found = cv2.findChessboardCorners(img, plan.cfg.board.inner_corners)
    assert ok
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    found = cv2.cornerSubPix(img, found, (5, 5), (-1, -1), crit).reshape(-1, 2)
    rms = {}
    for name, corners in (("true", board_corners_true_W(plan.cfg.board)),
                          ("plane", board_corners_W(plan.cfg.board))):  # fmt: skip
        uv = project(plan.intrinsics.K, frame.T_W_C, corners)
        gap = np.linalg.norm(found[:, None] - uv[None], axis=2).min(axis=1)
        rms[name] = float(np.sqrt(np.mean(gap**2)))
    assert rms["true"] < 0.12 and rms["plane"] > 2.5 * rms["true"], rms


@pytest.mark.bpy
def test_the_papers_fibres_vary_its_white_by_fibre_pct(tmp_path):
    """A close view (10 cm up: 0.4 mm a pixel) inside a white square of a flat print: with the
    fibres its relative variance exceeds the fibre-free render's (same seed, the sampling's
    noise) by fibre_pct² (within 35 % in RMS)."""
    from blender.scene import build_world
    from tests.renderutil import render_down

    def white_rms(fibre_pct: float) -> float:
        cfg = load_config(overrides={
            "board": {"curl_m": 0.0, "sag_m": 0.0, "waviness_m": 0.0, "fibre_pct": fibre_pct},
            "world": {"sky_model": "uniform"}})  # fmt: skip
        scene = build_world(cfg)
        scene.cycles.seed = 3
        # square (1, 0) from the -x, -y corner is white: centred at (-0.25, -0.25)
        rgb, _ = render_down(scene, cfg, tmp_path, (-0.25, -0.25, 0.1), 16, (192, 108))
        g = rgb[..., 1]
        return float(np.var(g) / np.mean(g) ** 2)

    plain, fibred = white_rms(0.0), white_rms(1.5)
    assert np.sqrt(max(fibred - plain, 0.0)) == pytest.approx(0.015, rel=0.35), (plain, fibred)


@pytest.mark.bpy
@pytest.mark.parametrize("backing", ["foam_board", "cardboard"])
def test_the_sheet_lies_on_its_backing(tmp_path, backing):
    # Looking straight down at the sheet's +x edge from 0.6 m: the print, then the backing's
    # border (a sheet's thickness deeper, in the backing's colour), then the ground (the
    # backing's thickness deeper again), each where the depth pass says
    from blender.api import World
    from pipeline.board import footprint_half_sides_m, sheet_half_sides_m
    from pipeline.geometry import transform

    overlay = tmp_path / "backing.yaml"
    overlay.write_text(f"board: {{backing: {backing}, curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}}\n")
    world = World.open(overlay)
    board, ground_m = world.cfg.board, world.cfg.world.ground_offset_m
    hx, fx = sheet_half_sides_m(board)[0], footprint_half_sides_m(board)[0]
    assert fx == pytest.approx(hx + board.backing_border_m) and ground_m > board.stack_m
    h = 0.6
    world.set_camera_pose(transform(np.diag([1.0, -1.0, -1.0]), [fx, 0.0, h]))
    frame = world.render("test", seed=1)

    def at(x_W):  # the pixel over (x_W, 0) on the image's centre row
        u = frame.K[0, 2] + frame.K[0, 0] * (x_W - fx) / h
        return int(round(frame.K[1, 2])), int(round(u))

    sheet, border, ground = at(hx - 0.01), at(hx + board.backing_border_m / 2), at(fx + 0.015)
    assert frame.depth_m[sheet] == pytest.approx(h, abs=5e-4)
    assert frame.depth_m[border] == pytest.approx(h + board.thickness_m, abs=5e-4)
    assert frame.depth_m[ground] == pytest.approx(h + ground_m, abs=5e-4)
    rgb = frame.linear_rgb[border[0], border[1], :3]
    if backing == "foam_board":  # white liners: as bright as the print's white, and grey
        assert rgb.mean() > 0.8 * frame.linear_rgb[sheet[0], sheet[1], :3].mean()
        assert rgb[0] / rgb[2] == pytest.approx(1.0, abs=0.15)
    else:  # kraft: brown
        assert rgb[0] / rgb[2] > 2.0
