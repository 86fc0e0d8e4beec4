"""``RUN/vision/poses.csv``: the detect stage's per-frame output, written atomically, read strictly.

One row per ``cam0`` frame, in timestamp order, with this header::

    #timestamp [ns],found,reason,detect_ms,pnp_ms,n_corners,reproj_rms_px,
    p_WB_x [m],p_WB_y [m],p_WB_z [m],q_WB_w [],q_WB_x [],q_WB_y [],q_WB_z []

- ``found``: 1 when a pose was accepted, else 0.
- ``reason``: ``ok`` or why not: ``no_board`` (searched, no board), ``out_of_view`` (a recent
  detection predicts the board outside the frame; not searched), ``low_contrast`` (a flat
  image), ``budget`` (time budget spent), ``reproj`` (pose rejected: reprojection RMS above
  ``vision.reproj_max_px``), ``missing_frame`` (no image file), ``corrupt_frame`` (unreadable
  image or wrong resolution).
- ``detect_ms``, ``pnp_ms``: wall time of detection and of PnP [ms] (NaN when not run).
- ``n_corners``: corners found (35 or 0); ``reproj_rms_px``: PnP reprojection RMS [px].
- pose: the BODY pose in the world, ``p_WB`` [m] and ``q_WB`` (wxyz, w ≥ 0); NaN unless found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.geometry import FloatArray
from pipeline.rundir import RunPaths, check_timestamps, write_text_atomic

POSES_HEADER = (
    "#timestamp [ns]", "found", "reason", "detect_ms", "pnp_ms", "n_corners", "reproj_rms_px",
    "p_WB_x [m]", "p_WB_y [m]", "p_WB_z [m]",
    "q_WB_w []", "q_WB_x []", "q_WB_y []", "q_WB_z []",
)  # fmt: skip

#: every value of the ``reason`` column
REASONS = (
    "ok", "no_board", "out_of_view", "low_contrast", "budget", "reproj", "missing_frame",
    "corrupt_frame",
)  # fmt: skip


def poses_path(paths: RunPaths) -> Path:
    """``RUN/vision/poses.csv``."""
    return paths.root / "vision" / "poses.csv"


@dataclass(frozen=True)
class PoseRow:
    """One frame's outcome, as written to ``poses.csv``."""

    timestamp_ns: int
    found: bool
    reason: str
    detect_ms: float = math.nan
    pnp_ms: float = math.nan
    n_corners: int = 0
    reproj_rms_px: float = math.nan
    p_WB: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    q_WB: tuple[float, float, float, float] = (math.nan, math.nan, math.nan, math.nan)

    def csv(self) -> str:
        values = [
            str(int(self.timestamp_ns)), str(int(self.found)), self.reason,
            *(repr(float(v)) for v in (self.detect_ms, self.pnp_ms)),
            str(int(self.n_corners)), repr(float(self.reproj_rms_px)),
            *(repr(float(v)) for v in (*self.p_WB, *self.q_WB)),
        ]  # fmt: skip
        return ",".join(values)


@dataclass(frozen=True)
class VisionPoses:
    """Per-frame output of the detect stage (one entry per ``cam0`` frame)."""

    timestamps_ns: np.ndarray  # (F,) int64, strictly increasing
    found: np.ndarray  # (F,) bool
    reason: tuple[str, ...]  # (F,) "ok" or why the board was not found
    detect_ms: FloatArray  # (F,) detection time [ms] (NaN if not run)
    pnp_ms: FloatArray  # (F,) PnP time [ms] (NaN if not run)
    n_corners: np.ndarray  # (F,) int, corners found
    reproj_rms_px: FloatArray  # (F,) PnP reprojection RMS [px] (NaN if no pose)
    p_WB: FloatArray  # (F, 3) body position in W [m], NaN if not found
    q_WB: FloatArray  # (F, 4) body attitude wxyz, NaN if not found

    @property
    def n_found(self) -> int:
        return int(np.count_nonzero(self.found))

    @property
    def t_s(self) -> FloatArray:
        return self.timestamps_ns * 1e-9


def write_poses(path: Path, rows: Sequence[PoseRow]) -> None:
    """Write ``poses.csv`` atomically (InputError if rows are not in strict timestamp order)."""
    check_timestamps(np.array([r.timestamp_ns for r in rows], dtype=np.int64), path)
    write_text_atomic(
        Path(path), "\n".join([",".join(POSES_HEADER), *(r.csv() for r in rows)]) + "\n"
    )


def read_poses(paths: RunPaths | Path) -> VisionPoses:
    """Read a run's ``vision/poses.csv`` (a :class:`RunPaths` or the file's path).

    Raises
    ------
    InputError
        Missing file, wrong header or column count, bad values, unknown reason, unsorted or
        duplicate timestamps, or ``found`` rows without a finite pose.
    """
    path = poses_path(paths) if isinstance(paths, RunPaths) else Path(paths)
    if not path.is_file():
        raise InputError(f"{path}: file not found (run `python -m pipeline detect` first)")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if not lines or lines[0].split(",") != list(POSES_HEADER):
        raise InputError(f"{path}: expected header {','.join(POSES_HEADER)}")
    rows = [ln.split(",") for ln in lines[1:]]
    for n, r in enumerate(rows, start=2):
        if len(r) != len(POSES_HEADER):
            raise InputError(
                f"{path}: line {n}: expected {len(POSES_HEADER)} columns, found {len(r)}"
            )
        if r[2] not in REASONS:
            raise InputError(f"{path}: line {n}: unknown reason {r[2]!r}")
    try:
        t = np.array([int(r[0]) for r in rows], dtype=np.int64)
        found = np.array([int(r[1]) for r in rows], dtype=np.int64)
        n_corners = np.array([int(r[5]) for r in rows], dtype=np.int64)
        f = np.array([[float(v) for v in (r[3], r[4], *r[6:])] for r in rows]).reshape(-1, 10)
    except ValueError:
        raise InputError(f"{path}: non-numeric value") from None
    if np.any((found != 0) & (found != 1)):
        raise InputError(f"{path}: found must be 0 or 1")
    check_timestamps(t, path)
    ok = found == 1
    if not np.all(np.isfinite(f[ok, 3:])):
        raise InputError(f"{path}: a found row has a non-finite pose")
    return VisionPoses(
        t,
        ok,
        tuple(r[2] for r in rows),
        f[:, 0],
        f[:, 1],
        n_corners,
        f[:, 2],
        f[:, 3:6],
        f[:, 6:10],
    )
