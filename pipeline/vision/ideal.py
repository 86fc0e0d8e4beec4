"""The ideal reference image: the board and ground through the exact pinhole, no path tracing.

Every pixel is the pixel filter's weighted mean of the scene radiance point-sampled at
``samples`` positions per pixel (a rank-1 lattice: :func:`lattice`): the ray of each sample is
intersected with the board's plane (z = 0, the paper's surface) by the exact plane-to-image
homography, and the radiance is the Lambertian ``albedo · E / π`` of what it hits (a black or
white square, the white margin, or a uniform ground). The pixel filter is the preset's, as
Cycles applies it (separable, ``f(x) f(y)``: :func:`filter_weights`), so the ideal image
differs from a Cycles
frame only by what path tracing adds: sampling noise, shading, the textured ground, shadows.
Only the board's footprint (plus the filter's reach) is sampled; the rest is ground.

Irradiance ``E`` (horizontal plane): the sun lamp's strength (its luminance:
:func:`pipeline.sun.sun_lamp`) times ``sin(elevation)``, plus
``π · sky_strength`` (a uniform sky of unit radiance: an approximation of the physical sky,
which is dim next to the sun). Ground albedo: the mean of the world's ground palette
(:data:`GROUND_MEAN_ALBEDO`). Motion blur: the mean of the images at the exposure keys.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.board import board_outline_W
from pipeline.config import BoardConfig, RenderPreset, WorldConfig
from pipeline.errors import ConfigError
from pipeline.geometry import FloatArray
from pipeline.sun import sun_lamp
from pipeline.vision.synthetic import plane_homography

#: the mean linear albedo of each ground of the world, as rendered (a view of 6.4 x 3.6 m
#: under the uniform sky, tests/test_ground.py; rounded)
GROUND_MEAN_ALBEDO = {"asphalt": 0.065, "concrete": 0.24, "grass": 0.05, "gravel": 0.22,
                      "floor": 0.42}  # fmt: skip


#: the filter's support as a multiple of its width, as Cycles builds its filter table
SUPPORT = {"box": 1.0, "gaussian": 3.0, "blackman_harris": 2.0}


def filter_weights(kind: str, width_px: float, x: FloatArray) -> FloatArray:
    """Cycles' 1-D pixel filter of width ``width_px`` at offsets ``x`` [px] (unnormalised).

    Cycles evaluates the filter over a support of ``W = SUPPORT[kind] · width`` (box: ``width``,
    Gaussian: 3 ``width``, Blackman-Harris: 2 ``width``): Gaussian ``exp(-2 (6 x / W)²)``,
    Blackman-Harris the 4-term window over ``[-W/2, W/2]``; it samples x and y independently.
    """
    if kind not in SUPPORT:
        raise ConfigError(f"ideal renderer: unknown pixel filter {kind!r}")
    W = SUPPORT[kind] * width_px
    inside = np.abs(x) <= W / 2.0
    if kind == "box":
        w = np.ones_like(x)
    elif kind == "gaussian":
        w = np.exp(-2.0 * (6.0 * x / W) ** 2)
    else:
        v = 2.0 * np.pi * (x / W + 0.5)
        w = 0.35875 - 0.48829 * np.cos(v) + 0.14128 * np.cos(2 * v) - 0.01168 * np.cos(3 * v)
    return np.where(inside, w, 0.0)


def scene_radiance(board: BoardConfig, world: WorldConfig) -> tuple[float, float, float]:
    """Lambertian radiance of (black square, the print's white, ground) under the sun and sky
    (or the indoor panels and their bounce)."""
    if world.ground_texture not in GROUND_MEAN_ALBEDO:
        raise ConfigError(f"ideal renderer: no albedo for ground {world.ground_texture!r}")
    if world.lighting == "indoor":  # the panels, and their bounce as a uniform radiance
        E = world.indoor_irradiance_W_m2 * (1.0 + world.indoor_ambient)
    else:
        strength, _ = sun_lamp(world.sun_strength_W_m2, world.sun_elevation_deg, world.sun_colour)
        E = strength * np.sin(np.deg2rad(world.sun_elevation_deg))  # its luminance
        E += np.pi * world.sky_strength
    to_L = E / np.pi
    return (board.black_albedo * to_L, board.white_albedo * to_L,
            GROUND_MEAN_ALBEDO[world.ground_texture] * to_L)  # fmt: skip


def lattice(n: int) -> FloatArray:
    """``n`` sample offsets (n, 2) in the unit pixel cell, centred on 0: the Fibonacci
    rank-1 lattice ``((k + ½) / n, frac(k φ))``, so an edge's position is resolved to about
    1/n px in every direction (a square grid of the same count resolves only 1/√n)."""
    k = np.arange(n)
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    return np.column_stack([(k + 0.5) / n, np.mod(k * golden + 0.5 / n, 1.0)]) - 0.5


def ideal_frame(
    K: FloatArray,
    T_W_C: FloatArray,
    board: BoardConfig,
    world: WorldConfig,
    preset: RenderPreset,
    *,
    samples: int = 256,
) -> FloatArray:
    """Linear grey radiance (H, W) of the board seen from camera ``T_W_C`` (module docstring).

    ``samples`` per pixel on :func:`lattice`; each lattice offset is one image of point
    samples, filtered by the separable pixel filter shifted by that offset.
    """
    W, H = preset.width_px, preset.height_px
    L_black, L_white, L_ground = scene_radiance(board, world)
    out = np.full((H, W), L_ground, dtype=np.float64)
    Hm = plane_homography(K, T_W_C)
    uvw = np.column_stack([board_outline_W(board)[:, :2], np.ones(4)]) @ Hm.T
    if np.any(uvw[:, 2] <= 0):  # the sheet is (partly) behind the camera
        return out
    uv = uvw[:, :2] / uvw[:, 2:3]
    kind, width = preset.pixel_filter, preset.pixel_filter_width_px
    r = int(np.ceil(SUPPORT[kind] * width / 2.0 + 0.5))  # the filter's reach in whole pixels
    u0, v0 = (max(int(np.floor(a)) - r - 1, 0) for a in uv.min(axis=0))
    u1 = min(int(np.ceil(uv[:, 0].max())) + r + 1, W - 1)
    v1 = min(int(np.ceil(uv[:, 1].max())) + r + 1, H - 1)
    if u0 > u1 or v0 > v1:
        return out
    # sample cells: pixels u0 - r .. u1 + r (their lattice points reach pixels u0 .. u1)
    cu = np.arange(u0 - r, u1 + r + 1, dtype=np.float64)
    cv = np.arange(v0 - r, v1 + r + 1, dtype=np.float64)
    taps = np.arange(-r, r + 1, dtype=np.float64)
    Hinv = np.linalg.inv(Hm)
    hx = board.squares_x * board.square_m / 2.0
    hy = board.squares_y * board.square_m / 2.0
    ox, oy = hx + board.margin_m, hy + board.margin_m
    acc = np.zeros((len(cv) - 2 * r, len(cu) - 2 * r))
    norm = 0.0
    for dx, dy in lattice(samples):
        # the sample points' board coordinates, by the inverse homography (outer sums: the
        # cells' u run along the rows, their v down the columns)
        U, V = (cu + dx)[None, :], (cv + dy)[:, None]
        w = Hinv[2, 0] * U + Hinv[2, 1] * V + Hinv[2, 2]
        x = (Hinv[0, 0] * U + Hinv[0, 1] * V + Hinv[0, 2]) / w
        y = (Hinv[1, 0] * U + Hinv[1, 1] * V + Hinv[1, 2]) / w
        a = np.floor((x + hx) / board.square_m)
        b = np.floor((y + hy) / board.square_m)
        in_squares = (a >= 0) & (a < board.squares_x) & (b >= 0) & (b < board.squares_y)
        on_sheet = (np.abs(x) <= ox) & (np.abs(y) <= oy) & (w > 0)
        black = in_squares & ((a + b) % 2 == 0)  # as the world's sheet (board.sheet_texture)
        L = np.where(on_sheet, np.where(black, L_black, L_white), L_ground)
        # pixel u gets sample cell u + t (t in taps) with weight f(t + dx) f(t + dy)
        wx = filter_weights(kind, width, taps + dx)
        wy = filter_weights(kind, width, taps + dy)
        rows = wy[0] * L[: acc.shape[0], :]
        for i in range(1, len(taps)):
            rows += wy[i] * L[i : i + acc.shape[0], :]
        for j in range(len(taps)):
            acc += wx[j] * rows[:, j : j + acc.shape[1]]
        norm += wx.sum() * wy.sum()
    out[v0 : v1 + 1, u0 : u1 + 1] = acc / norm
    return out


def ideal_exposure(
    keys: Sequence[FloatArray],
    K: FloatArray,
    board: BoardConfig,
    world: WorldConfig,
    preset: RenderPreset,
    *,
    samples: int = 256,
) -> FloatArray:
    """The mean of :func:`ideal_frame` over camera poses ``keys`` (a global-shutter exposure)."""
    frames = [ideal_frame(K, T, board, world, preset, samples=samples) for T in keys]
    return np.mean(frames, axis=0)
