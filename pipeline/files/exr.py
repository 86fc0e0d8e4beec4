"""Linear radiance frames as EXR files (``mav0/cam0/linear/<ns>.exr``, channels R, G, B)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

from pipeline.errors import InputError, OutputError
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


def write_exr(path: Path, channels: dict[str, np.ndarray]) -> None:
    """A float32 scanline EXR, ZIP-compressed, written as given (not atomically: use
    :func:`pipeline.files.atomic.atomic_path`); OutputError naming the file if it fails."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    data = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in channels.items()}
    try:
        with OpenEXR.File(header, data) as f:
            f.write(str(path))
    except (OSError, RuntimeError) as e:  # OpenEXR reports a full disk as a RuntimeError
        text = str(e).strip()
        reason = "No space left on device" if "No space left" in text else text.split("\n")[0]
        raise OutputError(f"{path}: cannot write: {reason}") from None


def write_linear_exr(path: Path, rgb: FloatArray) -> None:
    """RGB float32 EXR, ZIP-compressed (channels R, G, B), written as given (not atomically)."""
    write_exr(path, {"RGB": rgb})
