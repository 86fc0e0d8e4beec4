"""Clouds: their shadow pattern (pipeline.board.cloud_mask), and the renderer's cloud layer,
which stops the sun where a cloud is and drifts with the frame's time."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.board import cloud_mask
from pipeline.config import load_config


def test_the_cloud_pattern_covers_its_share_and_tiles():
    world = load_config().world
    for cover in (0.2, 0.5, 0.8):
        mask, side = cloud_mask(dataclasses.replace(world, cloud_cover=cover))
        assert mask.mean() == pytest.approx(cover, abs=0.01) and side == 8 * world.cloud_scale_m
        assert 0.0 <= mask.min() and mask.max() <= 1.0
        seam = np.abs(mask[0] - mask[-1]).mean(), np.abs(np.diff(mask, axis=0)).mean()
        assert seam[0] < 3 * seam[1]  # the tile's edges meet as its inner rows do: it repeats
    a = cloud_mask(dataclasses.replace(world, cloud_cover=0.5))[0]
    b = cloud_mask(dataclasses.replace(world, cloud_cover=0.5, cloud_seed=1))[0]
    assert np.array_equal(a, cloud_mask(dataclasses.replace(world, cloud_cover=0.5))[0])
    assert np.abs(a - b).mean() > 0.2
    assert not cloud_mask(world)[0].any()  # the default sky is clear


def _linear(png: Path) -> np.ndarray:
    """The frame's linear RGB (H, W, 3) from Blender's sRGB PNG."""
    import cv2

    x = cv2.imread(str(png), cv2.IMREAD_COLOR)[..., ::-1].astype(np.float64) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.mark.bpy
def test_cloud_shadows_stop_the_sun_and_drift_at_their_velocity(tmp_path):
    # One view 3 m above the board, two frames 10 ms apart, rendered under clouds (cover 0.5,
    # 0.5 m features, drifting 25 m/s along +x: a test's speed) and under a clear sky: the
    # ratio of the two is the clouds' shadow, which moves 0.25 m = 33 px at fx = 400 px; a
    # cover of 1 at opacity 1 leaves the light of the sky alone (the sun off), greyed.
    import cv2

    from pipeline.files.renderplan import plan_render
    from pipeline.stages.common import launch_renderer
    from tests.renderutil import looking_at_board, pose_run

    def render(name: str, world: dict) -> list[np.ndarray]:
        cfg = load_config(overrides={"world": world, "imaging": {"enabled": False},
                                     "airframe": {"enabled": False}})  # fmt: skip
        view = looking_at_board(cfg, (0.0, 0.0, 0.0), 3.0)
        run = pose_run(tmp_path / name, cfg, [view, view])
        launch_renderer(run, "test", threads=2, progress=False)
        return [_linear(f.png) for f in plan_render(run, "test").frames]

    clouds = {"cloud_cover": 0.5, "cloud_scale_m": 0.5, "cloud_velocity_m_s": [25.0, 0.0]}
    pairs = zip(render("clouds", clouds), render("clear", {}))
    shade = [(c @ LUMA) / np.maximum(k @ LUMA, 1e-3) for c, k in pairs]
    assert 0.2 < np.mean(shade[0] < 0.6) < 0.8  # part of the view under a cloud, part in sun
    a, b = (cv2.GaussianBlur(s, (0, 0), 3.0) for s in shade)  # the sky's one-sample noise off

    def misfit(dx: int, dy: int) -> float:  # the first shadow moved by (dx, dy) on the second
        moved = np.roll(np.roll(a, dx, axis=1), dy, axis=0)
        return float(np.mean((moved[20:-20, 60:-60] - b[20:-20, 60:-60]) ** 2))

    shifts = [(dx, dy) for dx in range(-60, 61) for dy in (-2, 0, 2)]
    dx, dy = min(shifts, key=lambda d: misfit(*d))
    assert abs(dx - 33.3) <= 2.0 and dy == 0, (dx, dy)  # +x_W is the image's +x
    # a full cover greys the sky to its own luminance: the same light as the blue sky's, grey
    overcast = render("overcast", {"cloud_cover": 1.0, "cloud_opacity": 1.0})[0]
    sun_off = render("sun off", {"sun_strength_W_m2": 0.0})[0]
    assert np.abs((overcast @ LUMA).mean() / (sun_off @ LUMA).mean() - 1.0) < 0.02
    print_rgb = overcast[80:100, 140:180].reshape(-1, 3).mean(axis=0)  # the print's white
    blue = sun_off[80:100, 140:180].reshape(-1, 3).mean(axis=0)
    assert np.ptp(print_rgb) / print_rgb.mean() < 0.01 and blue[2] > 1.1 * blue[0]
