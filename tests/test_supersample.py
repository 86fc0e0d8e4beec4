"""A supersampled render's sub-pixels brought to the frame's pixels (pipeline/supersample.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.supersample import ONE_SURFACE_REL, reduce_passes

Z, IDX = "Depth.Z", "Index.X"
NORMAL = ("Normal.X", "Normal.Y", "Normal.Z")


def sub_pixel_centres(h: int, w: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) of the sub-pixel centres of an (h, w) frame in its own pixels (centres at
    integers)."""
    v, u = np.mgrid[: h * s, : w * s].astype(float)
    return (u + 0.5) / s - 0.5, (v + 0.5) / s - 0.5


@pytest.mark.parametrize("s", [2, 3])
def test_a_planes_depth_is_the_depth_at_the_pixels_centre(s):
    # a tilted plane: its inverse planar depth is affine in the image
    u, v = sub_pixel_centres(6, 8, s)
    inv = 0.30 + 0.004 * u - 0.002 * v
    rgba = np.random.default_rng(0).random((6 * s, 8 * s, 4))
    out = reduce_passes({Z: 1.0 / inv, "Combined": rgba}, s, depth=Z)
    uc, vc = np.meshgrid(np.arange(8.0), np.arange(6.0))
    np.testing.assert_allclose(out[Z], 1.0 / (0.30 + 0.004 * uc - 0.002 * vc), rtol=1e-6)
    # the mean depth would be off by the curvature of 1/inv: the test tells them apart
    mean_z = (1.0 / inv).reshape(6, s, 8, s).mean(axis=(1, 3))
    assert np.abs(mean_z / out[Z] - 1).max() > 1e-6
    want = rgba.reshape(6, s, 8, s, 4).mean(axis=(1, 3))
    assert out["Combined"].shape == (6, 8, 4)
    np.testing.assert_allclose(out["Combined"], want, rtol=1e-6)


def test_an_outline_pixel_is_the_surface_most_of_it_sees_never_a_blend():
    # a box (id 2, 1 m away) left of sub-pixel column c, the ground (id 1, 3 m) right of it
    h, w, s = 2, 4, 2
    ids = np.ones((h * s, w * s))
    z = np.full((h * s, w * s), 3.0)
    box = np.zeros((h * s, w * s), bool)
    box[:, :3] = True  # pixel 0: all box; pixel 1: one column of two box, one ground
    box[0, 3] = True  # pixel 1, top row: three of four sub-pixels box
    ids[box], z[box] = 2, 1.0
    n = np.zeros((h * s, w * s, 3))
    n[box] = [1.0, 0.0, 0.0]
    n[~box] = [0.0, 0.0, -1.0]
    ch = {Z: z, IDX: ids, **{k: n[..., i] for i, k in enumerate(NORMAL)}}
    out = reduce_passes(ch, s, depth=Z, index=IDX, normal=NORMAL)
    assert out[IDX][0, 1] == 2 and out[Z][0, 1] == 1.0  # 3 of 4: the box, its own depth
    assert out[IDX][1, 1] == 2 and out[Z][1, 1] == 1.0  # 2 of 4: the nearer
    assert out[IDX][0, 2] == 1 and out[Z][0, 2] == 3.0
    assert out[Z].dtype == np.float32 and set(np.unique(out[Z])) == {1.0, 3.0}  # no blend
    np.testing.assert_allclose(out[NORMAL[0]][0, 1], 1.0)  # the box's normal, unit
    np.testing.assert_allclose(out[NORMAL[2]][0, 2], -1.0)
    z1 = np.full((h * s, w * s), 3.0)
    z1[0, 2] = 1.0  # pixel 1: one sub-pixel of box
    out = reduce_passes({Z: z1, IDX: np.where(z1 < 2, 2.0, 1.0)}, s, depth=Z, index=IDX)
    assert out[IDX][0, 1] == 1 and out[Z][0, 1] == 3.0  # the ground


def test_one_surface_is_one_object_at_one_depth():
    # a print 1 mm over its backing, 2 m away: one surface by depth, two by the index
    z = np.full((2, 2), 2.0)
    z[:, 1] = 2.001
    assert (1 / 2.0 - 1 / 2.001) < ONE_SURFACE_REL / 2.0
    out = reduce_passes({Z: z}, 2, depth=Z)
    np.testing.assert_allclose(out[Z][0, 0], 1 / np.mean(1 / z), rtol=1e-7)
    ids = np.array([[3.0, 4.0], [3.0, 4.0]])
    out = reduce_passes({Z: z, IDX: ids}, 2, depth=Z, index=IDX)
    assert out[IDX][0, 0] == 3 and out[Z][0, 0] == pytest.approx(2.0)  # the print: the nearer
    # the sky (Cycles' 1e10 m) never wins against a surface in the pixel
    sky = np.array([[1e10, 1e10], [1e10, 5.0]])
    assert reduce_passes({Z: sky}, 2, depth=Z)[Z][0, 0] == 1e10
    sky[0, 1] = 5.0
    assert reduce_passes({Z: sky}, 2, depth=Z)[Z][0, 0] == 5.0


def test_one_sub_pixel_a_pixel_changes_nothing_and_bad_sizes_are_refused():
    ch = {Z: np.arange(12.0).reshape(3, 4) + 1, "x": np.ones((3, 4))}
    out = reduce_passes(ch, 1, depth=Z)
    assert all(np.array_equal(out[k], ch[k]) for k in ch)
    with pytest.raises(ValueError, match="not a multiple of 2"):
        reduce_passes(ch, 2, depth=Z)
    with pytest.raises(ValueError, match="depth"):
        reduce_passes({"x": np.ones((4, 4))}, 2, depth=Z)
