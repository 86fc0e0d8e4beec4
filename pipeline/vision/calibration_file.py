"""``calibration.yaml``: intrinsics estimated by the calibrate stage, read back by detect."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pipeline.errors import InputError
from pipeline.geometry import FloatArray


@dataclass(frozen=True)
class CameraCalibration:
    """Estimated pinhole intrinsics [px] (OpenCV pixel convention) and distortion."""

    K: FloatArray  # (3, 3)
    dist: FloatArray  # (5,) k1 k2 p1 p2 k3 (zero in the paper's fit)
    width_px: int
    height_px: int


def read_calibration(path: Path) -> CameraCalibration:
    """Read the ``fit`` of a ``calibration.yaml`` (InputError if missing or malformed)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: calibration file not found")
    try:
        data = yaml.safe_load(path.read_text())
        fit = data["fit"]
        K = np.array(fit["K"], dtype=np.float64).reshape(3, 3)
        dist = np.array(fit["dist"], dtype=np.float64).ravel()
        w, h = (int(v) for v in data["resolution"])
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        raise InputError(
            f"{path}: malformed calibration file (expected fit.K, fit.dist, resolution)"
        ) from None
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{path}: fit.K is not a valid camera matrix")
    return CameraCalibration(K, dist, w, h)
