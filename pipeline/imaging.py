"""The camera's image sensor: linear radiance → electrons → digital numbers → an encoded image.

The model is the linear camera model of EMVA 1288 (release 4.0, §2), applied to the linear
radiance Blender renders (``Combined`` pass), before any tone curve. For a pixel of signal
radiance ``L`` (after the lens's vignetting and the colour filter):

    μ_e   = L η t (1 + PRNU) + (i_d + i_hot) t      mean electrons in the exposure time t
    e     ~ Poisson(μ_e) + DSNU + n_r,   n_r ~ N(0, σ_r²)
    DN    = clip(round(K e + D), 0, 2^b - 1),   K = g (2^b - 1) / W

with ``η`` the photon count (``electrons_per_radiance_s``: optics, aperture, quantum efficiency
and pixel area in one number), ``t`` the exposure time, ``W`` the full-well capacity [e⁻],
``g`` the analogue gain (``iso / base_iso``), ``K`` the system gain [DN/e⁻], ``σ_r`` the read
noise [e⁻], ``D`` the dark offset [DN] and ``b`` the ADC bits. ``PRNU`` (a gain, ``prnu_pct``),
``DSNU`` (an offset, ``dsnu_e``) and the hot pixels (``hot_pixel_fraction`` of them with the
dark current ``hot_pixel_e_s``) are the camera unit's fixed pattern, drawn once from
``sensor_seed`` (:func:`fixed_pattern`); ``i_d`` is the mean dark current.

Exposure (``exposure``): ``auto`` meters the frame (the ``auto_percentile`` of its luminance)
and takes the gain that brings it to ``target_fraction`` of full scale, between ``base_iso``
and ``max_iso``, at the exposure time given (the preset's shutter: shutter priority, so the
rendered blur is the exposure's own); at less light the same brightness is made of fewer
electrons and the shot noise grows as √g; a scene too bright for the base gain clips.
``manual`` keeps ``iso``. The exposure time (``exposure_time``) is the preset's, or ``auto``:
:func:`auto_exposure_time_s`, chosen before the frame is rendered so that its blur is the time's
own. ``fixed`` is the idealised camera of the earlier model: the radiance
``reference_radiance`` reaches ``target_fraction`` whatever the exposure time.

The colour filter (``color_filter``): ``rgb`` gives each pixel three values (an idealised
sensor); ``rggb`` a Bayer mosaic (R at row 0, column 0), each pixel the electrons of its own
channel, demosaiced by OpenCV (``demosaic``); ``mono`` no filter: each pixel collects the light
of all three channels (about three times a colour pixel's) and the image is grey. Vignetting
(:func:`vignetting`) multiplies the radiance first: the natural cos⁴ fall-off of the pixel's
ray and a mechanical one towards the corners; the optical low-pass filter (``olpf_px``,
:func:`olpf_kernel`) then spreads it before the colour filter samples it.

The digital numbers are brought back to radiance units (the target level shown as
``reference_radiance``, so auto exposure normalises the brightness) and encoded like Blender's
``Standard`` view transform: the sRGB transfer curve, then 8 or 16 bits, optionally JPEG at
``jpeg_quality``. With a fixed exposure and the noise switched off the model reproduces the
noiseless encoding up to the ADC's quantisation (tested).

Pure: the random draws come from the generator passed in (the fixed pattern from its own seed).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from pipeline.config import ImagingConfig
from pipeline.errors import InputError
from pipeline.geometry import FloatArray

#: Rec. 709 luminance weights (linear RGB)
LUMA = np.array([0.2126, 0.7152, 0.0722])

#: the channel (0 R, 1 G, 2 B) of each pixel of a 2 x 2 RGGB tile, by (row % 2, column % 2)
RGGB = np.array([[0, 1], [1, 2]])

#: OpenCV's name of an RGGB mosaic (R at (0, 0)) is Bayer "BG" (its naming starts at (1, 1))
_DEMOSAIC = {"bilinear": cv2.COLOR_BayerBG2RGB, "edge_aware": cv2.COLOR_BayerBG2RGB_EA}

#: the key of the fixed-pattern streams next to ``sensor_seed``
_SENSOR_KEY = 0x5E45


@dataclass(frozen=True)
class Exposure:
    """The exposure of one frame.

    Attributes
    ----------
    time_s : float
        The exposure time [s].
    gain : float
        The analogue gain ``g = iso / base_iso``.
    electrons_per_radiance : float
        Mean signal electrons a unit of signal radiance gives in this exposure (``η t``; fixed:
        ``f_t W / (g L_ref)``) [e⁻].
    system_gain_dn_per_e : float
        ``K`` [DN/e⁻].
    """

    time_s: float
    gain: float
    electrons_per_radiance: float
    system_gain_dn_per_e: float

    def iso(self, cfg: ImagingConfig) -> float:
        """The ISO the gain stands for."""
        return self.gain * cfg.base_iso


def vignetting(cfg: ImagingConfig, K: FloatArray, width: int, height: int) -> FloatArray:
    """The relative illumination (H, W) of the image plane: 1 on the axis.

    Natural (``vignetting_cos4``): ``cos⁴ θ = 1 / (1 + x² + y²)²`` of the pixel's pinhole ray
    ``(x, y) = ((u - c_x) / f_x, (v - c_y) / f_y)``. Mechanical: ``1 - d s(z)`` with ``d``
    ``vignetting_mechanical_depth``, ``s`` the smoothstep ``z² (3 - 2 z)`` and ``z`` the pixel's
    distance from the principal point as a fraction of the half-diagonal, rescaled from
    ``vignetting_mechanical_start`` (0) to the corner (1).
    """
    u = (np.arange(width, dtype=np.float64) - K[0, 2])[None, :]
    v = (np.arange(height, dtype=np.float64) - K[1, 2])[:, None]
    out = np.ones((height, width))
    if cfg.vignetting_cos4:
        out = out / (1.0 + (u / K[0, 0]) ** 2 + (v / K[1, 1]) ** 2) ** 2
    start, depth = cfg.vignetting_mechanical_start, cfg.vignetting_mechanical_depth
    if depth > 0.0 and start < 1.0:
        rho = np.hypot(u, v) / np.hypot(0.5 * width, 0.5 * height)
        z = np.clip((rho - start) / (1.0 - start), 0.0, 1.0)
        out = out * (1.0 - depth * z * z * (3.0 - 2.0 * z))
    return out


def olpf_kernel(separation_px: float) -> FloatArray:
    """The optical low-pass filter's 1-D kernel on the pixel grid (odd length, sum 1).

    A birefringent plate pair splits each point into four spots, ``separation_px`` apart along
    x and along y, centred on the point (a real filter's half-pixel offset is the principal
    point's, which calibration absorbs: here the truth's K stays the image's). Along each axis
    that is two half-weight spots at ±d/2, each spread linearly over its two nearest pixels. At
    d = 1 px the kernel is [1/4, 1/2, 1/4]: its MTF cos²(π f) is zero at the pixel grid's
    Nyquist frequency, like the plate's |cos(π f d)|, and a little lower below it.
    """
    half = 0.5 * float(separation_px)
    n = int(np.floor(half)) + 1
    taps = np.zeros(2 * n + 1)
    for pos in (-half, half):
        lo = int(np.floor(pos))
        w = pos - lo
        taps[lo + n] += 0.5 * (1.0 - w)
        taps[lo + n + 1] += 0.5 * w
    return taps


def optical_lowpass(cfg: ImagingConfig, rgb: FloatArray) -> FloatArray:
    """The radiance (H, W, C) through the optical low-pass filter (``olpf_px``; 0: as it is);
    the image's edges are mirrored."""
    if cfg.olpf_px <= 0.0:
        return rgb
    k = olpf_kernel(cfg.olpf_px)
    out = cv2.sepFilter2D(np.ascontiguousarray(rgb, np.float64), cv2.CV_64F, k, k,
                          borderType=cv2.BORDER_REFLECT_101)  # fmt: skip
    return np.asarray(out, np.float64).reshape(rgb.shape)


def camera_unit(cfg: ImagingConfig, camera: int) -> ImagingConfig:
    """The sensor of camera ``camera`` of a rig: ``cfg`` itself for cam0, else the same model
    with a fixed pattern of its own (a ``sensor_seed`` drawn from cam0's and the camera's
    index, so no camera of one rig shares another flight's cam0 pattern)."""
    if camera == 0:
        return cfg
    state = np.random.SeedSequence([cfg.sensor_seed, _SENSOR_KEY, camera]).generate_state(1)
    return replace(cfg, sensor_seed=int(state[0] % (2**31 - 1)))


@lru_cache(maxsize=4)
def _pattern_draws(sensor_seed: int, height: int, width: int, channels: int) -> tuple:
    rng = np.random.default_rng(np.random.SeedSequence([sensor_seed, _SENSOR_KEY, height, width]))
    shape = (height, width, channels)
    gain, offset, hot = rng.standard_normal(shape), rng.standard_normal(shape), rng.random(shape)
    for a in (gain, offset, hot):
        a.setflags(write=False)
    return gain, offset, hot


def fixed_pattern(
    cfg: ImagingConfig, height: int, width: int, channels: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The camera unit's fixed pattern: PRNU gain, DSNU offset [e⁻], hot-pixel dark current
    [e⁻/s], each (H, W, channels), drawn from ``sensor_seed`` and the frame size only (so a
    camera keeps its pattern across runs, frames and exposures)."""
    gain, offset, hot = _pattern_draws(cfg.sensor_seed, height, width, channels)
    hot_rate = np.where(hot < cfg.hot_pixel_fraction, cfg.hot_pixel_e_s, 0.0)
    return 1.0 + 0.01 * cfg.prnu_pct * gain, cfg.dsnu_e * offset, hot_rate


def sensor_signal(cfg: ImagingConfig, linear_rgb: FloatArray, K: FloatArray) -> FloatArray:
    """The signal radiance each pixel collects, (H, W, 3) for ``rgb``, else (H, W, 1): the
    vignetted radiance through the optical low-pass filter and the colour filter (``rggb``: its
    own channel; ``mono``: all three)."""
    rgb = np.clip(np.asarray(linear_rgb, float)[..., :3], 0.0, None)
    H, W = rgb.shape[:2]
    rgb = optical_lowpass(cfg, rgb * vignetting(cfg, K, W, H)[..., None])
    if cfg.color_filter == "rgb":
        return rgb
    if cfg.color_filter == "mono":
        return rgb.sum(axis=2, keepdims=True)
    channel = RGGB[np.arange(H)[:, None] % 2, np.arange(W)[None, :] % 2]
    return np.take_along_axis(rgb, channel[..., None], axis=2)


def _metered(cfg: ImagingConfig, signal: FloatArray) -> float:
    """The metered value of a frame's signal: the ``auto_percentile`` of its luminance (of the
    mono signal itself; of a mosaic, of its 2 x 2 tiles' luminance)."""
    if signal.shape[2] == 3:
        luma = signal @ LUMA
    elif cfg.color_filter == "mono":
        luma = signal[..., 0]
    else:  # RGGB tiles: R, mean G, B
        H, W = (signal.shape[0] // 2) * 2, (signal.shape[1] // 2) * 2
        s = signal[:H, :W, 0]
        r, g, b = s[0::2, 0::2], 0.5 * (s[0::2, 1::2] + s[1::2, 0::2]), s[1::2, 1::2]
        luma = LUMA[0] * r + LUMA[1] * g + LUMA[2] * b
    return float(np.percentile(luma, cfg.auto_percentile))


def auto_exposure_time_s(cfg: ImagingConfig, metered_radiance: float) -> float:
    """The exposure time [s] a camera's program exposure chooses (``exposure_time: auto``).

    The time that brings ``metered_radiance`` (the print's white, from the world's light: what
    the ``auto_percentile`` meters) to ``target_fraction`` of the full well at the base gain,
    ``t = f W / (η L)``, at most ``max_exposure_s`` (beyond it the auto gain makes up the rest).
    """
    if not metered_radiance > 0.0:
        return cfg.max_exposure_s
    t = cfg.target_fraction * cfg.full_well_e / (cfg.electrons_per_radiance_s * metered_radiance)
    return float(min(t, cfg.max_exposure_s))


def exposure(cfg: ImagingConfig, signal: FloatArray, exposure_s: float) -> Exposure:
    """The frame's exposure under ``cfg`` for its signal (:func:`sensor_signal`) exposed for
    ``exposure_s`` [s] (module docstring)."""
    full = 2**cfg.adc_bits - 1
    max_gain = max(cfg.max_iso / cfg.base_iso, 1.0)
    if cfg.exposure == "fixed":
        gain = cfg.iso / cfg.base_iso
        per = cfg.target_fraction * cfg.full_well_e / (gain * cfg.reference_radiance)
        return Exposure(exposure_s, gain, per, gain * full / cfg.full_well_e)
    per = cfg.electrons_per_radiance_s * exposure_s
    if cfg.exposure == "manual":
        gain = cfg.iso / cfg.base_iso
    else:
        meter = _metered(cfg, signal) * per  # the metered electrons
        want = cfg.target_fraction * cfg.full_well_e
        gain = float(np.clip(want / meter, 1.0, max_gain)) if meter > 0.0 else max_gain
    return Exposure(exposure_s, gain, per, gain * full / cfg.full_well_e)


def digitise(
    cfg: ImagingConfig,
    linear_rgb: FloatArray,
    rng: np.random.Generator,
    *,
    exposure_s: float,
    K: FloatArray,
) -> tuple[FloatArray, Exposure]:
    """The sensor's raw digital numbers, (H, W, 3) for ``rgb``, else (H, W, 1) (the mosaic or
    the mono values), of a linear radiance image, and the exposure it took (module docstring).

    Parameters
    ----------
    exposure_s : float
        The exposure time [s].
    K : ndarray (3, 3)
        The camera matrix of the image (the vignetting's pixel rays).
    """
    if not exposure_s > 0.0:
        raise InputError(f"the exposure time must be positive (got {exposure_s} s)")
    signal = sensor_signal(cfg, linear_rgb, K)
    e = exposure(cfg, signal, exposure_s)
    H, W, C = signal.shape
    prnu, dsnu, hot = fixed_pattern(cfg, H, W, C)
    mu = signal * e.electrons_per_radiance * prnu + (cfg.dark_current_e_s + hot) * exposure_s
    electrons = rng.poisson(mu).astype(np.float64) if cfg.shot_noise else mu
    electrons = electrons + dsnu
    if cfg.read_noise_e > 0.0:
        electrons = electrons + rng.standard_normal(mu.shape) * cfg.read_noise_e
    dn = np.round(e.system_gain_dn_per_e * electrons + cfg.dark_offset_dn)
    return np.clip(dn, 0.0, 2**cfg.adc_bits - 1), e


def demosaic(cfg: ImagingConfig, raw_dn: FloatArray) -> FloatArray:
    """Three values a pixel (H, W, 3) from the raw digital numbers: ``rgb`` as they are, a
    mosaic interpolated by OpenCV's Bayer conversion (``demosaic``), mono repeated."""
    if raw_dn.shape[2] == 3:
        return raw_dn
    if cfg.color_filter == "mono":
        return np.repeat(raw_dn, 3, axis=2)
    rgb = cv2.cvtColor(raw_dn[..., 0].astype(np.uint16), _DEMOSAIC[cfg.demosaic])
    return np.asarray(rgb, np.float64)


def srgb_encode(linear: FloatArray) -> FloatArray:
    """The sRGB transfer curve (IEC 61966-2-1) of linear values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def white_balance_gains(cfg: ImagingConfig, dn: FloatArray) -> FloatArray:
    """The camera's white balance: gains (3,) on R, G, B (G = 1) that make the frame's white
    neutral. ``white_patch``: the mean colour of its brightest pixels (the luminance of the 7 x 7
    mean above the ``white_balance_percentile``, none clipped: the print's white in this
    world) is taken as white; ``none`` (and a mono sensor): no gain. Gains are bounded to
    [1/4, 4]."""
    if cfg.white_balance == "none" or cfg.color_filter == "mono":
        return np.ones(3)
    s = dn - cfg.dark_offset_dn
    unclipped = np.all(dn < 2**cfg.adc_bits - 1, axis=2)
    # chosen on the luminance of the 7 x 7 mean: a pixel's own noise does not choose it (the
    # brightest pixels of a noisy frame are those whose green came out high: a magenta cast)
    luma = cv2.blur(np.ascontiguousarray(s @ LUMA, np.float32), (7, 7))
    if not np.any(unclipped):
        return np.ones(3)
    bright = unclipped & (luma >= np.percentile(luma[unclipped], cfg.white_balance_percentile))
    mean = s[bright].mean(axis=0)
    if not np.all(mean > 0.0):
        return np.ones(3)
    return np.asarray(np.clip(mean[1] / mean, 0.25, 4.0))


def develop(
    cfg: ImagingConfig,
    linear_rgb: FloatArray,
    rng: np.random.Generator,
    *,
    exposure_s: float,
    K: FloatArray,
) -> tuple[np.ndarray, Exposure]:
    """The encoded image (H, W, 3) RGB, uint8 or uint16, of a linear radiance image, and the
    exposure it took (``exposure_s`` [s], ``K``: :func:`digitise`)."""
    raw, e = digitise(cfg, linear_rgb, rng, exposure_s=exposure_s, K=K)
    dn = demosaic(cfg, raw)
    # the target level (f_t of full scale) shown as reference_radiance
    full = 2**cfg.adc_bits - 1
    signal = (dn - cfg.dark_offset_dn) * white_balance_gains(cfg, dn)
    radiance = signal * (cfg.reference_radiance / (cfg.target_fraction * full))
    top = 2**cfg.output_bits - 1
    code = np.round(srgb_encode(radiance) * top)
    return code.astype(np.uint8 if cfg.output_bits == 8 else np.uint16), e


@lru_cache(maxsize=4)
def _undistortion_map(
    K: tuple[float, ...], dist: tuple[float, ...], W: int, H: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's undistorted position (x, y maps, float32, read-only) for :func:`distort_image`.

    The iterative inverse of OpenCV's distortion (to 1e-10 px) costs ~60 ms at 640 x 360, the
    remap itself ~1 ms: a run's frames share one camera, so the map is computed once per
    ``(K, dist, W, H)``.
    """
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pts = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    Km = np.array(K, float).reshape(3, 3)
    und = np.asarray(cv2.undistortPointsIter(pts, Km, np.array(dist, float), np.eye(3), Km, crit))
    und = und.reshape(H, W, 2)
    mx, my = und[..., 0].astype(np.float32), und[..., 1].astype(np.float32)
    mx.flags.writeable = my.flags.writeable = False
    return mx, my


def distort_image(image: np.ndarray, K: FloatArray, dist: FloatArray) -> np.ndarray:
    """``image`` as a lens with radial-tangential ``dist`` (OpenCV k1 k2 p1 p2 k3) sees it.

    Every output pixel takes the pinhole image at its undistorted position (the iterative
    inverse of OpenCV's distortion, to 1e-10 px), bilinear; outside the pinhole frame it is 0.
    """
    H, W = image.shape[:2]
    key = tuple(float(x) for x in np.asarray(K, float).ravel())
    mx, my = _undistortion_map(key, tuple(float(x) for x in np.asarray(dist, float).ravel()), W, H)
    out = cv2.remap(
        image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0,)
    )
    return np.asarray(out)


def jpeg_roundtrip(image_rgb: np.ndarray, quality: int) -> np.ndarray:
    """``image_rgb`` (uint8) through a JPEG encoder at ``quality`` and back (no file)."""
    ok, buf = cv2.imencode(".jpg", image_rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise InputError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
