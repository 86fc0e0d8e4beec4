"""Synthetic chessboard frames drawn exactly through a pinhole model (no renderer needed).

The board sheet is drawn as a texture whose squares have an integer number of texels, warped
into the image by the exact plane-to-image homography ``K [r1 r2 t]`` on a supersampled grid and
box-filtered down, then lightly blurred and noised. The projected inner corners therefore are the
ground truth to a small fraction of a pixel; tests and benchmarks use this where no rendered
frames exist (calibration recovers a known K; detection timing and rates; PnP accuracy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike

from pipeline.board import board_corners_W, sheet_texture
from pipeline.camera import project
from pipeline.config import BoardConfig
from pipeline.errors import ConfigError
from pipeline.geometry import FloatArray, transform, transform_inv

Background = Literal["blank", "fractal", "tiles", "noise"]

#: texels per board square of the sheet texture (the squares are exact in texels)
TEXELS_PER_SQUARE = 160


@dataclass(frozen=True)
class SyntheticFrame:
    """One synthetic frame and its ground truth."""

    image: np.ndarray  # (H, W) uint8 grey
    T_W_C: FloatArray  # (4, 4) camera pose
    corners_px: FloatArray  # (N, 2) projected inner corners, board_corners_W order


def plane_homography(K: FloatArray, T_W_C: FloatArray) -> FloatArray:
    """3x3 homography mapping world-plane points ``(x_W, y_W, 1)`` (z_W = 0) to pixels."""
    T_C_W = transform_inv(T_W_C)
    return np.asarray(K) @ np.column_stack([T_C_W[:3, 0], T_C_W[:3, 1], T_C_W[:3, 3]])


def background(
    kind: Background, width_px: int, height_px: int, rng: np.random.Generator
) -> np.ndarray:
    """Background albedo (H, W) float32 in [0, 1].

    ``blank``: uniform grey. ``fractal``: multi-octave blurred noise (asphalt/concrete-like
    ground). ``tiles``: random grey rectangles with straight edges and corners (adversarial for a
    chessboard detector). ``noise``: independent uniform noise per pixel.
    """
    shape = (height_px, width_px)
    if kind == "blank":
        return np.full(shape, 0.45, np.float32)
    if kind == "noise":
        return rng.random(shape, dtype=np.float32)
    if kind == "fractal":
        # Octave k: white noise on a grid 2^k times coarser, blurred, upsampled (cheap for large k).
        out = np.zeros(shape, np.float32)
        for octave in range(6):
            f = 2**octave
            small = (max(2, width_px // f), max(2, height_px // f))
            layer: np.ndarray = rng.standard_normal((small[1], small[0]), dtype=np.float32)
            layer = cv2.GaussianBlur(layer, (0, 0), 0.7)
            if f > 1:
                layer = cv2.resize(layer, (width_px, height_px), interpolation=cv2.INTER_LINEAR)
            out += layer / (layer.std() + 1e-9) * 0.8**octave
        out = (out - out.mean()) / (out.std() + 1e-9)
        return np.clip(0.45 + 0.12 * out, 0.0, 1.0)
    if kind == "tiles":
        out = np.full(shape, 0.5, np.float32)
        n = int(rng.integers(150, 400))
        for _ in range(n):
            w, h = (int(v) for v in rng.integers(8, max(16, width_px // 12), 2))
            x, y = int(rng.integers(0, width_px)), int(rng.integers(0, height_px))
            out[y : y + h, x : x + w] = rng.random()
        return out
    raise ValueError(f"unknown background {kind!r}")


def draw_frame(
    K: FloatArray,
    T_W_C: FloatArray | None,
    board: BoardConfig,
    width_px: int,
    height_px: int,
    rng: np.random.Generator,
    *,
    ground: Background = "fractal",
    blur_sigma_px: float = 0.6,
    noise_std: float = 0.01,
    gain_range: tuple[float, float] = (0.8, 1.1),
    supersample: int = 2,
) -> np.ndarray:
    """Draw a grey frame (H, W) uint8 of the board seen from ``T_W_C`` over a background.

    Parameters
    ----------
    K : (3, 3) intrinsics [px], OpenCV pixel convention.
    T_W_C : (4, 4) camera pose, or None for a frame without the board.
    ground : background kind (see :func:`background`), drawn in image space.
    blur_sigma_px : Gaussian blur [px] (optics / pixel filter).
    noise_std : additive Gaussian noise std [fraction of full scale].
    gain_range : a smooth illumination gradient spans this multiplicative range.
    supersample : samples per pixel per axis for anti-aliasing.
    """
    img = background(ground, width_px, height_px, rng)
    if T_W_C is not None:
        tex, A = sheet_texture(board, TEXELS_PER_SQUARE)
        s = supersample
        # Supersampled pixel centres: x_ss = s * x + (s - 1) / 2.
        S = np.array([[s, 0.0, (s - 1) / 2.0], [0.0, s, (s - 1) / 2.0], [0.0, 0.0, 1.0]])
        H_ss = S @ plane_homography(K, T_W_C) @ np.linalg.inv(A)
        size = (width_px * s, height_px * s)
        flags = cv2.INTER_LINEAR
        sheet = cv2.warpPerspective(tex, H_ss, size, flags=flags, borderValue=(0.0,))
        alpha = cv2.warpPerspective(np.ones_like(tex), H_ss, size, flags=flags, borderValue=(0.0,))
        sheet = cv2.resize(sheet, (width_px, height_px), interpolation=cv2.INTER_AREA)
        alpha = cv2.resize(alpha, (width_px, height_px), interpolation=cv2.INTER_AREA)
        img = img * (1.0 - alpha) + sheet
    lo, hi = gain_range
    angle = rng.uniform(0, 2 * np.pi)
    yy, xx = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    ramp = (np.cos(angle) * xx / width_px + np.sin(angle) * yy / height_px + 1.0) / 2.0
    img = img * (lo + (hi - lo) * ramp)
    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px)
    if noise_std > 0:
        img = img + np.float32(noise_std) * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def look_at_T_W_C(p_W_C: ArrayLike, target_W: ArrayLike, roll_rad: float) -> FloatArray:
    """Camera pose at ``p_W_C`` with its optical axis through ``target_W``.

    ``roll_rad`` rotates the image about the optical axis; at 0 the image x axis is the
    horizontal direction closest to +x_W (for a camera looking straight down: image x = +x_W,
    image y = -y_W, as the default body-mounted camera at zero yaw).
    """
    p = np.asarray(p_W_C, dtype=np.float64)
    z = np.asarray(target_W, dtype=np.float64) - p
    z /= np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, -1.0, 0.0])
    x = ref - z * (ref @ z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s_ = np.cos(roll_rad), np.sin(roll_rad)
    x, y = c * x + s_ * y, -s_ * x + c * y
    return transform(np.column_stack([x, y, z]), p)


def board_in_view(
    K: FloatArray, T_W_C: FloatArray, board: BoardConfig, width_px: int, height_px: int,
    margin_px: float,
) -> bool:  # fmt: skip
    """True if every inner corner projects at least ``margin_px`` inside the image."""
    uv = project(K, T_W_C, board_corners_W(board))
    if not np.all(np.isfinite(uv)):
        return False
    return bool(
        np.all(uv[:, 0] >= margin_px) and np.all(uv[:, 0] <= width_px - 1 - margin_px)
        and np.all(uv[:, 1] >= margin_px) and np.all(uv[:, 1] <= height_px - 1 - margin_px)
    )  # fmt: skip


def sample_views(
    K: FloatArray,
    board: BoardConfig,
    width_px: int,
    height_px: int,
    n: int,
    rng: np.random.Generator,
    *,
    distance_m: tuple[float, float],
    tilt_deg: tuple[float, float],
    roll_deg: float,
    target_jitter_m: float,
    margin_px: float,
    max_tries: int = 100_000,
) -> list[FloatArray]:
    """``n`` camera poses looking at the board, every inner corner in view (rejection sampling).

    Distribution: distance to the aim point uniform in ``distance_m``; the optical axis tilted
    from the vertical by an angle uniform in ``tilt_deg`` towards an azimuth uniform in [0, 2π);
    the aim point uniform within ±``target_jitter_m`` of the board centre in x and y; the image
    rolled about the optical axis by an angle uniform in ±``roll_deg``. Draws that leave a corner
    closer than ``margin_px`` to the image border are rejected.
    """
    out: list[FloatArray] = []
    for _ in range(max_tries):
        if len(out) == n:
            return out
        d = rng.uniform(*distance_m)
        tilt = np.deg2rad(rng.uniform(*tilt_deg))
        az = rng.uniform(0.0, 2 * np.pi)
        target = np.array([*rng.uniform(-target_jitter_m, target_jitter_m, 2), 0.0])
        direction = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
        T = look_at_T_W_C(
            target + d * direction, target, np.deg2rad(rng.uniform(-roll_deg, roll_deg))
        )
        if board_in_view(K, T, board, width_px, height_px, margin_px):
            out.append(T)
    raise ConfigError(
        f"vision.calibration: could not draw {n} views with every inner corner in view in "
        f"{max_tries} tries (distance_m, tilt_deg or margin_frac too tight for this camera)"
    )


def synthetic_frame(
    K: FloatArray, T_W_C: FloatArray, board: BoardConfig, width_px: int, height_px: int,
    rng: np.random.Generator, **draw_kwargs: object,
) -> SyntheticFrame:  # fmt: skip
    """A board frame with its ground truth (see :func:`draw_frame` for ``draw_kwargs``)."""
    img = draw_frame(K, T_W_C, board, width_px, height_px, rng, **draw_kwargs)  # type: ignore[arg-type]
    return SyntheticFrame(img, T_W_C, project(K, T_W_C, board_corners_W(board)))
