"""``calibration.yaml``: intrinsics estimated by the calibrate stage, read back by detect.

Calibrations are cached in ``<cache>/<key>/calibration.yaml`` (default cache ``runs/calib``),
``key`` = :func:`calibration_key`: every run with the same camera, board, world and preset
reuses one calibration's views, and :func:`cached_calibration` is the one lookup (detect and
evaluate). The fit also depends on how its corners were found: a ``calibration.yaml`` records
:func:`fit_inputs_key` (the vision settings and the detector's code), and a fit made with other
ones is made again from the cached views.
"""

from __future__ import annotations

import functools
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pipeline.config import REPO_ROOT, Config
from pipeline.configio import to_plain
from pipeline.errors import InputError
from pipeline.files.rundir import read_record
from pipeline.files.world import content_key, world_inputs
from pipeline.geometry import FloatArray

log = logging.getLogger(__name__)

DEFAULT_CACHE = Path("runs/calib")
#: the detector and the fit: a calibration made by another version of them is made again
DETECTOR_DIR = REPO_ROOT / "pipeline" / "vision"


@dataclass(frozen=True)
class CameraCalibration:
    """Estimated pinhole intrinsics [px] (OpenCV pixel convention) and distortion."""

    K: FloatArray  # (3, 3)
    dist: FloatArray  # (5,) k1 k2 p1 p2 k3 (zero in the paper's fit)
    width_px: int
    height_px: int
    K_cov_px2: FloatArray  # (4, 4) covariance of f_x, f_y, c_x, c_y [px²] (the fit's)


def read_calibration(path: Path, which: str = "fixed_zero") -> CameraCalibration:
    """Read a fit of a ``calibration.yaml`` (InputError if missing or malformed).

    ``which``: ``fixed_zero`` (``fit``, distortion fixed to zero: the paper) or ``free``
    (``free_distortion``, radial-tangential estimated), as ``vision.calibration.distortion``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: calibration file not found")
    try:
        data = yaml.safe_load(path.read_text())
        fit = data["fit" if which == "fixed_zero" else "free_distortion"]
        K = np.array(fit["K"], dtype=np.float64).reshape(3, 3)
        dist = np.array(fit["dist"], dtype=np.float64).ravel()
        w, h = (int(v) for v in data["resolution"])
        K_cov = np.array(fit["K_cov_px2"], dtype=np.float64).reshape(4, 4)
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        raise InputError(
            f"{path}: malformed calibration file (expected fit.K, fit.dist, fit.K_cov_px2, "
            "resolution: recalibrate with `python -m pipeline calibrate --force`)"
        ) from None
    check_intrinsics_covariance(path, K_cov, "fit.K_cov_px2")
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{path}: fit.K is not a valid camera matrix")
    return CameraCalibration(K, dist, w, h, K_cov)


def check_intrinsics_covariance(path: Path, cov: FloatArray, key: str) -> None:
    """InputError unless ``cov`` (4, 4) is a covariance: finite, symmetric, no negative
    eigenvalue beyond round-off."""
    ok = np.all(np.isfinite(cov)) and np.allclose(cov, cov.T, rtol=1e-9, atol=0.0)
    if not ok or np.linalg.eigvalsh(cov).min() < -1e-9 * max(float(np.abs(cov).max()), 1e-300):
        raise InputError(f"{path}: {key} is not a covariance (4 x 4, symmetric, PSD)")


#: camera keys that do not change the calibration images (where the camera sits, and when)
NOT_INTRINSIC = (
    "mount_error_euler321_deg",
    "mount_error_m",
    "time_offset_ms",
    "readout_ms",
    "stereo_baseline_m",
    "forward_camera",
    "forward_tilt_deg",
    "forward_p_B_C_m",
)


#: preset keys that do not change the calibration images (the ground-truth passes)
PASS_KEYS = ("segmentation", "normals", "flow")


def calibration_key(cfg: Config, preset: str, synthetic: bool) -> str:
    """Hash of what the calibration images depend on: the world's inputs
    (:func:`pipeline.files.world.world_inputs`: board, world and the builder's hash), the
    camera, the preset and the views."""
    what = {
        **world_inputs(cfg),
        "camera": {k: v for k, v in to_plain(cfg.camera).items() if k not in NOT_INTRINSIC},
        "preset": {k: v for k, v in to_plain(cfg.preset(preset)).items() if k not in PASS_KEYS},
        "views": to_plain(cfg.vision.calibration), "source": "synthetic" if synthetic else "render",
        "format": 3,  # 2: the fit's K_std_px; 3: its K_cov_px2 (older caches lack them)
    }  # fmt: skip
    return hashlib.sha256(yaml.safe_dump(what, sort_keys=True).encode()).hexdigest()[:16]


#: the vision settings a fit depends on (``calibrate_images``' detection: no prior, its own
#: budget, no PnP); the others (latency, PnP's gates, the budget) do not refit it
FIT_VISION_KEYS = (
    "search_width_px", "target_square_px", "roi_margin_frac", "min_contrast",
    "min_xcorners_frac", "calibration", "subpix_blur_px", "corner_refiner", "edges_tolerance_px",
)  # fmt: skip


def fit_inputs_key(cfg: Config) -> str:
    """What a fit depends on beyond its views' images: ``cfg``'s :data:`FIT_VISION_KEYS` and
    the SHA-256 of the detector's and the fit's code (:func:`_code_sha256` of
    :data:`DETECTOR_DIR`)."""
    vision = to_plain(cfg.vision)
    return content_key({"vision": {k: vision[k] for k in FIT_VISION_KEYS},
                        "code_sha256": _code_sha256(DETECTOR_DIR)})  # fmt: skip


@functools.cache
def _code_sha256(directory: Path) -> str:
    """SHA-256 (hex) of the modules of ``directory``, by name and bytes (hidden files such as
    an editor's lock are not modules); read once a process."""
    h = hashlib.sha256()
    for path in sorted(p for p in directory.glob("[!.]*.py") if p.is_file()):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def fitted_with(record: dict[str, Any], cfg: Config) -> bool:
    """Whether a ``calibration.yaml`` record was fitted with ``cfg``'s :func:`fit_inputs_key`
    (a record of before 2026-12-25 has none: no)."""
    return record.get("fit_inputs") == fit_inputs_key(cfg)


def cached_calibration(
    cfg: Config, size_px: tuple[int, int] | None, cache_dir: Path = DEFAULT_CACHE
) -> Path | None:
    """The cached rendered calibration of ``cfg``'s camera at frame size ``size_px``, if any:
    one fitted with ``cfg``'s :func:`fit_inputs_key` (a fit made with other vision settings or
    detector code is passed over, with a warning saying how to make it again)."""
    for name, preset in cfg.render.presets.items():
        if (preset.width_px, preset.height_px) != size_px:
            continue
        f = Path(cache_dir) / calibration_key(cfg, name, synthetic=False) / "calibration.yaml"
        if not f.is_file():
            continue
        record = read_record(f)
        if record is None or fitted_with(record, cfg):
            return f  # (None: corrupt, and read_calibration says what is wrong with it)
        hint = f"`python -m pipeline calibrate --preset {name}` fits it again"
        log.warning("%s: fitted with other vision settings or detector code, not used (%s)",
                    f, hint)  # fmt: skip
    return None
