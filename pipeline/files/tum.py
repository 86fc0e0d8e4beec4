"""TUM trajectory files: ``timestamp[s] tx ty tz qx qy qz qw`` per line (evo reads them).

The only place where this project's scalar-first quaternions become scalar-last. Timestamps
are written as exact decimal seconds of the integer nanoseconds (``12.340000000``), so they
round-trip to the same nanosecond.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.estimators.common import Estimate
from pipeline.files.atomic import write_text_atomic
from pipeline.files.rundir import read_text
from pipeline.geometry import FloatArray, quat_wxyz_to_xyzw, quat_xyzw_to_wxyz
from pipeline.timestamps import check_timestamps

TUM_HEADER = "# timestamp[s] tx ty tz qx qy qz qw (W = world, pose of B)"


def format_ns_as_s(t_ns: int) -> str:
    """Integer nanoseconds as an exact decimal number of seconds."""
    sign = "-" if t_ns < 0 else ""
    s, ns = divmod(abs(int(t_ns)), 1_000_000_000)
    return f"{sign}{s}.{ns:09d}"


def format_tum(timestamps_ns: np.ndarray, p_W: FloatArray, q_WB: FloatArray) -> str:
    """TUM text of a trajectory (positions [m], attitude wxyz converted to xyzw)."""
    q_xyzw = quat_wxyz_to_xyzw(q_WB)
    lines = [TUM_HEADER]
    for t, p, q in zip(np.asarray(timestamps_ns, dtype=np.int64), np.asarray(p_W), q_xyzw):
        lines.append(" ".join([format_ns_as_s(int(t))] + [repr(float(v)) for v in (*p, *q)]))
    return "\n".join(lines) + "\n"


def write_tum(path: Path, estimate: Estimate) -> None:
    """Write ``estimate`` (position and attitude) as a TUM file, atomically."""
    write_text_atomic(Path(path), format_tum(estimate.timestamps_ns, estimate.p_W, estimate.q_WB))


def read_tum(path: Path) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Read a TUM file: (timestamps [ns] int64, p_W (N, 3) [m], q_WB (N, 4) wxyz).

    Raises
    ------
    InputError
        If the file is missing or malformed, or its timestamps are unsorted or duplicated.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    t: list[int] = []
    vals: list[list[float]] = []
    for n, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 8:
            raise InputError(f"{path}: line {n}: expected 8 columns, found {len(parts)}")
        try:
            t.append(
                int(round(float(parts[0]) * 1e9)) if "." not in parts[0] else _s_to_ns(parts[0])
            )
            vals.append([float(v) for v in parts[1:]])
        except ValueError:
            raise InputError(f"{path}: line {n}: non-numeric value") from None
    ts = np.asarray(t, dtype=np.int64)
    check_timestamps(ts, path)
    v = np.asarray(vals, dtype=np.float64).reshape(-1, 7)
    return ts, v[:, 0:3], quat_xyzw_to_wxyz(v[:, 3:7])


def _s_to_ns(text: str) -> int:
    """Exact nanoseconds of a decimal seconds string (no float rounding)."""
    neg = text.startswith("-")
    whole, frac = text.lstrip("+-").split(".", 1)
    ns = int(whole or "0") * 1_000_000_000 + int((frac + "000000000")[:9] or "0")
    return -ns if neg else ns
