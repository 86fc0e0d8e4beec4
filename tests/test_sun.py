"""The sun from a clock: its position against published ephemerides, its light through the air."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.config import config_from_layers, config_to_dict, load_config
from pipeline.errors import ConfigError
from pipeline.sun import parse_local_time, solar_position, sun_lamp

CLOCK = {"sun_position": "clock"}


def _highest(latitude_deg: float, longitude_deg: float, date: str) -> tuple[float, float]:
    """(elevation, bearing) [deg] of the day's highest sun, on a one-minute grid (UTC)."""
    times = [parse_local_time(date, f"{h:02d}:{m:02d}", 0.0) for h in range(24) for m in range(60)]
    day = [solar_position(latitude_deg, longitude_deg, t) for t in times]
    best = max(day, key=lambda p: p.elevation_deg)
    return best.elevation_deg, best.bearing_deg


def test_the_position_matches_nrels_spa_example() -> None:
    """Reda & Andreas (2004), NREL's SPA example: 2003-10-17 12:30:30 at UTC-7, 39.742476 N,
    105.1786 W: zenith 50.11162°, azimuth 194.34024° (SPA, ±0.0003°; NOAA's is good to ~0.01°)."""
    pos = solar_position(39.742476, -105.1786, parse_local_time("2003-10-17", "12:30:30", -7.0))
    assert 90.0 - pos.elevation_deg == pytest.approx(50.11162, abs=0.02)
    assert pos.bearing_deg == pytest.approx(194.34024, abs=0.02)


def test_the_noon_sun_stands_at_ninety_minus_latitude_plus_declination() -> None:
    """June solstice 2026 at 40° N: 90 - 40 + 23.44; March equinox at 52° N: 90 - 52 (the
    declination -0.1° that noon); both due south; at 23.6° S in December nearly overhead, to
    the north of the zenith: the bearing 0."""
    el, bearing = _highest(40.0, 0.0, "2026-06-21")
    assert el == pytest.approx(90.0 - 40.0 + 23.44, abs=0.05) and bearing == pytest.approx(
        180, abs=1
    )
    el, bearing = _highest(52.0, 0.0, "2026-03-20")
    assert el == pytest.approx(38.0 - 0.1, abs=0.15) and bearing == pytest.approx(180, abs=1)
    el, _ = _highest(-10.0, 0.0, "2026-12-22")  # the sun 13.4° north of the zenith
    assert el == pytest.approx(90.0 - 13.44, abs=0.05)


def test_the_morning_sun_is_east_that_is_minus_y_in_the_world() -> None:
    """x_W is north and y_W west: the morning sun (bearing < 180) has a negative world azimuth,
    the afternoon's a positive one; the world frame's sun direction points east, then west."""
    from pipeline.config_render import WorldConfig  # noqa: F401 - the section resolves it

    def world(time: str):
        return load_config(overrides={"world": {**CLOCK, "local_time": time}}).world

    morning, afternoon = world("09:00"), world("15:00")
    assert -180.0 < morning.sun_azimuth_deg < 0.0 < afternoon.sun_azimuth_deg < 180.0
    y = [math.cos(math.radians(w.sun_elevation_deg)) * math.sin(math.radians(w.sun_azimuth_deg))
         for w in (morning, afternoon)]  # fmt: skip
    assert y[0] < 0.0 < y[1]


def test_a_clock_config_records_its_angles_and_reloads_to_them() -> None:
    """The resolved config carries the computed angles; the stored config, loaded again,
    resolves to the same numbers; the default (angles) keeps the given ones."""
    cfg = load_config(overrides={"world": {**CLOCK, "local_time": "08:15"}})
    w = cfg.world
    pos = solar_position(w.site_latitude_deg, w.site_longitude_deg,
                         parse_local_time(w.date, w.local_time, w.utc_offset_h))  # fmt: skip
    assert w.sun_elevation_deg == pytest.approx(pos.elevation_deg, abs=1e-6)
    assert w.sun_azimuth_deg == pytest.approx(pos.world_azimuth_deg, abs=1e-6)
    again = config_from_layers([(config_to_dict(cfg), "stored")])
    assert again.world == w
    assert load_config().world.sun_elevation_deg == 55.0


