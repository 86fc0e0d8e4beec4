"""The board and the world's shapes the renderer builds: the chessboard's corners (printed
and on the sheet's true surface), the sheet's shape and its backing's footprint, its printed
image, and the clouds' shadow pattern.

A world-builder module (:data:`pipeline.files.world.BUILDER_MODULES`): editing it changes every
world's cache key.
"""

from __future__ import annotations

import functools

import numpy as np

from pipeline.config import BoardConfig, WorldConfig
from pipeline.geometry import FloatArray


def board_corners_W(board: BoardConfig) -> FloatArray:
    """World coordinates (N, 3) [m] of the inner corners, N = (sx-1)(sy-1).

    Row-major over the grid: index ``k = j * (sx - 1) + i`` with ``i`` along +x_W and ``j``
    along +y_W; the grid is centred on the world origin and lies at z = 0 (the paper's surface):
    the printed layout, the model calibration and PnP assume. Where the sheet curls the true
    corners are :func:`board_corners_true_W`.
    """
    nx, ny = board.inner_corners
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    x = (i.ravel() - (nx - 1) / 2.0) * board.square_m
    y = (j.ravel() - (ny - 1) / 2.0) * board.square_m
    return np.column_stack([x, y, np.zeros_like(x)])


def sheet_half_sides_m(board: BoardConfig) -> tuple[float, float]:
    """Half sides (x_W, y_W) [m] of the printed sheet (squares and margin)."""
    return board.sheet_half_sides_m


def footprint_half_sides_m(board: BoardConfig) -> tuple[float, float]:
    """Half sides (x_W, y_W) [m] of what lies on the ground: the sheet, or its backing
    (``backing_border_m`` wider each side) where it has one."""
    return board.footprint_half_sides_m


def board_surface_z_m(board: BoardConfig, x_m: FloatArray, y_m: FloatArray) -> FloatArray:
    """Height [m] above z = 0 of the print's top at the printed position (x, y) [m].

    ``curl_m (x / X)² + sag_m (y / Y)² + waviness_m (1 + w(x, y)) / 2`` with X, Y the sheet's
    half sides (squares and margin) and ``w`` in [-1, 1] the mean of three plane waves of
    wavelength ``waviness_wavelength_m``, their directions and phases drawn from
    ``shape_seed``. The sheet rests on its lowest point (0 at the centre without waviness). The
    print follows the surface over (x, y): the arc length a curl adds is ignored (< 0.02 mm for
    3 mm over the sheet's half side).
    """
    x, y = np.asarray(x_m, float), np.asarray(y_m, float)
    X, Y = sheet_half_sides_m(board)
    z = board.curl_m * (x / X) ** 2 + board.sag_m * (y / Y) ** 2
    if board.waviness_m > 0.0:
        rng = np.random.default_rng(np.random.SeedSequence([board.shape_seed, 0xB0A2]))
        angle, phase = rng.uniform(0.0, np.pi, 3), rng.uniform(0.0, 2 * np.pi, 3)
        k = 2 * np.pi / board.waviness_wavelength_m
        w = sum(np.cos(k * (np.cos(a) * x + np.sin(a) * y) + f) for a, f in zip(angle, phase))
        z = z + board.waviness_m * (1.0 + w / 3.0) / 2.0
    return np.asarray(z)


def board_corners_true_W(board: BoardConfig) -> FloatArray:
    """World coordinates (N, 3) [m] of the inner corners on the print's true surface
    (:func:`board_surface_z_m`), in :func:`board_corners_W` order: the ground truth frames are
    rendered with and annotations export. Equal to :func:`board_corners_W` for a flat sheet."""
    c = board_corners_W(board)
    c[:, 2] = board_surface_z_m(board, c[:, 0], c[:, 1])
    return c


#: texels a side of the cloud mask's tile, and its size in units of cloud_scale_m
CLOUD_TEXELS = 256
CLOUD_TILE_SCALES = 8.0


