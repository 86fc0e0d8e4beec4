"""Pinhole camera model, body→camera extrinsics and the chessboard's geometry.

Intrinsics follow the OpenCV pixel convention: the centre of the top-left pixel is (0, 0), so the
principal point of a centred sensor is ``((W - 1) / 2, (H - 1) / 2)``. The sensor is fitted
horizontally (Blender's ``sensor_fit = 'HORIZONTAL'``): ``fx = fy = f_mm / sensor_width_mm * W``;
a 36 x 24 mm sensor rendered at 16:9 is cropped vertically.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from pipeline.config import BoardConfig, CameraConfig, WorldConfig
from pipeline.geometry import FloatArray, euler321_to_quat, quat_to_rotmat, transform


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in OpenCV pixel convention [px]."""

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int

    @property
    def K(self) -> FloatArray:
        """3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def intrinsics(camera: CameraConfig, width_px: int, height_px: int) -> Intrinsics:
    """Exact intrinsics of the configured camera rendered at ``width_px`` x ``height_px``.

    The vertical field of view follows from the horizontal fit; the frame must not be taller
    than the sensor allows (``H/W <= sensor_height/sensor_width``, checked for every preset by
    :meth:`pipeline.config.Config.validate`) or Blender would fit differently.
    """
    f_px = camera.focal_length_mm / camera.sensor_width_mm * width_px
    return Intrinsics(f_px, f_px, (width_px - 1) / 2.0, (height_px - 1) / 2.0, width_px, height_px)


def T_B_C(camera: CameraConfig) -> FloatArray:
    """4x4 transform mapping OpenCV camera coordinates to body coordinates."""
    roll, pitch, yaw = np.deg2rad(camera.R_B_C_euler321_deg)
    R = quat_to_rotmat(euler321_to_quat(roll, pitch, yaw))
    return transform(R, camera.p_B_C_m)


def T_B_C_mounted(camera: CameraConfig) -> FloatArray:
    """The camera as mounted: ``T_B_C @ T_err`` with the configured mount error (in C).

    Frames are rendered from it; the estimators and PnP use the nominal :func:`T_B_C`. With no
    mount error it is the nominal transform itself (the same array values).
    """
    T = T_B_C(camera)
    if not any(camera.mount_error_euler321_deg) and not any(camera.mount_error_m):
        return T
    roll, pitch, yaw = np.deg2rad(camera.mount_error_euler321_deg)
    return T @ transform(quat_to_rotmat(euler321_to_quat(roll, pitch, yaw)), camera.mount_error_m)


def rig_size(camera: CameraConfig) -> int:
    """How many cameras the rig has: cam0, a stereo partner, a forward camera
    (:func:`rig_T_B_C`)."""
    return 1 + int(camera.stereo_baseline_m > 0.0) + int(camera.forward_camera)


def rig_T_B_C(camera: CameraConfig, *, mounted: bool = True) -> list[FloatArray]:
    """The body-frame poses (4 x 4, OpenCV camera to body) of the rig's cameras, cam0 first:
    cam0 (:func:`T_B_C_mounted`, or the nominal :func:`T_B_C` with ``mounted=False``); with
    ``stereo_baseline_m`` its partner, ``T_B_C0 @ [I | (b, 0, 0)]`` (on cam0's right, the same
    orientation: a rectified pair); with ``forward_camera`` a forward-looking one at
    ``forward_p_B_C_m``, x_C to the body's right (-y_B), its optical axis along +x_B pitched
    down by ``forward_tilt_deg``, mounted exactly (cam0's mount error is its own and its
    partner's, which shares its bracket). Every camera has cam0's lens and sensor."""
    T0 = T_B_C_mounted(camera) if mounted else T_B_C(camera)
    out = [T0]
    if camera.stereo_baseline_m > 0.0:
        out.append(T0 @ transform(np.eye(3), [camera.stereo_baseline_m, 0.0, 0.0]))
    if camera.forward_camera:
        level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # x, y, z_C in B
        t = np.deg2rad(camera.forward_tilt_deg)
        pitch_down = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(t), np.sin(t)],
                               [0.0, -np.sin(t), np.cos(t)]])  # about x_C  # fmt: skip
        out.append(transform(level @ pitch_down, camera.forward_p_B_C_m))
    return out


def camera_pose(p_W: FloatArray, q_WB: FloatArray, T_BC: FloatArray) -> FloatArray:
    """Camera pose ``T_W_C = T_W_B @ T_B_C`` (4, 4) of the body pose ``p_W`` [m], ``q_WB`` (wxyz).

    The one place the body→camera chain is written: frames are rendered from it, synthetic and
    projected corners use it, and PnP inverts it (:func:`pipeline.vision.pnp.body_pose`).
    """
    return transform(quat_to_rotmat(np.asarray(q_WB)), np.asarray(p_W)) @ T_BC


def project(K: FloatArray, T_W_C: FloatArray, points_W: FloatArray) -> FloatArray:
    """Project world points (N, 3) [m] to pixels (N, 2) through camera pose ``T_W_C``.

    Points behind the camera project to NaN.
    """
    R_CW = T_W_C[:3, :3].T
    p_C = (np.asarray(points_W) - T_W_C[:3, 3]) @ R_CW.T
    uvw = p_C @ np.asarray(K).T
    uv = uvw[:, :2] / uvw[:, 2:3]
    uv[p_C[:, 2] <= 0] = np.nan
    return uv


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