@pytest.mark.parametrize(("world", "says"), [
    ({**CLOCK, "local_time": "23:30"}, "the sun is below the horizon"),
    ({**CLOCK, "date": "2026-13-40"}, "is not a date YYYY-MM-DD"),
    ({**CLOCK, "local_time": "10h30"}, "is not a date YYYY-MM-DD and a time"),
])  # fmt: skip
def test_a_clock_that_cannot_place_the_sun_is_a_config_error(world, says) -> None:
    with pytest.raises(ConfigError, match=says) as e:
        load_config(overrides={"world": world})
    assert "\n" not in str(e.value)


def test_night_indoors_is_fine() -> None:
    w = load_config(overrides={"world": {**CLOCK, "local_time": "23:30", "lighting": "indoor"}})
    assert w.world.sun_elevation_deg == 0.0


def test_a_low_sun_through_the_air_is_weaker_and_warmer() -> None:
    """Air mass: at the zenith the configured strength, white; lower, less light and redder
    (at 10°: 0.36 of the luminance, R/B 2.3 x; clear-sky direct beams measure 0.4-0.5 there);
    white: the strength at any elevation."""
    assert sun_lamp(3.0, 30.0, "white") == (3.0, (1.0, 1.0, 1.0))
    top, rgb_top = sun_lamp(3.0, 90.0, "air_mass")
    assert top == pytest.approx(3.0, rel=1e-3) and np.allclose(rgb_top, 1.0, atol=1e-3)
    levels = [sun_lamp(3.0, e, "air_mass") for e in (60.0, 30.0, 10.0, 3.0)]
    strengths = [s for s, _ in levels]
    redness = [rgb[0] / rgb[2] for _, rgb in levels]
    assert strengths == sorted(strengths, reverse=True) and redness == sorted(redness)
    s10, rgb10 = sun_lamp(3.0, 10.0, "air_mass")
    assert 0.3 < s10 / 3.0 < 0.5 and 2.0 < rgb10[0] / rgb10[2] < 2.6
    lum = 0.2126 * rgb10[0] + 0.7152 * rgb10[1] + 0.0722 * rgb10[2]
    assert lum == pytest.approx(1.0, abs=1e-9)


@pytest.mark.bpy
def test_the_world_puts_the_clocks_sun_where_it_stands_and_warms_a_low_one() -> None:
    """The built world's sun lamp shines from the clock's direction with the air mass's colour
    and strength; the sky texture's sun is there too."""
    from blender.scene import SUN_NAME, build_world, sun_direction_W

    cfg = load_config(overrides={"world": {**CLOCK, "local_time": "06:30", "sun_colour":
                                           "air_mass"}})  # fmt: skip
    assert 3.0 < cfg.world.sun_elevation_deg < 20.0  # an early sun
    scene = build_world(cfg)
    sun = scene.objects[SUN_NAME]
    towards = np.array(sun.rotation_euler.to_matrix()) @ [0.0, 0.0, 1.0]  # it shines along -z
    np.testing.assert_allclose(towards, sun_direction_W(cfg.world), atol=1e-6)
    energy, colour = sun_lamp(3.0, cfg.world.sun_elevation_deg, "air_mass")
    assert sun.data.energy == pytest.approx(energy) and sun.data.color[0] > 1.5 * sun.data.color[2]
    assert tuple(sun.data.color) == pytest.approx(colour)
    sky = next(n for n in scene.world.node_tree.nodes if n.type == "TEX_SKY")
    assert math.degrees(sky.sun_elevation) == pytest.approx(cfg.world.sun_elevation_deg, abs=1e-4)