@functools.lru_cache(maxsize=4)
def cloud_mask(world: WorldConfig) -> tuple[np.ndarray, float]:
    """The clouds' shadow pattern: a periodic tile (``CLOUD_TEXELS``², float32 in [0, 1], 1
    under a cloud) and its side on the ground [m].

    A seeded field (``cloud_seed``) of white noise low-passed in Fourier space at features of
    ``cloud_scale_m`` (so the tile repeats seamlessly every ``CLOUD_TILE_SCALES`` of them),
    cut at its ``1 - cloud_cover`` quantile with a soft edge of a tenth of a feature: the
    share of the ground under a cloud is ``cloud_cover`` (a cloud's shadow stops
    ``cloud_opacity`` of the sun, not of the sky: the renderer applies it to the sun's
    shadow rays only).
    """
    n, side = CLOUD_TEXELS, CLOUD_TILE_SCALES * world.cloud_scale_m
    rng = np.random.default_rng(np.random.SeedSequence([world.cloud_seed, 0xC10D]))
    k = np.fft.fftfreq(n, d=side / n)  # cycles per metre
    k2 = k[:, None] ** 2 + k[None, :] ** 2
    spectrum = np.fft.fft2(rng.standard_normal((n, n))) * np.exp(-k2 * world.cloud_scale_m**2)
    field = np.real(np.fft.ifft2(spectrum))
    if world.cloud_cover <= 0.0:
        return np.zeros((n, n), np.float32), side
    if world.cloud_cover >= 1.0:
        return np.ones((n, n), np.float32), side
    cut = np.quantile(field, 1.0 - world.cloud_cover)
    width = 0.1 * np.std(field)
    z = np.clip((field - cut) / width + 0.5, 0.0, 1.0)
    return (z * z * (3.0 - 2.0 * z)).astype(np.float32), side


def board_outline_W(board: BoardConfig) -> FloatArray:
    """World corners (4, 3) [m] of the printed sheet (squares plus white margin), CCW from -x-y."""
    hx = board.squares_x * board.square_m / 2.0 + board.margin_m
    hy = board.squares_y * board.square_m / 2.0 + board.margin_m
    return np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])


@functools.lru_cache(maxsize=8)
def sheet_texture(board: BoardConfig, texels_per_square: int) -> tuple[np.ndarray, FloatArray]:
    """The printed sheet as an albedo image, and the map from the board plane to its texels.

    Returns the texture (H, W) float32 of linear albedo, row 0 along the -y_W edge and column
    0 along the -x_W edge, every square exactly ``texels_per_square`` texels wide and the
    margin rounded to whole texels; and the 3x3 map from world-plane ``(x_W, y_W, 1)`` [m] to
    texel coordinates ``(u, v, 1)`` whose integers are texel centres (texel ``u`` covers
    ``[u - 0.5, u + 0.5)``). Square (a, b), a along +x_W from the -x edge, b along +y_W, is
    black when ``a + b`` is even, as the world's mesh board (:func:`board_corners_W` order).
    """
    t = texels_per_square
    m = _margin_texels(board, t)
    a = np.arange(board.squares_x * t) // t
    b = np.arange(board.squares_y * t) // t
    squares = np.where((a[None, :] + b[:, None]) % 2 == 0, board.black_albedo, board.white_albedo)
    tex = np.pad(squares, m, constant_values=board.white_albedo).astype(np.float32)
    texel_per_m = t / board.square_m
    hx, hy = sheet_half_extent_m(board, t)
    # Texel centre u covers x in [u, u+1) / texel_per_m - hx: u = (x + hx) * s - 0.5.
    A = np.array(
        [
            [texel_per_m, 0.0, hx * texel_per_m - 0.5],
            [0.0, texel_per_m, hy * texel_per_m - 0.5],
            [0, 0, 1],
        ]
    )
    return tex, A


def sheet_half_extent_m(board: BoardConfig, texels_per_square: int) -> tuple[float, float]:
    """Half sides (x_W, y_W) [m] of the sheet of :func:`sheet_texture` (margin in whole texels)."""
    pad_m = _margin_texels(board, texels_per_square) * board.square_m / texels_per_square
    return (board.squares_x * board.square_m / 2.0 + pad_m,
            board.squares_y * board.square_m / 2.0 + pad_m)  # fmt: skip


def _margin_texels(board: BoardConfig, texels_per_square: int) -> int:
    """The white margin of :func:`sheet_texture` in whole texels."""
    return int(round(board.margin_m / board.square_m * texels_per_square))
