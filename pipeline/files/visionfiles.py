"""``RUN/vision/poses.csv`` and ``RUN/vision/corners.csv``: written atomically, read strictly.

``poses.csv`` holds one row per ``cam0`` frame, in timestamp order, with this header::

    #timestamp [ns],found,reason,n_corners,reproj_rms_px,
    p_WB_x [m],p_WB_y [m],p_WB_z [m],q_WB_w [],q_WB_x [],q_WB_y [],q_WB_z []

(``found`` 0/1; the columns are those of :class:`pipeline.vision.poses.VisionPoses`). It is a
pure function of the frames and the config, so the same run detected twice gives the same bytes
on any machine and under any load (the detector's budget counts work, not time). The wall
times, which are not, go beside it in
``poses_timing.csv`` (``#timestamp [ns],detect_ms,pnp_ms``; NaN where not run). A ``poses.csv``
of the earlier layout, with the two timing columns after ``reason``, is still read.
``corners.csv`` holds, for each found frame, ``timestamp, u_0, v_0, u_1, v_1, ...``: the detected
inner corners [px] in :func:`pipeline.board.board_corners_W` order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from pipeline.errors import InputError
from pipeline.files.atomic import write_text_atomic, write_yaml_atomic
from pipeline.files.calibration_file import check_intrinsics_covariance
from pipeline.files.rundir import RunPaths, read_text
from pipeline.geometry import FloatArray
from pipeline.timestamps import check_timestamps
from pipeline.vision.poses import REASONS, VisionPoses

POSES_HEADER = (
    "#timestamp [ns]", "found", "reason", "n_corners", "reproj_rms_px",
    "p_WB_x [m]", "p_WB_y [m]", "p_WB_z [m]",
    "q_WB_w []", "q_WB_x []", "q_WB_y []", "q_WB_z []",
)  # fmt: skip
TIMING_HEADER = ("#timestamp [ns]", "detect_ms", "pnp_ms")
#: the layout before the timing moved out (read only)
LEGACY_POSES_HEADER = (*POSES_HEADER[:3], "detect_ms", "pnp_ms", *POSES_HEADER[3:])


def poses_path(paths: RunPaths) -> Path:
    """``RUN/vision/poses.csv``."""
    return paths.root / "vision" / "poses.csv"


def intrinsics_path(paths: RunPaths) -> Path:
    """``RUN/vision/intrinsics.yaml``: the intrinsics the poses were solved with."""
    return paths.root / "vision" / "intrinsics.yaml"


def write_intrinsics(path: Path, K: FloatArray, source: str, K_cov_px2: FloatArray) -> None:
    """Write the K the detect stage used, where it came from and the covariance of its error
    (atomic)."""
    cov = np.asarray(K_cov_px2, np.float64)
    write_yaml_atomic(path, {
        "comment": "the intrinsics vision/poses.csv was solved with; K_cov_px2: covariance of "
        "the error of fx, fy, cx, cy [px^2] (the calibration's; zero for the exact K), "
        "K_std_px its diagonal's square root",
        "source": source, "K": np.asarray(K).tolist(),
        "K_std_px": np.sqrt(np.diag(cov)).tolist(), "K_cov_px2": cov.tolist(),
    })  # fmt: skip


def read_intrinsics_cov(path: Path) -> FloatArray | None:
    """The covariance (4, 4) [px²] of the error of the intrinsics the poses were solved with
    (None: no such file, a run detected before it was written; a file of before the covariance,
    with ``K_std_px`` alone: its diagonal). InputError when it is malformed."""
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text())
        if "K_cov_px2" in doc:
            cov = np.array(doc["K_cov_px2"], dtype=np.float64).reshape(4, 4)
        else:
            std = np.array(doc["K_std_px"], dtype=np.float64).reshape(4)
            cov = np.diag(np.square(std)) if np.all(std >= 0.0) else np.full((4, 4), np.nan)
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        raise InputError(f"{path}: malformed (expected K_cov_px2: 4 x 4 numbers)") from None
    check_intrinsics_covariance(path, cov, "K_cov_px2")
    return cov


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
        """The row of ``poses.csv``."""
        values = [
            str(int(self.timestamp_ns)), str(int(self.found)), self.reason,
            str(int(self.n_corners)), repr(float(self.reproj_rms_px)),
            *(repr(float(v)) for v in (*self.p_WB, *self.q_WB)),
        ]  # fmt: skip
        return ",".join(values)

    def timing_csv(self) -> str:
        """The row of ``poses_timing.csv``."""
        return f"{int(self.timestamp_ns)},{float(self.detect_ms)!r},{float(self.pnp_ms)!r}"


def timing_path(poses_csv: Path) -> Path:
    """The wall-time file beside a poses file: ``<stem>_timing.csv``."""
    return Path(poses_csv).with_name(Path(poses_csv).stem + "_timing.csv")


def write_poses(path: Path, rows: Sequence[PoseRow]) -> None:
    """Write ``poses.csv`` and its ``_timing.csv`` atomically (InputError if unsorted)."""
    check_timestamps(np.array([r.timestamp_ns for r in rows], dtype=np.int64), path)
    lines = [",".join(TIMING_HEADER), *(r.timing_csv() for r in rows)]
    write_text_atomic(timing_path(path), "\n".join(lines) + "\n")
    lines = [",".join(POSES_HEADER), *(r.csv() for r in rows)]
    write_text_atomic(Path(path), "\n".join(lines) + "\n")


def read_poses(paths: RunPaths | Path) -> VisionPoses:
    """Read a run's ``vision/poses.csv`` (a :class:`RunPaths` or the file's path).

    The wall times come from the ``_timing.csv`` beside it when it matches the poses'
    timestamps (else NaN), or from the legacy layout's own columns.

    Raises
    ------
    InputError
        Missing file, wrong header or column count, bad values, unknown reason, unsorted or
        duplicate timestamps, or ``found`` rows without a finite pose.
    """
    path = poses_path(paths) if isinstance(paths, RunPaths) else Path(paths)
    if not path.is_file():
        raise InputError(f"{path}: file not found (run `python -m pipeline detect` first)")
    lines = [ln for ln in read_text(path).splitlines() if ln.strip()]
    header = lines[0].split(",") if lines else []
    legacy = header == list(LEGACY_POSES_HEADER)
    if not legacy and header != list(POSES_HEADER):
        raise InputError(f"{path}: expected header {','.join(POSES_HEADER)}")
    rows = [ln.split(",") for ln in lines[1:]]
    for n, r in enumerate(rows, start=2):
        if len(r) != len(header):
            raise InputError(f"{path}: line {n}: expected {len(header)} columns, found {len(r)}")
        if r[2] not in REASONS:
            raise InputError(f"{path}: line {n}: unknown reason {r[2]!r}")
    if legacy:  # move the timing columns to the end: timestamp..reason, rest, detect, pnp
        rows = [[*r[:3], *r[5:], r[3], r[4]] for r in rows]
    try:
        t = np.array([int(r[0]) for r in rows], dtype=np.int64)
        found = np.array([int(r[1]) for r in rows], dtype=np.int64)
        n_corners = np.array([int(r[3]) for r in rows], dtype=np.int64)
        f = np.array([[float(v) for v in r[4:12]] for r in rows]).reshape(-1, 8)
        timing = np.array([[float(v) for v in r[12:14]] for r in rows]).reshape(-1, 2)
    except ValueError:
        raise InputError(f"{path}: non-numeric value") from None
    if np.any((found != 0) & (found != 1)):
        raise InputError(f"{path}: found must be 0 or 1")
    check_timestamps(t, path)
    ok = found == 1
    if not np.all(np.isfinite(f[ok, 1:])):
        raise InputError(f"{path}: a found row has a non-finite pose")
    if not legacy:
        timing = _read_timing(timing_path(path), t)
    return VisionPoses(
        t, ok, tuple(r[2] for r in rows), timing[:, 0], timing[:, 1], n_corners, f[:, 0],
        f[:, 1:4], f[:, 4:8],
    )  # fmt: skip


def _read_timing(path: Path, t: np.ndarray) -> FloatArray:
    """(F, 2) detect and PnP wall times [ms] for timestamps ``t``; NaN if absent or mismatched."""
    out = np.full((len(t), 2), np.nan)
    if not path.is_file():
        return out
    try:
        raw = [ln.split(",") for ln in path.read_text().splitlines()[1:] if ln.strip()]
        times = {int(r[0]): (float(r[1]), float(r[2])) for r in raw}
    except (ValueError, IndexError):
        return out  # timing is informative only: a damaged file loses it, not the poses
    for k, ts in enumerate(t):
        out[k] = times.get(int(ts), (np.nan, np.nan))
    return out


def rows_from_poses(poses: VisionPoses) -> list[PoseRow]:
    """One :class:`PoseRow` per frame of ``poses``."""
    return [
        PoseRow(
            int(poses.timestamps_ns[k]),
            bool(poses.found[k]),
            poses.reason[k],
            float(poses.detect_ms[k]),
            float(poses.pnp_ms[k]),
            int(poses.n_corners[k]),
            float(poses.reproj_rms_px[k]),
            (float(poses.p_WB[k, 0]), float(poses.p_WB[k, 1]), float(poses.p_WB[k, 2])),
            (
                float(poses.q_WB[k, 0]),
                float(poses.q_WB[k, 1]),
                float(poses.q_WB[k, 2]),
                float(poses.q_WB[k, 3]),
            ),
        )  # fmt: skip
        for k in range(len(poses.timestamps_ns))
    ]


def write_vision_poses(path: Path, poses: VisionPoses) -> None:
    """Write ``poses`` atomically in the ``poses.csv`` layout."""
    write_poses(Path(path), rows_from_poses(poses))


def corners_path(paths: RunPaths) -> Path:
    """``RUN/vision/corners.csv``."""
    return paths.root / "vision" / "corners.csv"


def format_corners(n_corners: int, rows: dict[int, FloatArray]) -> str:
    """``corners.csv`` text: header, then one line per found frame in timestamp order."""
    head = ",".join(["#timestamp [ns]"] + [f"{a}_{k} [px]" for k in range(n_corners) for a in "uv"])
    lines = [head] + [
        str(t) + "," + ",".join(f"{v:.4f}" for v in np.asarray(rows[t]).ravel())
        for t in sorted(rows)
    ]
    return "\n".join(lines) + "\n"


def write_corners(path: Path, n_corners: int, rows: dict[int, FloatArray]) -> None:
    """Write ``corners.csv`` atomically: ``rows`` maps timestamp [ns] to (n_corners, 2) [px]."""
    write_text_atomic(Path(path), format_corners(n_corners, rows))


def read_corners(path: Path) -> dict[int, FloatArray]:
    """``corners.csv`` as {timestamp [ns]: (K, 2) [px]}; empty if the file is absent.

    A malformed line is skipped (it only loses its overlay on the contact sheet).
    """
    out: dict[int, FloatArray] = {}
    path = Path(path)
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split(",")
        try:
            out[int(parts[0])] = np.array([float(v) for v in parts[1:]]).reshape(-1, 2)
        except ValueError:
            continue
    return out
