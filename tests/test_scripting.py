"""docs/scripting.md, run: every example block in order, and what each is said to give."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "scripting.md"

pytestmark = pytest.mark.bpy


def test_the_scripting_examples_run_and_give_what_they_say() -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 5
    ns: dict = {}
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), ns)  # noqa: S102 - the documentation's own code
    assert (ns["H"], ns["W"]) == (180, 320)
    assert ns["centre_depth_m"] == pytest.approx(2.0, abs=0.01)  # the print's top at z = 0
    assert ns["found"].found and np.median(ns["errors_px"]) < 0.3, ns["errors_px"]
    assert ns["errors_px"].max() < 1.0
    mount_z = ns["world"].cfg.camera.p_B_C_m[2]
    assert ns["hover_depth_m"] == pytest.approx(1.6 + mount_z, abs=0.01)
    np.testing.assert_allclose(ns["T_W_C_hover"][:3, 3], [0.0, 0.0, 1.6 + mount_z], atol=1e-9)
    assert ns["crate_depth_m"] == pytest.approx(2.0 - 0.4, abs=0.01)
    crate = ns["with_crate"].image.astype(float)
    assert np.abs(crate - ns["frame"].image).max() > 50  # the crate is in the picture
    assert ns["crate_px"] > 5000 and ns["crate_class"] == "other"  # its top alone: 75 x 75 px
    # the default sheet's 3 mm curl tilts its normals by 0.7° at the edge (measured: 0.37°
    # median, 0.85° at most with its sag and waves)
    assert ns["squares"].sum() > 10_000 and np.median(ns["board_tilt_deg"]) < 0.5
    assert ns["board_tilt_deg"].max() < 1.0, ns["board_tilt_deg"].max()


def test_a_bad_pose_is_a_one_line_error() -> None:
    from blender.api import World
    from pipeline.errors import InputError

    world = World.open()
    with pytest.raises(InputError, match="T_W_C: expected a finite 4 x 4"):
        world.set_camera_pose(np.full((4, 4), np.nan))


def test_a_supersampled_preset_gives_the_frames_pixels(tmp_path: Path) -> None:
    """A preset of 2 x 2 sub-pixels renders through the API at the preset's size and K, its
    depth on the flat print, seen tilted, the one-sample frame's (each pixel's centre) to
    2e-6: a sub-pixel block taken a sub-pixel off would be 3e-4 off."""
    from blender.api import World
    from pipeline.geometry import transform

    overlay = tmp_path / "flat.yaml"
    overlay.write_text("board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}\n"
                       "render: {presets: {grid: {width_px: 320, height_px: 180, samples: 1,\n"
                       "  supersample: 2, sampling_pattern: sobol, adaptive_threshold: 0.0,\n"
                       "  denoiser: none, pixel_filter: box, pixel_filter_width_px: 1.0,\n"
                       "  texture_interpolation: Cubic, board_texels_per_square: 16,\n"
                       "  max_bounces: 2, motion_blur: false, shutter_s: 0.0, exposure_ev: 0.0,\n"
                       "  view_transform: Standard, depth: true}}}\n")  # fmt: skip
    world = World.open(overlay)
    a = np.radians(25.0)  # tilted: the print's depth changes across the image
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    world.set_camera_pose(transform(tilt @ np.diag([1.0, -1.0, -1.0]), [0.1, -0.05, 2.0]))
    grid, one = world.render("grid", seed=1), world.render("test", seed=1)
    assert grid.image.shape == one.image.shape == (180, 320, 3)
    assert grid.depth_m.shape == (180, 320) and np.array_equal(grid.K, one.K)
    z = one.depth_m.astype(float)
    flat = np.zeros_like(z, bool)  # pixels whose neighbours lie on one plane with them
    c = z[1:-1, 1:-1]
    flat[1:-1, 1:-1] = ((np.abs(z[1:-1, :-2] + z[1:-1, 2:] - 2 * c) < 1e-5 * c)
                        & (np.abs(z[:-2, 1:-1] + z[2:, 1:-1] - 2 * c) < 1e-5 * c))  # fmt: skip
    centre = flat[60:120, 110:210]  # the print
    assert centre.mean() > 0.9 and np.ptp(z[60:120, 110:210][centre]) > 0.05
    np.testing.assert_allclose(grid.depth_m[60:120, 110:210][centre],
                               z[60:120, 110:210][centre], rtol=2e-6)  # fmt: skip
    assert 1.0 < np.abs(grid.image.astype(float) - one.image).mean() < 20.0  # other sampling
