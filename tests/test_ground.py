"""The ground and what lies on it (blender/ground.py), rendered: each surface's light is the one
the ideal renderer assumes, clutter has height and casts its shadow, the lawn's tufts stand
around the print and not on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.board import sheet_half_sides_m
from pipeline.clutter import clutter_layout
from pipeline.config import load_config
from tests.renderutil import render_down

pytestmark = pytest.mark.bpy

#: a world with nothing but the ground (its wear and line kept) under a uniform sky
BARE = {"sky_model": "uniform", "clutter_density_m2": 0.0, "curb_distance_m": 0.0}


@pytest.mark.parametrize(
    "ground, lighting",
    [("asphalt", "daylight"), ("concrete", "daylight"), ("grass", "daylight"),
     ("gravel", "daylight"), ("floor", "daylight"), ("floor", "indoor")],
)  # fmt: skip
def test_each_ground_reflects_the_ideal_renderers_albedo(ground, lighting, tmp_path) -> None:
    """A view of each surface away from the board: its mean reflectance (radiance over the
    irradiance's E/π) is the one the ideal renderer draws it with, within 25 % (the tufts'
    and stones' self-shadowing included), and it has texture. Indoors, E is the panels'
    ``indoor_irradiance_W_m2`` and their bounce: the panels' power is what it should be."""
    from blender.scene import SKY_RADIANCE_KEY, build_world
    from pipeline.vision.ideal import GROUND_MEAN_ALBEDO, scene_radiance

    over = {**BARE, "ground_texture": ground, "lighting": lighting}
    cfg = load_config(overrides={"world": over})
    scene = build_world(cfg)
    w = cfg.world
    if lighting == "indoor":  # under the ceiling: 2.4 x 1.35 m between two rows of panels
        rgb, _ = render_down(scene, cfg, tmp_path, (3.75, -3.75, 3.0))
        E = scene_radiance(cfg.board, w)[2] / GROUND_MEAN_ALBEDO[ground] * math.pi
    else:
        rgb, _ = render_down(scene, cfg, tmp_path, (5.0, -4.0, 8.0))  # 6.4 x 3.6 m
        sky = np.array(scene.world[SKY_RADIANCE_KEY])
        E = w.sun_strength_W_m2 * math.sin(math.radians(w.sun_elevation_deg)) + math.pi * sky
    albedo = rgb.reshape(-1, 3).mean(axis=0) / (E / math.pi)
    assert albedo.mean() == pytest.approx(GROUND_MEAN_ALBEDO[ground], rel=0.25), albedo
    assert rgb[..., 1].std() > 0.05 * rgb[..., 1].mean()  # not a flat colour


def test_the_asphalt_is_packed_stones_not_a_salt_of_bright_grains(tmp_path) -> None:
    """Seen at 1.25 mm a pixel (0.24 m across from 0.3 m, unworn, under the uniform sky), the
    asphalt is a mosaic of stones of their own grey: its middle half spans a wide range of
    albedo, its bright tail is no more than that range, and a few light stones (0.2-3 % of the
    surface above an albedo of 0.15) stand out. The terrazzo it replaced (sparse bright cells
    on the binder) had a narrow middle half (p75/p25 1.26) under a tail of bright grains
    (p95/p50 3.4)."""
    from blender.scene import SKY_RADIANCE_KEY, build_world

    cfg = load_config(overrides={"world": {**BARE, "ground_wear": 0.0}})
    scene = build_world(cfg)
    rgb, _ = render_down(scene, cfg, tmp_path, (5.0, -4.0, 0.3), 8, (192, 108))
    w = cfg.world
    sky = float(np.mean(scene.world[SKY_RADIANCE_KEY]))
    E = w.sun_strength_W_m2 * math.sin(math.radians(w.sun_elevation_deg)) + math.pi * sky
    albedo = rgb.mean(axis=2) / (E / math.pi)
    p25, p50, p75, p95 = np.percentile(albedo, [25, 50, 75, 95])
    assert p75 / p25 > 1.4, (p25, p75)
    assert p95 / p50 < 2.0, (p50, p95)
    assert 0.002 < (albedo > 0.15).mean() < 0.03


def test_a_box_has_its_height_in_the_depth_pass_and_its_shadow_on_the_ground(tmp_path) -> None:
    """The largest box of the layout, seen from 3 m: its top is nearer by its height (depth
    pass), and the ground beside it is darker on the side away from the sun than towards it."""
    from blender.scene import build_world

    cfg = load_config(overrides={"world": {"sky_model": "uniform", "clutter_density_m2": 1.5}})
    w = cfg.world
    box = max((i for i in clutter_layout(w, cfg.board) if i.kind == "box"), key=lambda i: i.size_m)
    scene = build_world(cfg)
    rgb, depth = render_down(scene, cfg, tmp_path, (box.x_m, box.y_m, 3.0), 4, (160, 90))
    ground = 3.0 + w.ground_offset_m
    assert depth[45, 80] == pytest.approx(ground - box.height_m, abs=0.01)
    assert np.percentile(depth, 95) == pytest.approx(ground, abs=0.01)
    # 160 px over the view's width at 3 m: px per metre; the shadow lies away from the sun
    fx = 160 * cfg.camera.focal_length_mm / cfg.camera.sensor_width_mm
    el, az = math.radians(w.sun_elevation_deg), math.radians(w.sun_azimuth_deg)
    reach_m = box.size_m / 2 + 0.5 * box.height_m / math.tan(el)
    # image x runs along +x_W, image y along -y_W (looking down with up = +y_W)
    du, dv = math.cos(az) * reach_m * fx / ground, -math.sin(az) * reach_m * fx / ground
    away = rgb[int(45 - dv), int(80 - du), 1]
    towards = rgb[int(45 + dv), int(80 + du), 1]
    assert away < 0.6 * towards, (away, towards)


def test_grass_tufts_stand_around_the_print_and_not_on_it() -> None:
    """The lawn's instances: as many as the density asks over the disc, none on the sheet."""
    import bpy

    from blender.ground import GRASS_NAME
    from blender.scene import build_world

    cfg = load_config(overrides={"world": {"ground_texture": "grass", "detail_radius_m": 2.0,
                                           "grass_tufts_m2": 400.0}})  # fmt: skip
    build_world(cfg)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    xy = np.array([tuple(i.matrix_world.translation[:2]) for i in depsgraph.object_instances
                   if i.is_instance and i.parent and i.parent.name == GRASS_NAME])  # fmt: skip
    hx, hy = sheet_half_sides_m(cfg.board)
    area = math.pi * 2.0**2 - 4 * hx * hy
    assert len(xy) == pytest.approx(400.0 * area, rel=0.1)
    assert not np.any((np.abs(xy[:, 0]) < hx) & (np.abs(xy[:, 1]) < hy))
    assert np.hypot(xy[:, 0], xy[:, 1]).max() < 2.0 + 0.5 * math.sqrt(2)  # the disc's cells
