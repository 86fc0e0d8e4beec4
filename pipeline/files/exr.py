"""Linear radiance frames as EXR files (``mav0/cam0/linear/<ns>.exr``, channels R, G, B)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

from pipeline.errors import InputError
from pipeline.geometry import FloatArray


def read_linear_exr(path: Path) -> FloatArray:
    """RGB (H, W, 3) float64 of a linear EXR (InputError naming the file if unreadable)."""
    try:
        with OpenEXR.File(str(path)) as f:
            rgb = np.asarray(f.channels()["RGB"].pixels, dtype=np.float64)  # R, G, B grouped
    except (OSError, RuntimeError, KeyError, ValueError) as e:
        raise InputError(f"{path}: not a linear RGB EXR ({e})") from None
    if not np.all(np.isfinite(rgb)):
        raise InputError(f"{path}: non-finite radiance")
    return rgb


def write_linear_exr(path: Path, rgb: FloatArray) -> None:
    """RGB float32 EXR, ZIP-compressed (channels R, G, B), written as given (not atomically)."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, dtype=np.float32)}) as f:
        f.write(str(path))
