"""EuRoC pose files another dataset gives: a ground truth or a motion-capture record.

A EuRoC MAV sequence keeps its ground truth in ``mav0/state_groundtruth_estimate0/data.csv``
(timestamp [ns], p_RS_R [m], q_RS wxyz, v_RS_R, b_w, b_a: 17 columns); TUM-VI and others keep
motion capture in ``mav0/mocap0/data.csv`` (timestamp, position, quaternion wxyz: 8 columns).
Both are read here as timed poses of the body in the file's world frame; this project's own run
directories are EuRoC sequences of the first kind.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.files.rundir import read_csv, read_text
from pipeline.geometry import FloatArray

#: where a sequence keeps its poses, in the order they are looked for
POSE_FILES = ("mav0/state_groundtruth_estimate0/data.csv", "state_groundtruth_estimate0/data.csv",
              "mav0/mocap0/data.csv", "mocap0/data.csv")  # fmt: skip
#: the column counts of the two kinds (with the timestamp)
POSE_COLUMNS = (17, 8)


def find_pose_file(where: Path) -> Path:
    """The pose CSV of a EuRoC sequence folder (its root or its ``mav0``), or ``where`` itself
    when it is a file (InputError if there is none)."""
    where = Path(where)
    if where.is_file():
        return where
    if not where.is_dir():
        raise InputError(f"{where}: no such file or directory")
    for rel in POSE_FILES:
        if (where / rel).is_file():
            return where / rel
    raise InputError(f"{where}: not a EuRoC sequence (no {' or '.join(POSE_FILES[::2])} in it)")


def read_euroc_poses(where: Path) -> tuple[Path, np.ndarray, FloatArray, FloatArray]:
    """(file, timestamps [ns] int64, p (N, 3) [m], q wxyz (N, 4)) of a EuRoC sequence's poses.

    Raises
    ------
    InputError
        No pose file, a column count of neither kind, a malformed or non-finite row, unsorted
        or duplicate timestamps (:func:`pipeline.files.rundir.read_csv`).
    """
    path = find_pose_file(where)
    first = next((ln for ln in read_text(path).splitlines()
                  if ln.strip() and not ln.startswith("#")), None)  # fmt: skip
    if first is None:
        raise InputError(f"{path}: no poses in it")
    n_cols = first.count(",") + 1
    if n_cols not in POSE_COLUMNS:
        raise InputError(
            f"{path}: {n_cols} columns; a EuRoC ground truth has 17, a motion-capture file 8 "
            "(timestamp [ns], p xyz [m], q wxyz, ...)"
        )
    t, v = read_csv(path, n_cols - 1)
    return path, t, v[:, 0:3], v[:, 3:7]
