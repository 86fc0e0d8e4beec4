"""The world .blend: key dimensions, and the committed file agrees with the script."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.board import board_corners_true_W, board_surface_z_m
from pipeline.config import load_config
from pipeline.vision.synthetic import look_at_T_W_C

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def world():
    """The committed ``scenes/world.blend``, opened."""
    from blender.scene import DEFAULT_SCENE, open_world

    return open_world(DEFAULT_SCENE)


def test_committed_blend_agrees_with_script_and_config(world) -> None:
    from blender.scene import build_record, read_build_record

    stored = read_build_record(world)
    expected = build_record(load_config())
    assert stored == expected, "scenes/world.blend is stale: run `make scene` and commit it"


def _world_vertices(obj) -> np.ndarray:
    M = np.array(obj.matrix_world)
    v = np.array([tuple(p.co) for p in obj.data.vertices])
    return v @ M[:3, :3].T + M[:3, 3]


def test_board_dimensions(world) -> None:
    """The sheet = squares + margin, inner corners centred on 0; its top on the print's surface
    (the default sheet curls: pipeline.board.board_surface_z_m), its bottom thickness_m below,
    every inner corner a vertex of the top at its true height."""
    from blender.scene import BOARD_NAME

    board = load_config().board
    assert not board.flat
    obj = world.objects[BOARD_NAME]
    v = _world_vertices(obj)
    hx = board.squares_x * board.square_m / 2 + board.margin_m
    hy = board.squares_y * board.square_m / 2 + board.margin_m
    np.testing.assert_allclose(v[:, :2].min(axis=0), [-hx, -hy], atol=1e-7)
    np.testing.assert_allclose(v[:, :2].max(axis=0), [hx, hy], atol=1e-7)
    surface = board_surface_z_m(board, v[:, 0], v[:, 1])
    top = np.abs(v[:, 2] - surface) < 1e-6
    bottom = np.abs(v[:, 2] - (surface - board.thickness_m)) < 1e-6
    assert np.all(top | bottom) and top.sum() == bottom.sum()
    assert v[:, 2].min() > -board.thickness_m - 1e-6  # it rests on its lowest point, z = 0
    for c in board_corners_true_W(board):
        assert np.min(np.linalg.norm(v[top] - c, axis=1)) < 1e-6


def test_board_colours_form_the_chessboard(world) -> None:
    """Square (i, j) from the -x, -y corner is black iff i + j is even; the margin is white."""
    from blender.scene import BOARD_NAME

    board = load_config().board
    obj = world.objects[BOARD_NAME]
    names = [m.name for m in obj.data.materials]
    black_m2 = 0.0
    for poly in obj.data.polygons:
        cx, cy, cz = poly.center
        if poly.normal[2] < 0.9 or cz < -1e-4:
            continue  # sides and bottom (the top of the curled sheet faces up, at z >= 0)
        i = math.floor(cx / board.square_m + board.squares_x / 2)
        j = math.floor(cy / board.square_m + board.squares_y / 2)
        inside = 0 <= i < board.squares_x and 0 <= j < board.squares_y
        black = names[poly.material_index] == "print_black"
        assert black == (inside and (i + j) % 2 == 0), (i, j)
        black_m2 += poly.area * black
    n_black = board.squares_x * board.squares_y // 2
    assert black_m2 == pytest.approx(n_black * board.square_m**2, rel=1e-4)  # facets, curled
    for name, albedo, roughness, specular in (
        ("print_black", board.black_albedo, board.toner_roughness, board.toner_specular_level),
        ("print_white", board.white_albedo, board.roughness, board.specular_level),
    ):  # the toner's sheen on the black, the paper's on the white
        bsdf = world.objects[BOARD_NAME].data.materials[name].node_tree.nodes["Principled BSDF"]
        assert tuple(bsdf.inputs["Base Color"].default_value)[:3] == pytest.approx((albedo,) * 3)
        assert bsdf.inputs["Roughness"].default_value == pytest.approx(roughness)
        assert bsdf.inputs["Specular IOR Level"].default_value == pytest.approx(specular)
        assert bsdf.inputs["Base Color"].is_linked  # through the paper's fibres


def test_ground_lights_and_no_external_assets(world) -> None:
    import bpy

    from blender.ground import GROUND_NAME
    from blender.scene import SUN_NAME, sun_direction_W

    w = load_config().world
    v = _world_vertices(world.objects[GROUND_NAME])
    np.testing.assert_allclose(v[:, 2], -w.ground_offset_m, atol=1e-7)
    assert v[:, 0].max() - v[:, 0].min() == pytest.approx(w.ground_size_m)
    sun = world.objects[SUN_NAME]
    assert sun.data.type == "SUN" and sun.data.use_shadow
    assert sun.data.energy == pytest.approx(w.sun_strength_W_m2)
    assert math.degrees(sun.data.angle) == pytest.approx(w.sun_angle_deg, rel=1e-5)
    # The lamp shines along its -z: towards the ground, away from the configured sun direction.
    shine_W = -np.array(sun.matrix_world)[:3, 2]
    np.testing.assert_allclose(shine_W, -np.array(sun_direction_W(w)), atol=1e-6)
    assert world.world.node_tree.nodes["Sky Texture"].sky_type == "MULTIPLE_SCATTERING"
    assert [im.name for im in bpy.data.images if im.source == "FILE"] == []
    assert not any(lib for lib in bpy.data.libraries)


def test_build_is_reproducible() -> None:
    """Two builds from the same config give the same geometry and build record."""
    from blender.scene import BOARD_NAME, BUILD_KEY, build_world

    cfg = load_config()

    def placed(scene) -> dict[str, np.ndarray]:  # every object, the clutter's and kerb's too
        return {o.name: np.array(o.matrix_world) for o in scene.objects}

    first = build_world(cfg)
    v1, rec1, objects = _world_vertices(first.objects[BOARD_NAME]), first[BUILD_KEY], placed(first)
    assert sum(o.startswith(("stone", "leaf", "twig")) for o in objects) > 100
    second = build_world(cfg)
    np.testing.assert_array_equal(_world_vertices(second.objects[BOARD_NAME]), v1)
    assert second[BUILD_KEY] == rec1
    again = placed(second)
    assert again.keys() == objects.keys()
    for name, M in objects.items():
        np.testing.assert_array_equal(again[name], M, err_msg=name)


def _render_linear(scene, tmp_path, seed: int, samples: int, **preset_keys) -> np.ndarray:
    """Green channel of a 192 × 108 render of the hover view (3 m above the board centre),
    the `test` preset with ``samples`` and ``preset_keys``."""
    import bpy

    from blender.render import apply_camera, apply_preset, blender_camera_pose, read_combined_pass
    from blender.scene import CAMERA_NAME

    cfg = load_config()
    preset = dataclasses.replace(
        cfg.render.presets["test"], width_px=192, height_px=108, samples=samples, **preset_keys
    )
    apply_preset(scene, preset, threads=2, fps=100.0)
    cam = scene.objects[CAMERA_NAME]
    apply_camera(cam, cfg.camera)
    T_W_C = look_at_T_W_C([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], 0.0)  # looking straight down
    cam.location, cam.rotation_quaternion = blender_camera_pose(T_W_C)
    scene.cycles.seed = seed
    s = scene.render.image_settings
    s.media_type, s.file_format, s.color_depth = "MULTI_LAYER_IMAGE", "OPEN_EXR_MULTILAYER", "32"
    bpy.ops.render.render(write_still=False)
    path = tmp_path / f"sky-{seed}.exr"
    bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
    return read_combined_pass(path)[..., 1]


def test_uniform_sky_gives_the_physical_sky_light_without_its_noise(tmp_path) -> None:
    """The uniform sky, and the physical sky whose diffuse light is its mean (a preset's
    ``sky_light: mean``, `paper`'s), light the board as the sampled physical sky does (mean
    radiance of the print's white within 0.5 %: one 16-sample frame each, over the print's
    white) with less than a third of its pixel noise (two seeds, 4 samples); the mean-light
    world keeps the sky texture for camera and glossy rays."""
    from blender.scene import SKY_RADIANCE_KEY, build_world, sky_mean_radiance

    cfg = load_config()

    def noise(scene, **keys) -> float:
        frames = [_render_linear(scene, tmp_path, seed, 4, **keys) for seed in (2, 3)]
        return float(np.std(np.subtract(*frames)[white]))

    physical = build_world(cfg)
    probes = np.array([sky_mean_radiance(physical.world, seed) for seed in (0, 1)])
    np.testing.assert_allclose(probes[0], probes[1], rtol=1e-4)  # the probe's noise < 0.01 %
    ref = _render_linear(physical, tmp_path, 0, 16)
    white = ref > 0.8 * np.percentile(ref, 99)
    gy, gx = np.gradient(ref)
    white &= np.hypot(gx, gy) < 0.01  # away from the edges
    assert white.sum() > 200
    noise_physical = noise(physical)
    assert "Sky Texture" in physical.world.node_tree.nodes

    def check(scene, **keys) -> None:
        lit = _render_linear(scene, tmp_path, 0, 16, **keys)  # (measures the mean if asked)
        assert len(scene.world[SKY_RADIANCE_KEY]) == 3
        assert lit[white].mean() == pytest.approx(ref[white].mean(), rel=5e-3), keys
        assert noise(scene, **keys) < noise_physical / 3.0, (keys, noise_physical)

    check(physical, sky_light="mean")  # the same world, its switch on
    uniform_world = dataclasses.replace(cfg.world, sky_model="uniform")
    uniform = build_world(dataclasses.replace(cfg, world=uniform_world))
    assert "Sky Texture" not in uniform.world.node_tree.nodes
    check(uniform)


def test_the_board_as_an_image_is_the_board(tmp_path) -> None:
    """The printed face drawn as an image (a preset's board_texels_per_square: 16 texels a
    square, sampled Closest) renders the mesh board's chessboard: same orientation, scale and
    place (pixels equal to the noise of 8 samples); sampled Linear from 2 texels a square its
    edges blur by a texel (the paper's "foggy" board); the image is exact float albedo, made in
    memory (the world file keeps the mesh board), and drawing 0 texels brings the mesh back."""
    import bpy

    from blender.scene import BOARD_NAME, SHEET_IMAGE_NAME, build_world, draw_board

    cfg = load_config()
    world = build_world(cfg)
    renders = [_render_linear(world, tmp_path, s, 8) for s in (0, 1, 2, 3)]
    mesh, noise = np.mean(renders[:2], axis=0), np.std(renders[2] - renders[3])
    n_faces = len(world.objects[BOARD_NAME].data.polygons)

    def textured(n: int, interpolation: str) -> np.ndarray:
        draw_board(world, cfg.board, n)
        image = bpy.data.images[SHEET_IMAGE_NAME]
        assert image.is_float and image.size[0] == (cfg.board.squares_x + 2) * n
        texels = np.array(image.pixels[:]).reshape(image.size[1], image.size[0], 4)[..., 0]
        assert set(np.unique(texels.round(6))) == {cfg.board.black_albedo, cfg.board.white_albedo}
        return np.mean(
            [_render_linear(world, tmp_path, s, 8, texture_interpolation=interpolation)
             for s in (0, 1)], axis=0)  # fmt: skip

    diff = textured(16, "Closest") - mesh
    assert abs(diff.mean()) < 0.2 * noise and np.std(diff) < 1.5 * noise / np.sqrt(2), (
        diff.mean(), np.std(diff), noise)  # fmt: skip
    foggy = textured(2, "Linear")
    gy, gx = np.gradient(mesh)
    fy, fx = np.gradient(foggy)
    edges = np.hypot(gx, gy) > 0.25 * np.hypot(gx, gy).max()
    assert np.hypot(fx, fy)[edges].mean() < 0.75 * np.hypot(gx, gy)[edges].mean()
    draw_board(world, cfg.board, 0)
    assert len(world.objects[BOARD_NAME].data.polygons) == n_faces
    np.testing.assert_array_equal(_render_linear(world, tmp_path, 0, 8), renders[0])
