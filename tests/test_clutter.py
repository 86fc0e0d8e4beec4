"""The clutter's layout (pipeline/clutter.py): seeded, off the print with its shadow, as dense
as asked; the kerb and the painted line stay off the print (config checks)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.board import sheet_half_sides_m
from pipeline.clutter import (
    CLUTTER_KINDS,
    clearance_m,
    clutter_layout,
    distance_to_board_m,
)
from pipeline.config import load_config
from pipeline.errors import ConfigError


def _world(**keys):
    return load_config(overrides={"world": keys})


def test_same_seed_same_layout_other_seed_another() -> None:
    cfg = _world(clutter_seed=3)
    a, b = clutter_layout(cfg.world, cfg.board), clutter_layout(cfg.world, cfg.board)
    assert a == b and len(a) > 50
    other = _world(clutter_seed=4)
    assert clutter_layout(other.world, other.board) != a


@pytest.mark.parametrize("elevation", [20.0, 55.0, 85.0])
def test_nothing_nor_its_shadow_lies_on_the_print(elevation: float) -> None:
    """Every object keeps its footprint and its shadow's length (at the sun, or at 20° for a
    lower sun) from the sheet: the shadow's far end, cast away from the sun, stays off it."""
    cfg = _world(sun_elevation_deg=elevation, clutter_density_m2=3.0, clutter_seed=3)
    w, board = cfg.world, cfg.board
    items = clutter_layout(w, board)
    assert len(items) > 800
    hx, hy = sheet_half_sides_m(board)
    el, az = math.radians(max(elevation, 20.0)), math.radians(w.sun_azimuth_deg)
    away = -np.array([math.cos(az), math.sin(az)])  # the shadow's direction on the ground
    for item in items:
        assert distance_to_board_m(board, item.x_m, item.y_m) >= clearance_m(item, w) - 1e-12
        tip = np.array([item.x_m, item.y_m]) + away * item.height_m / math.tan(el)
        on_sheet = abs(tip[0]) < hx - item.size_m / 2 and abs(tip[1]) < hy - item.size_m / 2
        assert not on_sheet, item
    # and the cleared ring is not wider than that
    slack = min(distance_to_board_m(board, i.x_m, i.y_m) - clearance_m(i, w) for i in items)
    assert slack < 0.1


def test_density_kinds_and_sizes_follow_the_table() -> None:
    cfg = _world(clutter_density_m2=2.0, clutter_seed=5, curb_distance_m=0.0)
    items = clutter_layout(cfg.world, cfg.board)
    area = math.pi * cfg.world.detail_radius_m**2
    assert abs(len(items) - 2.0 * area) < 4.0 * math.sqrt(2.0 * area)  # a Poisson count
    total = sum(k.weight for k in CLUTTER_KINDS.values())
    for name, kind in CLUTTER_KINDS.items():
        mine = [i for i in items if i.kind == name]
        share = len(mine) / len(items)
        assert share == pytest.approx(kind.weight / total, abs=4 * math.sqrt(share / len(items)))
        sizes = [i.size_m for i in mine]
        assert kind.size_m[0] <= min(sizes) and max(sizes) <= kind.size_m[1]
    r = np.hypot([i.x_m for i in items], [i.y_m for i in items])
    assert r.max() <= cfg.world.detail_radius_m


def test_an_indoor_floor_has_the_boxes_and_cones_of_the_outdoor_mix_only() -> None:
    cfg = _world(ground_texture="floor", clutter_density_m2=5.0)
    items = clutter_layout(cfg.world, cfg.board)
    assert {i.kind for i in items} == {"box", "cone"}
    mean = 5.0 * 0.04 * math.pi * cfg.world.detail_radius_m**2  # their 4 % of the draws
    assert abs(len(items) - mean) < 4.0 * math.sqrt(mean)


def test_none_without_density_and_occluders_on_the_squares_when_asked() -> None:
    cfg = _world(clutter_density_m2=0.0, clutter_on_board=4)
    items = clutter_layout(cfg.world, cfg.board)
    assert len(items) == 4 and all(i.on_board and i.kind in ("leaf", "twig") for i in items)
    b = cfg.board
    for i in items:
        assert (
            abs(i.x_m) <= b.squares_x * b.square_m / 2
            and abs(i.y_m) <= b.squares_y * b.square_m / 2
        )
    assert clutter_layout(_world(clutter_density_m2=0.0).world, cfg.board) == []


def test_nothing_lies_on_or_behind_the_kerb() -> None:
    cfg = _world(clutter_density_m2=2.0, curb_distance_m=2.0)
    assert max(i.y_m + i.size_m / 2 for i in clutter_layout(cfg.world, cfg.board)) <= 2.0


@pytest.mark.parametrize(
    "keys, words",
    [
        ({"curb_distance_m": 0.5}, "world.curb_distance_m"),
        ({"ground_marking_offset_m": 0.3}, "world.ground_marking_offset_m"),
        ({"clutter_on_board": 51}, "clutter_on_board"),
        ({"ground_texture": "sand"}, "ground_texture"),
        ({"lighting": "indoor", "cloud_cover": 0.3}, "cloud_cover"),
        ({"lighting": "indoor", "indoor_ceiling_m": 2.5}, "indoor_ceiling_m"),
    ],
)
def test_a_kerb_or_line_on_the_print_is_a_config_error(keys, words) -> None:
    with pytest.raises(ConfigError, match=words):
        _world(**keys)
