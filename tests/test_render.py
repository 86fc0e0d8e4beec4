"""The renderer: camera model, exported files, determinism, resumability, bad input."""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.camera import T_B_C, intrinsics, project
from pipeline.config import Config, load_config
from pipeline.files.renderplan import plan_render, read_render_log
from pipeline.geometry import T_W_C_from_T_W_Cblender, euler321_to_quat, quat_to_rotmat, transform
from tests.renderutil import (
    MESH_4_SAMPLES,
    looking_at_board,
    pose_run,
    render_cli,
    render_only,
)

pytestmark = pytest.mark.bpy

PRESET = "test"


def _files(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its content."""
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="module")
def two_frame_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of two frames (nadir and oblique), rendered once with the ``test`` preset."""
    from blender.render import render_run

    cfg = load_config()
    run = tmp_path_factory.mktemp("render") / "two"
    poses = [looking_at_board(cfg, (0.0, 0.0, 0.0), 1.6), looking_at_board(cfg, (15, -10, 40), 2.2)]
    pose_run(run, cfg, poses)
    render_run(run, PRESET, threads=2, progress=False)
    return run


def test_blender_camera_agrees_with_opencv_model() -> None:
    """Blender's own projection of random points equals pipeline.camera.project."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from blender.render import apply_camera, apply_preset, blender_camera_pose
    from blender.scene import CAMERA_NAME, build_world

    cfg = load_config()
    preset = cfg.preset(PRESET)
    scene = build_world(cfg)
    apply_preset(scene, preset, threads=1, fps=100.0)
    cam = scene.objects[CAMERA_NAME]
    apply_camera(cam, cfg.camera)
    K = intrinsics(cfg.camera, preset.width_px, preset.height_px)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = euler321_to_quat(*rng.uniform(-0.6, 0.6, 3))
        T_W_C = transform(quat_to_rotmat(q), rng.uniform(-1, 1, 3) + [0, 0, 2.0])
        cam.location, cam.rotation_quaternion = blender_camera_pose(T_W_C)
        bpy.context.view_layer.update()
        # Round trip of the one Blender <-> OpenCV conversion through Blender's matrices.
        T_back = T_W_C_from_T_W_Cblender(np.array(cam.matrix_world))
        np.testing.assert_allclose(T_back, T_W_C, atol=1e-6)
        p_C = np.column_stack([rng.uniform(-0.3, 0.3, (20, 2)), rng.uniform(1, 3, 20)])
        p_W = p_C @ T_W_C[:3, :3].T + T_W_C[:3, 3]
        ndc = np.array([world_to_camera_view(scene, cam, Vector(p)) for p in p_W])
        # Blender: (0, 0) is the bottom-left corner of the frame; OpenCV: centre of top-left px.
        uv_blender = np.column_stack(
            [ndc[:, 0] * K.width_px - 0.5, (1.0 - ndc[:, 1]) * K.height_px - 0.5]
        )
        np.testing.assert_allclose(uv_blender, project(K.K, T_W_C, p_W), atol=2e-3)


@pytest.mark.parametrize("name", ["test", "fast", "paper", "high"])
def test_every_preset_key_reaches_cycles(name: str) -> None:
    """Each preset's sampling, filter, denoiser and bounces are what Cycles is set to."""
    from blender.render import PIXEL_FILTERS, SAMPLING_PATTERNS, apply_preset
    from blender.scene import DEFAULT_SCENE, open_world

    scene = open_world(DEFAULT_SCENE)
    for pattern in ("sobol", "blue_noise"):
        preset = dataclasses.replace(load_config().preset(name), sampling_pattern=pattern)
        apply_preset(scene, preset, threads=1, fps=100.0)
        c = scene.cycles
        assert c.sampling_pattern == SAMPLING_PATTERNS[pattern]
        assert c.samples == preset.samples
        assert c.pixel_filter_type == PIXEL_FILTERS[preset.pixel_filter]
        assert c.filter_width == pytest.approx(preset.pixel_filter_width_px)
        assert c.use_adaptive_sampling == (preset.adaptive_threshold > 0.0)
        assert c.use_denoising == (preset.denoiser != "none")
        if c.use_denoising:
            assert c.denoising_prefilter == preset.denoiser_prefilter.upper()
            assert c.denoising_quality == preset.denoiser_quality.upper()
        assert c.max_bounces == c.diffuse_bounces == preset.max_bounces
        assert scene.view_settings.view_transform == preset.view_transform
        assert scene.render.resolution_percentage == 100 * preset.supersample


def test_exported_intrinsics_and_extrinsics(two_frame_run: Path) -> None:
    cfg = load_config()
    preset = cfg.preset(PRESET)
    sensor = yaml.safe_load((two_frame_run / "mav0/cam0/sensor.yaml").read_text())
    f_px = cfg.camera.focal_length_mm / cfg.camera.sensor_width_mm * preset.width_px
    cu, cv = (preset.width_px - 1) / 2, (preset.height_px - 1) / 2
    assert sensor["intrinsics"] == pytest.approx([f_px, f_px, cu, cv], abs=1e-12)
    assert sensor["resolution"] == [preset.width_px, preset.height_px]
    assert sensor["distortion_coefficients"] == [0.0, 0.0, 0.0, 0.0]
    T_BS = np.array(sensor["T_BS"]["data"]).reshape(4, 4)
    np.testing.assert_allclose(T_BS, T_B_C(cfg.camera), atol=1e-12)
    record = yaml.safe_load((two_frame_run / "mav0/cam0/render.yaml").read_text())
    assert record["preset_name"] == PRESET and record["preset"]["samples"] == preset.samples


def test_outputs_complete_and_depth_is_metric(two_frame_run: Path) -> None:
    """Every frame has its PNG, depth EXR and log row; the nadir depth is the board distance."""
    import cv2
    import OpenEXR

    plan = plan_render(two_frame_run, PRESET)
    assert plan.todo == []
    log = read_render_log(plan.paths.render_log)
    assert sorted(log) == [f.timestamp_ns for f in plan.frames]
    img = cv2.imread(str(plan.frames[0].png), cv2.IMREAD_UNCHANGED)
    assert img.shape == (plan.preset.height_px, plan.preset.width_px, 3) and img.dtype == np.uint8
    with OpenEXR.File(str(plan.frames[0].exr)) as f:
        z = f.channels()["Z"].pixels
    assert z.shape == img.shape[:2]
    # Nadir view from 1.6 m: planar depth (along the optical axis) is 1.6 m over the board
    # and ground_offset_m more over the ground, everywhere in the frame.
    centre = z[img.shape[0] // 2, img.shape[1] // 2]
    assert centre == pytest.approx(1.6, abs=1e-4)
    assert z[0, 0] == pytest.approx(1.6 + plan.cfg.world.ground_offset_m, abs=1e-4)


def test_rerun_skips_complete_frames(two_frame_run: Path) -> None:
    before = _files(two_frame_run / "mav0/cam0/data")
    res = render_cli("--run", str(two_frame_run), "--preset", PRESET)
    assert res.returncode == 0, res.stderr
    assert "0 frames rendered" in res.stdout
    assert _files(two_frame_run / "mav0/cam0/data") == before


@pytest.mark.slow
def test_same_seed_identical_other_seed_differs(two_frame_run: Path, tmp_path: Path) -> None:
    """A second render with the run's seed is byte-identical (also with another thread count);
    another Cycles seed changes the noise."""
    from blender.render import render_run

    cfg = load_config()
    same = tmp_path / "same"
    shutil.copytree(two_frame_run, same, ignore=shutil.ignore_patterns("data", "render.*"))
    shutil.rmtree(same / "mav0/depth0", ignore_errors=True)
    render_run(same, PRESET, threads=1, progress=False)
    assert _files(same / "mav0/cam0/data") == _files(two_frame_run / "mav0/cam0/data")
    assert _files(same / "mav0/depth0/data") == _files(two_frame_run / "mav0/depth0/data")

    other = tmp_path / "other"
    poses = [looking_at_board(cfg, (0.0, 0.0, 0.0), 1.6)]
    pose_run(other, cfg, poses, cycles_seed=4321)
    render_run(other, PRESET, threads=2, progress=False)
    a = (two_frame_run / "mav0/cam0/data/0.png").read_bytes()
    b = (other / "mav0/cam0/data/0.png").read_bytes()
    assert a != b


@pytest.mark.slow
@pytest.mark.parametrize("keys", [
    {},  # fast itself: 2 x 2 sub-pixels of one sample
    {"samples": 4, "supersample": 1, "denoiser": "openimagedenoise"},  # the denoised drawing
], ids=["fast", "denoised"])  # fmt: skip
def test_fast_identical_on_one_or_two_threads(tmp_path: Path, keys: dict) -> None:
    """``fast`` at a quarter of its size, and its former drawing (four samples of the board
    image, OpenImageDenoise at balanced), give the same bytes on 1 and 2 threads: neither the
    sub-pixels' reduction nor the denoiser lose the seed's determinism."""
    from blender.render import render_run

    base = load_config()
    fast = dataclasses.replace(base.preset("fast"), width_px=160, height_px=90, **keys)
    cfg = dataclasses.replace(
        base, render=dataclasses.replace(base.render, presets={**base.render.presets, "fast": fast})
    )
    pngs = []
    for threads in (1, 2):
        run = pose_run(tmp_path / f"t{threads}", cfg, [looking_at_board(cfg, (10, -5, 0), 1.8)])
        render_run(run, "fast", threads=threads, progress=False)
        pngs.append((run / "mav0/cam0/data/0.png").read_bytes())
    assert pngs[0] == pngs[1]


# ---------------------------------------------------------------------------------------------
# Bad input: one line on stderr, exit code 2, the run directory untouched


def _minimal_run(tmp_path: Path, cfg: Config) -> Path:
    return pose_run(tmp_path / "run", cfg, [looking_at_board(cfg, (0.0, 0.0, 0.0), 1.6)])


def _corrupt_scene(run: Path, tmp: Path) -> list[str]:
    bad = tmp / "bad.blend"
    bad.write_bytes(b"BLENDER-v500 this is not a blend file" + bytes(range(256)))
    return ["--scene", str(bad)]


def _drop_ground_truth(run: Path, tmp: Path) -> list[str]:
    (run / "mav0/state_groundtruth_estimate0/data.csv").unlink()
    return []


def _frame_not_in_ground_truth(run: Path, tmp: Path) -> list[str]:
    (run / "mav0/cam0/data.csv").write_text("#timestamp [ns],filename\n5,5.png\n")
    return []


def _frame_taller_than_sensor(run: Path, tmp: Path) -> list[str]:
    meta = yaml.safe_load((run / "config.yaml").read_text())
    meta["config"]["render"]["presets"][PRESET]["height_px"] = 320  # 1:1 > 24:36 mm
    (run / "config.yaml").write_text(yaml.safe_dump(meta))
    return []


def _no_run_directory(run: Path, tmp: Path) -> list[str]:
    shutil.rmtree(run)
    return []


BAD_INPUTS: dict[str, Callable[[Path, Path], list[str]]] = {
    "missing scene": lambda run, tmp: ["--scene", str(tmp / "nowhere.blend")],
    "corrupt scene": _corrupt_scene,
    "unknown preset": lambda run, tmp: ["--preset", "ultra"],
    "no ground truth": _drop_ground_truth,
    "frame not in ground truth": _frame_not_in_ground_truth,
    "no run directory": _no_run_directory,
    "frame taller than the sensor": _frame_taller_than_sensor,
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2_nothing_written(case: str, tmp_path: Path) -> None:
    cfg = load_config()
    run = _minimal_run(tmp_path, cfg)
    extra = BAD_INPUTS[case](run, tmp_path)
    before = _files(tmp_path)
    res = render_cli("--run", str(run), "--preset", PRESET, *extra)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert _files(tmp_path) == before


def test_refuses_to_resume_with_another_preset(two_frame_run: Path) -> None:
    before = _files(two_frame_run)
    res = render_cli("--run", str(two_frame_run), "--preset", "fast")
    assert res.returncode == 2
    assert "partly rendered with preset 'test'" in res.stderr
    assert _files(two_frame_run) == before


def test_default_hover_frames_differ_paper_hover_frames_show_one_view(tmp_path: Path) -> None:
    # The realistic default flight moves (wind, motor lag), so its frames differ; the paper's
    # still-air hover is one view rendered again and again (only the render noise differs).
    # A run whose world differs from scenes/world.blend (the paper's uniform sky) gets its own,
    # built once beside it.
    import cv2

    from pipeline.files.rundir import RunPaths, read_cam_index, write_cam_index
    from pipeline.files.world import world_key
    from pipeline.stages.common import launch_renderer
    from pipeline.stages.simulate import simulate
    from tests.conftest import PAPER_CONFIG

    change = {}
    for name, cfg in (("default", load_config()), ("paper", load_config(PAPER_CONFIG))):
        run = tmp_path / name
        simulate(cfg, "hover", run, 3.0, progress=False)
        cam = RunPaths(run).cam  # only the frames compared: t = 0 and t = 3 s
        write_cam_index(cam, read_cam_index(cam)[0][[0, 30]])
        launch_renderer(run, PRESET, threads=2, progress=False)  # paper: its uniform-sky world
    assert [p.name for p in (tmp_path / "worlds").glob("*.blend")] == [
        f"{world_key(load_config(PAPER_CONFIG))}.blend"]  # fmt: skip
    for name in ("default", "paper"):
        run = tmp_path / name
        first, last = sorted((run / "mav0" / "cam0" / "data").glob("*.png"))
        a, b = (cv2.imread(str(f), cv2.IMREAD_GRAYSCALE).astype(float) for f in (first, last))
        change[name] = float(np.mean(np.abs(a - b)))
    assert change["default"] > 3 * change["paper"], change


def test_sensor_model_on_the_linear_render_photon_transfer_and_redevelop(tmp_path: Path) -> None:
    # The renderer keeps the linear radiance; `develop` applies the image sensor: re-applying
    # it gives the same bytes, and the photon transfer curve of rendered flat patches (two noise
    # realisations of the same linear frame, at several exposures) recovers K and σ_r.
    import dataclasses

    import cv2

    from blender.render import render_run
    from pipeline.camera import intrinsics
    from pipeline.files.exr import read_linear_exr
    from pipeline.files.rundir import RunPaths
    from pipeline.imaging import digitise
    from pipeline.stages.develop import develop_run

    base = load_config()
    cfg = dataclasses.replace(base, imaging=dataclasses.replace(base.imaging, enabled=True))
    run = tmp_path / "im"
    pose_run(run, cfg, [looking_at_board(cfg, (0.0, 0.0, 0.0), 1.6)])
    render_run(run, PRESET, threads=2, progress=False)
    paths = RunPaths(run)
    t = int(sorted(paths.linear_frames.glob("*.exr"))[0].stem)
    develop_run(run, progress=False)
    first = paths.frame(t).read_bytes()
    develop_run(run, progress=False)
    assert paths.frame(t).read_bytes() == first  # same settings, same bytes
    assert yaml.safe_load(paths.develop_record.read_text())["imaging"]["enabled"] is True
    png = cv2.imread(str(paths.frame(t)))
    assert png.shape[:2] == (180, 320) and png.std() > 10  # an image, not a flat frame
    linear = read_linear_exr(paths.linear(t))
    luma = linear @ [0.2126, 0.7152, 0.0722]
    im = dataclasses.replace(cfg.imaging, exposure="fixed", target_fraction=1.0, iso=800.0,
                             read_noise_e=5.0, color_filter="rgb", prnu_pct=0.0, dsnu_e=0.0,
                             white_balance="none", olpf_px=0.0,
                             hot_pixel_fraction=0.0, vignetting_cos4=False)  # fmt: skip
    K = intrinsics(cfg.camera, 320, 180).K
    rng = np.random.default_rng(0)
    mean, var = [], []
    for ref in (8.0, 4.0, 2.0, 1.2):  # exposures: the same patches at other signal levels
        e = dataclasses.replace(im, reference_radiance=float(np.percentile(luma, 99)) * ref)
        a = digitise(e, linear, rng, exposure_s=0.002, K=K)[0][..., 1]
        b = digitise(e, linear, rng, exposure_s=0.002, K=K)[0][..., 1]
        for lo, hi in ((0.0, 0.2), (0.2, 0.5), (0.5, 0.8), (0.8, 1.0)):  # flat patches by level
            q = np.quantile(luma, [lo, hi])
            m = (luma >= q[0]) & (luma < q[1])
            if max(a[m].max(), b[m].max()) >= 2**im.adc_bits - 1:
                continue  # a patch that touches full scale is clipped: not on the curve
            mean.append(np.mean(a[m]) - e.dark_offset_dn)
            var.append(np.var(a[m] - b[m]) / 2)
    assert len(mean) >= 12
    slope, intercept = np.polyfit(mean, var, 1)
    K = 800 / 100 * (2**im.adc_bits - 1) / im.full_well_e
    assert slope == pytest.approx(K, rel=0.05)
    assert np.sqrt(max(intercept - 1 / 12, 0.0)) / slope == pytest.approx(5.0, rel=0.25)


def _moving_run(tmp: Path, name: str, preset: dict, camera: dict, speed_m_s: float) -> Path:
    """Three frames of a level camera 1.6 m above the board moving along x_W (image x)."""
    import dataclasses

    from pipeline.config import config_from_layers, config_to_dict
    from pipeline.files.renderplan import write_pose_run

    base = config_to_dict(load_config())
    over = {"render": {"presets": {name: {**base["render"]["presets"]["test"], **MESH_4_SAMPLES,
                                          **preset}}},
            "camera": camera}  # fmt: skip
    cfg = config_from_layers([(base, "default"), (over, "test")])
    p0, q = looking_at_board(cfg, (0.0, 0.0, 0.0), 1.6)
    t = np.arange(3) * cfg.sim.dt_s
    p = p0 + np.outer(t - t[1], [speed_m_s, 0.0, 0.0])
    run = tmp / name
    paths = write_pose_run(run, dataclasses.replace(cfg), p, np.tile(q, (3, 1)), cycles_seed=7,
                           v_W=np.tile([speed_m_s, 0.0, 0.0], (3, 1)))  # fmt: skip
    render_only(paths, slice(1, 2))  # the middle frame: the one the tests measure
    from blender.render import render_run

    render_run(run, name, threads=2, progress=False)
    return run


def _edge_profiles(png: Path, rows: slice) -> np.ndarray:
    import cv2

    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).astype(float)
    return np.gradient(img[rows].mean(axis=0))


def _edges(d: np.ndarray, half: int) -> list[tuple[float, float]]:
    """(centroid, second central moment) of |d| around each strong gradient peak (a third of
    the strongest: the squares' edges, whose black the toner's sheen lifts, against the
    sheet's edge on the dark ground), above the profile's noise floor (its median |d|, which
    would otherwise weigh the window's ends and widen every edge alike)."""
    a = np.abs(d)
    floor = float(np.median(a))
    out, x = [], half
    while x < len(a) - half:
        if a[x] > 0.3 * a.max() and a[x] == a[x - half : x + half + 1].max():
            w = np.maximum(a[x - half : x + half + 1] - floor, 0.0)
            xs = np.arange(x - half, x + half + 1)
            c = float(np.sum(w * xs) / np.sum(w))
            out.append((c, float(np.sum(w * (xs - c) ** 2) / np.sum(w))))
            x += half
        x += 1
    return out


def test_exposure_blurs_an_edge_by_v_T_fx_over_Z(tmp_path: Path) -> None:
    # 2 m/s, 8 ms at 1.6 m with fx = 400 px: the board's vertical edges smear over 8 px.
    v, T, Z, fx = 2.0, 0.008, 1.6, 400.0
    still = _moving_run(tmp_path, "still", {}, {}, 0.0)
    blur = _moving_run(tmp_path, "blur", {"motion_blur": True, "shutter_s": T}, {}, v)
    name = "10000000.png"
    rows = slice(70, 110)
    e0 = _edges(_edge_profiles(still / "mav0/cam0/data" / name, rows), 10)
    e1 = _edges(_edge_profiles(blur / "mav0/cam0/data" / name, rows), 10)
    assert len(e0) >= 4 and len(e1) >= 4
    # the squares' edges: sharp in the still frame (the sheet's and its backing's edges against
    # the textured ground carry the ground's own gradients in their window), each paired with
    # the blurred edge at its place (the exposure is centred on the frame: edges stay put)
    sharp = [(c0, m0) for c0, m0 in e0 if m0 < 2.0]  # the squares' ≈ 0.6 px², the sheet's 3.5
    nearest = [min(e1, key=lambda e: abs(e[0] - c0)) for c0, _ in sharp]
    assert len(sharp) >= 2 and all(abs(c1 - c0) < 2.0 for (c0, _), (c1, _) in zip(sharp, nearest))
    widths = [np.sqrt(12 * (m1 - m0)) for (_, m0), (_, m1) in zip(sharp, nearest)]
    assert np.median(widths) == pytest.approx(v * T * fx / Z, rel=0.1), widths


def test_a_vibration_within_the_exposure_blurs_as_it_moves(tmp_path: Path) -> None:
    """The camera shakes along x by A sin(2π t / P) with the exposure one period P = 40 ms:
    at the window's start, centre and end it is at the same place, so Cycles' default three
    motion samples see no motion at all; sampled at every exposure key (1 ms apart) the edges
    spread as the sinusoid's arcsine distribution, variance (A fx / Z)² / 2."""
    import dataclasses

    from blender.render import render_run
    from blender.vehicle import motion_steps
    from pipeline.config import config_from_layers, config_to_dict
    from pipeline.files.renderplan import write_pose_run

    A, P, Z, fx = 0.016, 0.04, 1.6, 400.0
    assert motion_steps(41) == 6 and motion_steps(3) == 1 and motion_steps(1000) == 7
    base = config_to_dict(load_config())
    test = base["render"]["presets"]["test"]
    over = {"render": {"presets": {
        "still": {**test, **MESH_4_SAMPLES},
        "shake": {**test, **MESH_4_SAMPLES, "motion_blur": True, "shutter_s": P},
    }}}  # fmt: skip
    cfg = config_from_layers([(base, "default"), (over, "test")])
    p0, q = looking_at_board(cfg, (0.0, 0.0, 0.0), Z)
    t = (np.arange(5) - 2) * cfg.sim.dt_s  # the frame at index 2 is exposed over -P/2 … P/2
    w = 2 * np.pi / P
    p = p0 + np.outer(A * np.sin(w * t), [1.0, 0.0, 0.0])
    v = np.outer(A * w * np.cos(w * t), [1.0, 0.0, 0.0])
    moments = {}
    for name in ("still", "shake"):
        run = tmp_path / name
        paths = write_pose_run(run, dataclasses.replace(cfg), p, np.tile(q, (5, 1)),
                               cycles_seed=7, v_W=v)  # fmt: skip
        render_only(paths, slice(2, 3))  # the frame exposed over the period
        render_run(run, name, threads=2, progress=False)
        png = run / "mav0/cam0/data" / "20000000.png"
        moments[name] = _edges(_edge_profiles(png, slice(70, 110)), 10)
    e0, e1 = moments["still"], moments["shake"]
    assert len(e0) >= 4
    # each still edge and the shaken one at its place (the blur lowers an edge's peak, so the
    # shaken frame's strongest third holds more edges)
    pairs = [(m0, [m for c, m in e1 if abs(c - c0) < 3.0]) for c0, m0 in e0]
    widths = [np.sqrt(2 * (m[0] - m0)) for m0, m in pairs if len(m) == 1]
    assert len(widths) >= 3
    assert np.median(widths) == pytest.approx(A * fx / Z, rel=0.15), widths


def test_rolling_shutter_shears_a_sideways_moving_board(tmp_path: Path) -> None:
    # Top-to-bottom read-out of 20 ms while moving 2 m/s sideways at 1.6 m: each row is
    # R/H later, so the board's vertical edges lean by v R fx / (Z H) px per row.
    v, R, Z, fx, H = 2.0, 0.020, 1.6, 400.0, 180
    still = _moving_run(tmp_path, "still", {}, {}, 0.0) / "mav0/cam0/data" / "10000000.png"
    run = _moving_run(tmp_path, "rolling", {}, {"readout_ms": 1e3 * R}, v)
    png = run / "mav0/cam0/data" / "10000000.png"
    bands = [slice(r, r + 8) for r in range(50, 130, 8)]
    rows = np.array([b.start + 3.5 for b in bands])
    ref = [c for c, _ in _edges(_edge_profiles(still, slice(50, 130)), 6)]  # vertical edges
    shift: dict[int, list[tuple[float, float]]] = {}  # edge index -> (row, shift) per band
    for row, band in zip(rows, bands):
        base = np.array([c for c, _ in _edges(_edge_profiles(still, band), 6)])
        got = np.array([c for c, _ in _edges(_edge_profiles(png, band), 6)])
        for i, c in enumerate(ref):
            b0, b1 = base[np.abs(base - c) < 2], got[np.abs(got - c) < 6]
            if len(b0) == 1 and len(b1) == 1:
                shift.setdefault(i, []).append((float(row), float(b1[0] - b0[0])))
    slopes = [np.polyfit(*np.array(d).T, 1)[0] for d in shift.values() if len(d) >= 4]
    assert len(slopes) >= 3
    predicted = -v * R * fx / (Z * H)  # later rows see the camera further along +x
    assert np.median(slopes) == pytest.approx(predicted, rel=0.1), slopes


def test_the_render_device_is_a_gpu_only_where_cycles_finds_one() -> None:
    # render.device: auto takes a GPU where Cycles finds one, else the CPU; gpu without one is
    # the one-line error; cpu is the CPU whatever the machine has
    import bpy

    from blender.render import GPU_BACKENDS, gpu_devices, select_device
    from pipeline.errors import InputError

    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    backend, names = gpu_devices()
    assert select_device(scene, "cpu") == "CPU" and scene.cycles.device == "CPU"
    if names:  # a machine with a GPU
        assert backend in GPU_BACKENDS
        assert select_device(scene, "auto").startswith(backend) and scene.cycles.device == "GPU"
        assert select_device(scene, "gpu").startswith(backend)
    else:
        assert select_device(scene, "auto") == "CPU" and scene.cycles.device == "CPU"
        with pytest.raises(InputError, match="render.device gpu: Cycles finds no GPU") as e:
            select_device(scene, "gpu")
        assert "\n" not in str(e.value)
