"""EXR files: linear radiance frames (``mav0/cam0/linear/<ns>.exr``, channels R, G, B), and any
EXR's channels by name (the ground-truth passes)."""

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


def read_exr_channels(path: Path) -> dict[str, np.ndarray]:
    """Every channel of an EXR by name, over all its parts (a Blender multilayer file's
    ``ViewLayer.Normal.X``, a pass file's ``forward_dx``, ...; RGB and RGBA come grouped)."""
    channels: dict[str, np.ndarray] = {}
    try:
        with OpenEXR.File(str(path)) as f:
            for part in f.parts:
                channels.update({k: np.asarray(v.pixels) for k, v in part.channels.items()})
    except (OSError, RuntimeError, ValueError) as e:
        raise InputError(f"{path}: not a readable EXR ({e})") from None
    return channels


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
