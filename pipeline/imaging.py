"""The camera's image sensor: linear radiance → electrons → digital numbers → an encoded image.

The model is the linear camera model of EMVA 1288 (release 4.0, §2), applied to the linear
radiance Blender renders (``Combined`` pass), before any tone curve:

    μ_e   = L / L_ref · f_t · W / g                 mean signal electrons of a pixel
    e     ~ Poisson(μ_e)                            photon shot noise
    DN    = clip(round(K (e + n_r) + D), 0, 2^b - 1),   n_r ~ N(0, σ_r²),   K = g (2^b - 1) / W

with ``W`` the full-well capacity [e⁻], ``g`` the analogue gain (``iso / base_iso``), ``K`` the
system gain [DN/e⁻], ``σ_r`` the read noise [e⁻], ``D`` the dark offset [DN] and ``b`` the ADC
bits. ``L_ref`` is the radiance that reaches the fraction ``f_t`` (``target_fraction``) of full
scale: fixed (``exposure: fixed``, ``reference_radiance``) or, with ``exposure: auto``, the
``auto_percentile`` of the frame's luminance (an average-metering auto exposure). At a higher
gain the same brightness is made of fewer electrons, so the shot noise grows as √g.

The digital numbers are brought back to radiance units (``(DN - D) / K`` electrons, the level
``L_ref`` shown as ``reference_radiance``, so auto exposure normalises the brightness) and
encoded like Blender's ``Standard`` view transform: the sRGB transfer curve, then 8 or 16 bits,
optionally JPEG at ``jpeg_quality``. With a fixed exposure and the noise switched off the model
reproduces the noiseless encoding up to the ADC's quantisation (tested).

Pure: the random draws come from the generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.config import ImagingConfig
from pipeline.errors import InputError
from pipeline.geometry import FloatArray

#: Rec. 709 luminance weights (linear RGB)
LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class Exposure:
    """The exposure of one frame: the radiance ``L_ref`` that reaches ``f_t`` of full scale."""

    reference_radiance: float
    electrons_per_radiance: float  # f_t W / (g L_ref) [e⁻ per unit radiance]
    system_gain_dn_per_e: float  # K


def exposure(cfg: ImagingConfig, linear_rgb: FloatArray) -> Exposure:
    """The frame's exposure under ``cfg`` (auto: the luminance percentile of this frame)."""
    if cfg.exposure == "auto":
        luma = np.asarray(linear_rgb, float)[..., :3] @ LUMA
        ref = float(np.percentile(luma, cfg.auto_percentile))
        if not ref > 0.0:
            raise InputError("auto exposure: the frame is black")
    else:
        ref = cfg.reference_radiance
    gain = cfg.iso / cfg.base_iso
    full = 2**cfg.adc_bits - 1
    return Exposure(ref, cfg.target_fraction * cfg.full_well_e / (gain * ref),
                    gain * full / cfg.full_well_e)  # fmt: skip


def digitise(cfg: ImagingConfig, linear_rgb: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Digital numbers (H, W, 3) of the sensor for a linear radiance image (module docstring)."""
    e = exposure(cfg, linear_rgb)
    mu = np.clip(np.asarray(linear_rgb, float)[..., :3], 0.0, None) * e.electrons_per_radiance
    electrons = rng.poisson(mu).astype(np.float64) if cfg.shot_noise else mu
    if cfg.read_noise_e > 0.0:
        electrons = electrons + rng.standard_normal(mu.shape) * cfg.read_noise_e
    dn = np.round(e.system_gain_dn_per_e * electrons + cfg.dark_offset_dn)
    return np.clip(dn, 0.0, 2**cfg.adc_bits - 1)


def srgb_encode(linear: FloatArray) -> FloatArray:
    """The sRGB transfer curve (IEC 61966-2-1) of linear values in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def develop(cfg: ImagingConfig, linear_rgb: FloatArray, rng: np.random.Generator) -> np.ndarray:
    """The encoded image (H, W, 3) RGB, uint8 or uint16, of a linear radiance image."""
    e = exposure(cfg, linear_rgb)
    dn = digitise(cfg, linear_rgb, rng)
    # electrons back to radiance, the metered reference shown as ``reference_radiance`` is
    per_radiance = e.electrons_per_radiance * e.reference_radiance / cfg.reference_radiance
    radiance = (dn - cfg.dark_offset_dn) / e.system_gain_dn_per_e / per_radiance
    top = 2**cfg.output_bits - 1
    code = np.round(srgb_encode(radiance) * top)
    return code.astype(np.uint8 if cfg.output_bits == 8 else np.uint16)


def distort_image(image: np.ndarray, K: FloatArray, dist: FloatArray) -> np.ndarray:
    """``image`` as a lens with radial-tangential ``dist`` (OpenCV k1 k2 p1 p2 k3) sees it.

    Every output pixel takes the pinhole image at its undistorted position (the iterative
    inverse of OpenCV's distortion, to 1e-10 px), bilinear; outside the pinhole frame it is 0.
    """
    H, W = image.shape[:2]
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pts = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    und = cv2.undistortPointsIter(pts, K, np.asarray(dist, float), np.eye(3), K, crit)
    und = np.asarray(und).reshape(H, W, 2)
    mx, my = und[..., 0].astype(np.float32), und[..., 1].astype(np.float32)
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
